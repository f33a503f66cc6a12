"""Rotor thrusts ↔ generalised forces: eqs. (34)-(35) and their inverse (70).

The paper's rotors are in '+' layout: 1 at +x, 2 at +y, 3 at −x, 4 at −y, each at distance
d, thrust along body z. Body torque τ_b = [d(F2−F4), d(F3−F1), c(F1−F2+F3−F4)]; the
generalised force is u_p = R_b Ω_f F and u_φ = Qᵀ Ω_τ F (eq. 34 with Q mapping to the body
frame). Any other layout (:mod:`quadmanip.model.rotors`) only changes Ω (6 × N), and the
allocation (70) uses Ω⁺: the exact inverse on the wrenches Ω reaches when Ω has full
column rank (the '+' quadrotor: 4 rotors, 4 independent rows), the least-squares,
minimum-norm thrusts otherwise; :func:`allocate_bounded` respects rotor limits exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadmanip.model.rotations import body_z_axis, euler_rate_matrix, rotation_body
from quadmanip.model.rotors import plus_layout, rotor_layout, rotor_mixer
from quadmanip.model.shapes import batched
from quadmanip.model.spec import Quadrotor


def mixer_matrix(arm_length: float, drag_factor: float) -> np.ndarray:
    """Ω of eq. (35): body force (3) and torque (3) from the four '+' rotor thrusts."""
    return rotor_mixer(plus_layout(arm_length, drag_factor))


def quadrotor_mixer(quad: Quadrotor) -> np.ndarray:
    """Ω (6 × N) of ``quad``'s rotor layout (eq. 35 for the default '+')."""
    return rotor_mixer(rotor_layout(quad))


def allocation_matrix(quad: Quadrotor) -> np.ndarray:
    """Ω⁺ (N × 6) of eq. (70) for ``quad``'s layout: what the model and the kernels use."""
    return np.linalg.pinv(quadrotor_mixer(quad))


def generalized_force(
    q: np.ndarray, rotor_thrusts: np.ndarray, joint_torques: np.ndarray, mixer: np.ndarray
) -> np.ndarray:
    """u = [R_b Ω_f F; Qᵀ Ω_τ F; u_α] of eq. (34); broadcast over leading axes."""
    q, thrusts, torques = batched(
        [np.asarray(a, dtype=float) for a in (q, rotor_thrusts, joint_torques)],
        ["q", "rotor_thrusts", "joint_torques"],
    )
    wrench = thrusts @ mixer.T  # [..., 6] body force/torque
    euler = q[..., 3:6]
    u_p = np.einsum("...ij,...j->...i", rotation_body(euler), wrench[..., 0:3])
    u_phi = np.einsum("...ji,...j->...i", euler_rate_matrix(euler), wrench[..., 3:6])
    return np.concatenate([u_p, u_phi, torques], axis=-1)


def allocate(q: np.ndarray, u: np.ndarray, mixer_pinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (70): F = Ω⁺ [R_b⁻¹ u_f; Q⁻ᵀ u_τ]; the joint torques pass through.

    Ω's first two rows are zero, so Ω⁺ keeps only the body-z part of R_bᵀ u_f: the total
    thrust is u_f·(R_b e3), not ‖u_f‖ (errata 10).
    """
    q, u = batched([np.asarray(q, dtype=float), np.asarray(u, dtype=float)], ["q", "u"])
    euler = q[..., 3:6]
    force_body = np.einsum("...ji,...j->...i", rotation_body(euler), u[..., 0:3])
    torque_body = np.linalg.solve(np.swapaxes(euler_rate_matrix(euler), -1, -2), u[..., 3:6, None])[
        ..., 0
    ]
    wrench = np.concatenate([force_body, torque_body], axis=-1)
    return wrench @ mixer_pinv.T, u[..., 6:].copy()  # never a view of the caller's u


def body_wrench(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """[R_bᵀ u_f; Q⁻ᵀ u_τ]: the body force and torque a generalised force asks for (70)."""
    q, u = batched([np.asarray(q, dtype=float), np.asarray(u, dtype=float)], ["q", "u"])
    euler = q[..., 3:6]
    force_body = np.einsum("...ji,...j->...i", rotation_body(euler), u[..., 0:3])
    qt = np.swapaxes(euler_rate_matrix(euler), -1, -2)
    torque_body = np.linalg.solve(qt, u[..., 3:6, None])[..., 0]
    return np.concatenate([force_body, torque_body], axis=-1)


def allocate_bounded(
    q: np.ndarray, u: np.ndarray, mixer: np.ndarray, limits: RotorLimits
) -> tuple[np.ndarray, np.ndarray]:
    """(70) with rotor limits: F = argmin ‖Ω F − w‖² subject to low ≤ F ≤ high, per agent.

    w = [R_bᵀ u_f; Q⁻ᵀ u_τ]; by scipy.optimize.lsq_linear (bounded-variable least squares),
    so where the unbounded Ω⁺ w is inside the limits it is that. One solve per agent
    (a Python loop: for the model API, never the closed loop's kernels, which clip Ω⁺ w).
    """
    from scipy.optimize import lsq_linear

    wrench = body_wrench(q, u)
    lo = -np.inf if limits.low is None else limits.low
    hi = np.inf if limits.high is None else limits.high
    flat = wrench.reshape(-1, 6)
    out = np.empty((flat.shape[0], mixer.shape[1]))
    for k, w in enumerate(flat):
        out[k] = lsq_linear(mixer, w, bounds=(lo, hi), method="bvls", tol=1e-12).x
    thrusts = out.reshape(wrench.shape[:-1] + (mixer.shape[1],))
    return thrusts, np.asarray(u, dtype=float)[..., 6:].copy()


def total_thrust(euler: np.ndarray, force: np.ndarray) -> np.ndarray:
    """The realisable part of a desired force: its projection on the body z axis."""
    return np.einsum("...i,...i->...", body_z_axis(euler), force)


@dataclass(frozen=True)
class RotorLimits:
    """Per-rotor thrust bounds in newtons (``None``: unbounded on that side)."""

    low: float | None = None
    high: float | None = None

    @property
    def active(self) -> bool:
        return self.low is not None or self.high is not None

    def clip(self, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clipped thrusts and a boolean mask of the rotors that saturated."""
        lo = -np.inf if self.low is None else self.low
        hi = np.inf if self.high is None else self.high
        clipped = np.clip(thrusts, lo, hi)
        return clipped, clipped != thrusts
