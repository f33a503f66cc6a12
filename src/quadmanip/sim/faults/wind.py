"""Wind: constant, "1 − cos" gusts and Dryden turbulence, acting through linear drag.

Every body b (airframe, each link, the payload) feels F_b = k_b (w(t, c_b) − v_b) at its
centre of mass c_b; the generalised force is Σ_b J_v,bᵀ F_b with the exact COM Jacobians.
:class:`Wind` is the built-in disturbance "wind" (an
:class:`~quadmanip.sim.faults.disturbance.AirFlow`, registered here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.model import AerialManipulator
from quadmanip.model.compiled import compile_function
from quadmanip.model.robot import Batched
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.registry import register
from quadmanip.sim.faults.common import STREAM_TURBULENCE, counter_generator
from quadmanip.sim.faults.disturbance import Bodies


@dataclass
class Wind:
    """w(t, x): constant + "1 − cos" gusts + Dryden turbulence as a sum of sinusoids."""

    constant: np.ndarray  # (3,)
    gusts: list[tuple[float, float, np.ndarray]]  # (start, duration, peak velocity)
    amplitude: np.ndarray  # (3, N) per axis and sinusoid
    omega: np.ndarray  # (3, N) rad/s
    wavevector: np.ndarray  # (3, N, 3) rad/m
    phase: np.ndarray  # (3, N)

    @classmethod
    def from_config(cls, cfg: Any, seed: int) -> Wind:
        gusts = [(g.time, g.duration, np.array(g.velocity, dtype=float)) for g in cfg.gusts]
        turb = cfg.turbulence
        n = turb.components if turb.intensity > 0.0 else 0
        amp = np.zeros((3, n))
        omega = np.zeros((3, n))
        wave = np.zeros((3, n, 3))
        phase = np.zeros((3, n))
        if n:
            rng = counter_generator(seed, STREAM_TURBULENCE)
            T, L, sigma = turb.correlation_time, turb.correlation_length, turb.intensity
            # Dryden first-order spectrum S(ω) = σ² (2T/π) / (1 + (Tω)²), one-sided, over
            # 0.02/T..50/T (97.5 % of its variance), one random frequency per log bin.
            edges = np.geomspace(0.02 / T, 50.0 / T, n + 1)
            for axis in range(3):
                w = edges[:-1] * (edges[1:] / edges[:-1]) ** rng.random(n)
                spectrum = sigma**2 * (2.0 * T / math.pi) / (1.0 + (T * w) ** 2)
                a = np.sqrt(2.0 * spectrum * np.diff(edges))
                a *= sigma / math.sqrt(0.5 * float(np.sum(a * a)))  # variance exactly σ²
                direction = rng.standard_normal((n, 3))
                direction /= np.linalg.norm(direction, axis=1, keepdims=True)
                amp[axis], omega[axis] = a, w
                wave[axis] = (w * T / L)[:, None] * direction  # phase speed L/T
                phase[axis] = rng.uniform(0.0, 2.0 * math.pi, n)
        return cls(np.array(cfg.velocity, dtype=float), gusts, amp, omega, wave, phase)

    def breakpoints(self) -> list[float]:
        """Where w(t) has a kink (a gust's start and end)."""
        return sorted({b for s, d, _ in self.gusts for b in (s, s + d)})

    def gust(self, t: float) -> np.ndarray:
        total = np.zeros(3)
        for start, duration, peak in self.gusts:
            if start <= t <= start + duration:
                total += peak * 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - start) / duration))
        return total

    def __call__(self, t: float, points: np.ndarray) -> np.ndarray:
        """Wind velocity (…, 3) at the points (…, 3) and time t."""
        out = np.broadcast_to(self.constant + self.gust(t), points.shape).copy()
        if self.amplitude.size:
            # arg[..., axis, k] = ω t − κ·x + φ
            arg = self.omega * t - np.einsum("akj,...j->...ak", self.wavevector, points)
            out += np.einsum("ak,...ak->...a", self.amplitude, np.cos(arg + self.phase))
        return out

    # ------------------------------------------------------------- as a disturbance
    @property
    def uniform(self) -> bool:
        """The same at every point (no turbulence): ``air_velocity(t, None)`` suffices."""
        return self.amplitude.size == 0

    def air_velocity(self, t: float, points: np.ndarray | None) -> np.ndarray:
        """Wind velocity (…, 3) at the points (…, 3) and t; (3,) for ``points`` None
        (uniform wind only)."""
        if points is None:
            if not self.uniform:
                raise ValueError("air_velocity: turbulence varies in space; give the points")
            return self.constant + self.gust(t)
        return self(t, points)

    def force(self, t: float, bodies: Bodies) -> np.ndarray:
        """The drag F_b = k_b (w(t, c_b) − v_b) on every body (n, nb, 3)."""
        return bodies.drag[None, :, None] * (self(t, bodies.centres) - bodies.velocities)


@register("disturbance", "wind")
def builtin_wind(wind: Any, seed: int) -> Wind:
    """The built-in disturbance "wind": ``[faults.wind]``'s constant wind, gusts and
    turbulence (seeded by the faults' seed), through the bodies' drag."""
    return Wind.from_config(wind, seed)


@lru_cache(maxsize=8)
def body_kinematics(robot: AerialManipulator) -> Batched:
    """(q, q̇) -> (body COMs (3·nb), COM velocities (3·nb), COM Jacobians (3·nb × n_dof))."""
    sym = robot._sym
    coms = ca.vertcat(*[b.com for b in sym.bodies])
    jac = ca.jacobian(coms, sym.q)
    outs = [ca.densify(e) for e in (coms, jac @ sym.qd, jac)]  # Batched needs dense outputs
    fun = ca.Function("body_kinematics", [sym.q, sym.qd], outs, {"cse": True})
    return Batched(compile_function(fun))


def body_names(spec: AerialManipulatorSpec) -> list[str]:
    """The bodies in the order of the model: the quadrotor, each link, the component."""
    names = ["quadrotor", *(link.name or f"link{j + 1}" for j, link in enumerate(spec.links))]
    return names + (["component"] if spec.component is not None else [])


def drag_coefficients(names: list[str], drag: Any) -> np.ndarray:
    """k_b per body, N·s/m: the airframe (quadrotor), each link, the payload (component)."""
    out = []
    for name in names:
        if name == "quadrotor":
            out.append(drag.airframe)
        elif name == "component":
            out.append(drag.payload)
        else:
            out.append(drag.links)
    return np.array(out, dtype=float)


def drag_force(
    wind: Wind, drag: np.ndarray, t: float, coms: np.ndarray, vels: np.ndarray, jac: np.ndarray
) -> np.ndarray:
    """Σ_b J_v,bᵀ k_b (w(t, c_b) − v_b) per agent (n, n_dof) from the body kinematics."""
    n, nb = coms.shape[0], drag.size
    c = coms.reshape(n, nb, 3)
    force = drag[None, :, None] * (wind(t, c) - vels.reshape(c.shape))
    return np.einsum("nkd,nk->nd", jac, force.reshape(n, 3 * nb))
