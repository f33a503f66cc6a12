"""Faults in flight (issue 6): communication, agent failures, sensing, wind, actuator limits.

A :class:`FaultModel` is built from a scenario's ``[faults]`` table by :func:`attach_faults`
and hung on the :class:`~quadmanip.sim.team.Team`; the team consults it in ``control``,
``derivative`` and ``plant_derivative``, and the integrators call :meth:`FaultModel.start`,
:meth:`FaultModel.advance` and :meth:`FaultModel.observe`. With no fault configured no
model is attached and the team runs the nominal loop unchanged.

What each fault does
--------------------
* **Edge loss** (``faults.edge_loss``): from its time on, the link (i, j) is gone from the
  position graph A, the velocity graph B (``graphs``) and the arm coupling; the Laplacians
  are recomputed once per edge set.
* **Message delay** τ (``faults.message_delay``): what agent i knows of neighbour j is j's
  own estimate of (p_j, ṗ_j, s_α,j) at t − τ, from a history of the run (the dense output
  of accepted solver steps in continuous runs, the control samples in sampled ones). Before
  t = 0 the history is the initial state. Continuous runs become delay differential
  equations, integrated by the method of steps (the solver's step is capped at τ).
* **Message drops** (``faults.drop_probability``): messages go out once per control
  sample (sampled runs) or ``message_rate`` times a second (continuous runs); each one on
  each directed edge is lost with the given probability, decided by a counter-based
  seeded generator of (seed, slot), so a seed reproduces a run exactly. A receiver whose
  message is lost keeps the last one it got (in continuous runs a received message stays
  current over its slot, so only a recovery after losses makes the value jump).
* **Agent failure** (``faults.agent_failure``): at its time the agent stops transmitting
  (its neighbours drop its edges). "hover": it holds the position it has then with its
  own controller (consensus replaced by k (p − p_hold), k its degree in A; no avoidance
  of its own). "fall": its rotor thrusts and joint torques are zero. The others still
  sense its position and avoid it; a falling agent's roll and pitch are no longer
  checked for flips (there is no ground: it keeps falling).
* **Sensing** (``faults.sensing``): Gaussian noise on the position, velocity and attitude
  the controllers use (an agent's own estimate, and what it transmits), drawn at knots
  ``noise_rate`` Hz apart from a counter-based generator of (seed, knot) and interpolated
  with a cubic B-spline, so it is a smooth deterministic function of time; ``range``
  limits the avoidance term to agents within that distance (it still acts only inside
  R); detection fades in over the range's outer 10 % (a hard cut makes the potential's
  gradient jump from 0 to its full value, and a continuous solver chatter on it).
* **Wind** (``faults.wind``): constant wind, "1 − cos" gusts and Dryden-spectrum
  turbulence (a seeded sum of sinusoids, travelling with speed L/T so that bodies far
  apart see different gusts) act on every body b through linear drag
  F_b = k_b (w(t, c_b) − v_b) at its centre of mass c_b; the generalised force is
  Σ_b J_v,bᵀ F_b with the exact COM Jacobians (CasADi, compiled once).
* **Actuator limits** (``faults.actuators``): per-rotor thrust bounds and a joint torque
  bound that replace ``[robot]``'s; saturated rotors and joints are counted.

Each run's summary gets a ``faults`` entry (:func:`fault_summary`) that lists the active
faults with their parameters and what they did, and the outcome: collisions, whether the
formation of the agents still flying was reached, and the closest approach against r.
"""

from __future__ import annotations

import dataclasses
import math
from bisect import bisect_left
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import combinations
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.control.avoidance import pair_gradient_coefficient, sensed_pairs
from quadmanip.control.graph import Graph
from quadmanip.control.position import position_force
from quadmanip.control.references import smoothstep
from quadmanip.control.scheme import ControlOutput, DistributedController
from quadmanip.errors import QuadmanipInputError
from quadmanip.model import AerialManipulator
from quadmanip.model.actuation import RotorLimits
from quadmanip.model.compiled import compile_function
from quadmanip.model.robot import _Batched
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.plant import Actuation

__all__ = [
    "FaultModel",
    "FaultMonitor",
    "Wind",
    "attach_faults",
    "counter_generator",
    "fault_summary",
]

# Distinct streams of the counter-based generators (arbitrary constants).
STREAM_NOISE = 0x4E4F
STREAM_DROP = 0x4452
STREAM_TURBULENCE = 0x5455
MAX_STALE_SLOTS = 2000  # a receiver looks back at most this many lost messages
_CACHE_SIZE = 4096
RANGE_FADE = 0.1  # a sensing range's detection fades in over its outer 10 %
_EPS = 1e-9


def counter_generator(seed: int, *counter: int) -> np.random.Generator:
    """A generator that depends only on (seed, counter…): the same numbers every time."""
    words = [int(seed) % 2**64, *(int(c) % 2**64 for c in counter)]
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(words)))


class _LRU:
    """A small least-recently-used cache of arrays keyed by an integer."""

    def __init__(self, make: Callable[[int], np.ndarray], size: int = _CACHE_SIZE) -> None:
        self.make, self.size = make, size
        self.data: OrderedDict[int, np.ndarray] = OrderedDict()

    def __call__(self, key: int) -> np.ndarray:
        hit = self.data.get(key)
        if hit is not None:
            self.data.move_to_end(key)
            return hit
        value = self.make(key)
        self.data[key] = value
        if len(self.data) > self.size:
            self.data.popitem(last=False)
        return value


# ----------------------------------------------------------------- sensing noise
class SensingNoise:
    """Gaussian noise on [p, φ, ṗ] (n, 9), a smooth (C²) pure function of time.

    Independent N(0, 1) knots z_k, ``rate`` per second, from a counter-based generator of
    (seed, k); between them a cubic B-spline Σ b_i z_i normalised by √(Σ b_i²), so the
    noise is exactly N(0, σ²) at every instant, correlated over about 1/rate, and smooth
    enough for a stiff ODE solver (kinks would make it restart at every knot).
    """

    def __init__(self, seed: int, n: int, sigma_p: float, sigma_a: float, sigma_v: float,
                 rate: float) -> None:
        self.seed, self.n, self.rate = seed, n, rate
        self.scale = np.repeat(np.array([sigma_p, sigma_a, sigma_v], dtype=float), 3)
        self._knot = _LRU(self._draw)

    def _draw(self, k: int) -> np.ndarray:
        z = counter_generator(self.seed, STREAM_NOISE, k).standard_normal((self.n, 9))
        return z * self.scale

    def __call__(self, t: float) -> np.ndarray:
        u = max(float(t), 0.0) * self.rate
        k = int(math.floor(u))
        w = u - k
        w2, w3 = w * w, w * w * w
        b = ((1.0 - w) ** 3 / 6.0, (3.0 * w3 - 6.0 * w2 + 4.0) / 6.0,
             (-3.0 * w3 + 3.0 * w2 + 3.0 * w + 1.0) / 6.0, w3 / 6.0)
        norm = math.sqrt(sum(c * c for c in b))
        out = b[0] * self._knot(k - 1)
        for i in range(1, 4):
            out = out + b[i] * self._knot(k - 1 + i)
        return out / norm


# ----------------------------------------------------------------- wind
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


@lru_cache(maxsize=8)
def body_kinematics(robot: AerialManipulator) -> _Batched:
    """(q, q̇) -> (body COMs (3·nb), COM velocities (3·nb), COM Jacobians (3·nb × n_dof))."""
    sym = robot._sym
    coms = ca.vertcat(*[b.com for b in sym.bodies])
    jac = ca.jacobian(coms, sym.q)
    outs = [ca.densify(e) for e in (coms, jac @ sym.qd, jac)]  # _Batched needs dense outputs
    fun = ca.Function("body_kinematics", [sym.q, sym.qd], outs, {"cse": True})
    return _Batched(compile_function(fun))


def drag_coefficients(robot: AerialManipulator, drag: Any) -> np.ndarray:
    """k_b per body, N·s/m: the airframe (quadrotor), each link, the payload (component)."""
    out = []
    for name in robot.body_names:
        if name == "quadrotor":
            out.append(drag.airframe)
        elif name == "component":
            out.append(drag.payload)
        else:
            out.append(drag.links)
    return np.array(out, dtype=float)


# ----------------------------------------------------------------- history
class History:
    """The run's states so far, for delayed and held messages.

    Continuous runs add each accepted step's dense output, sampled runs each control
    sample (linear interpolation between samples). A time past what is known is blended
    linearly between the last known state and the state being evaluated; before the
    first entry the first state holds.
    """

    def __init__(self, t0: float, x0: np.ndarray, window: float) -> None:
        self.window = window
        self.ends: list[float] = [t0]
        self.items: list[Any] = [(t0, x0.copy())]  # (t, x) points or (t0, t1, interp)
        self.t_last, self.x_last = t0, x0.copy()

    def _prune(self) -> None:
        cut = bisect_left(self.ends, self.t_last - self.window)
        if cut > 64:
            del self.ends[: cut - 1]
            del self.items[: cut - 1]

    def add_point(self, t: float, x: np.ndarray) -> None:
        if t <= self.t_last:
            if t == self.t_last:
                self.items[-1] = (t, x.copy())
                self.x_last = x.copy()
            return
        self.ends.append(t)
        self.items.append((t, x.copy()))
        self.t_last, self.x_last = t, x.copy()
        self._prune()

    def add_segment(self, t0: float, t1: float, interp: Any, x1: np.ndarray) -> None:
        self.ends.append(t1)
        self.items.append((t0, t1, interp))
        self.t_last, self.x_last = t1, x1.copy()
        self._prune()

    def at(self, s: float, t_now: float, x_now: np.ndarray) -> np.ndarray:
        """The state at time s, while the state being evaluated is x_now at t_now."""
        if s >= self.t_last:
            if s >= t_now:
                return x_now
            if t_now <= self.t_last:
                return self.x_last
            w = (s - self.t_last) / (t_now - self.t_last)
            return (1.0 - w) * self.x_last + w * x_now
        k = bisect_left(self.ends, s)
        item = self.items[k]
        if len(item) == 3:  # a solver step's dense output
            t0, _, interp = item
            return np.asarray(interp(max(s, t0))).reshape(self.x_last.shape)
        tb, xb = item
        if k == 0 or len(self.items[k - 1]) == 3:
            return xb
        ta, xa = self.items[k - 1]
        w = (s - ta) / (tb - ta)
        return (1.0 - w) * xa + w * xb


# ----------------------------------------------------------------- the controller under faults
@dataclass
class _Phase:
    """What has happened so far: lost edges and failed agents (changes only at advance)."""

    adjacency: np.ndarray  # effective A
    velocity_adjacency: np.ndarray  # effective B
    laplacian: np.ndarray
    velocity_laplacian: np.ndarray
    arm: np.ndarray  # 0/1 effective arm coupling
    hover: np.ndarray  # (n,) bool
    fall: np.ndarray  # (n,) bool
    hold: np.ndarray  # (n, 3) hold points of hovering agents
    hold_gain: np.ndarray  # (n,) k of the hold law


@dataclass
class _Context:
    """Per-evaluation inputs the faulty position law needs."""

    phase: _Phase
    received_positions: np.ndarray | None  # (n, n, 3) p̂_ij (None: current messages)
    received_velocities: np.ndarray | None  # (n, n, 3)


@dataclass
class FaultyController(DistributedController):
    """The distributed scheme with faulty messages, sensing range and failed agents."""

    fault: Any = None  # the FaultModel that sets ``context`` before each call
    context: _Context | None = None

    def desired_force(
        self, t: float, q: np.ndarray, qd: np.ndarray, terms: tuple[np.ndarray, ...],
        acc: np.ndarray | None = None,
    ) -> np.ndarray:
        ctx = self.context
        if ctx is None:  # no fault context: the nominal law
            return super().desired_force(t, q, qd, terms, acc)
        mass, cor, grav = terms
        p_ = slice(0, 3)
        coupling = np.einsum("nij,nj->ni", cor[:, p_, 3:], qd[:, 3:])
        if acc is not None:
            coupling = coupling + np.einsum("nij,nj->ni", mass[:, p_, 3:], acc[:, 3:])
        positions, velocities = q[:, p_], qd[:, p_]
        ph = ctx.phase
        grad = (self.fault.avoidance(positions, ph) if self.avoidance is not None
                else np.zeros_like(positions))
        scale = self.soft_start(t)
        rel = positions - self.offsets
        if ctx.received_positions is None:
            consensus = ph.laplacian @ rel
            vel_consensus = ph.velocity_laplacian @ velocities
        else:
            rel_hat = ctx.received_positions - self.offsets[None, :, :]  # (i, j, 3)
            consensus = np.einsum("ij,ijk->ik", ph.adjacency, rel[:, None, :] - rel_hat)
            vel_consensus = np.einsum(
                "ij,ijk->ik", ph.velocity_adjacency,
                velocities[:, None, :] - ctx.received_velocities,
            )
        consensus = scale * consensus
        if ph.hover.any():
            consensus[ph.hover] = ph.hold_gain[ph.hover, None] * (
                positions[ph.hover] - ph.hold[ph.hover]
            )
        return position_force(
            coupling=coupling,
            gravity=grav[:, p_],
            avoidance_gradient=grad,
            consensus=consensus,
            velocity_consensus=vel_consensus,
            velocities=velocities,
            k_p=self.gains.k_p,
        )


# ----------------------------------------------------------------- the fault model
@dataclass
class FaultModel:
    """Everything a run's faults need, built once from the scenario (see the module doc)."""

    config: Any  # FaultsConfig
    seed: int
    n: int
    n_dof: int
    sampled: bool
    message_rate: float  # Hz: control rate (sampled) or faults.message_rate (continuous)
    base: DistributedController
    graph_a: np.ndarray
    graph_b: np.ndarray
    detection_radius: float
    safe_distance: float
    robot: AerialManipulator
    noise: SensingNoise | None = None
    wind: Wind | None = None
    drag: np.ndarray | None = None
    log: list[dict[str, Any]] = field(default_factory=list)
    _phase: _Phase | None = None
    _phases: dict[tuple, _Phase] = field(default_factory=dict)
    _controllers: dict[int, FaultyController] = field(default_factory=dict)
    _lost: set[tuple[str, int, int]] = field(default_factory=set)
    _failed: dict[int, tuple[str, np.ndarray, float]] = field(default_factory=dict)
    _history: History | None = None
    _drops: _LRU | None = None

    # ------------------------------------------------------------- set-up
    @property
    def messages_active(self) -> bool:
        return bool(self.config.messages_active)

    @property
    def delay(self) -> float:
        return float(self.config.message_delay)

    @property
    def sensing_range(self) -> float | None:
        return self.config.sensing.range

    def breakpoints(self, t_end: float) -> list[float]:
        """Times in (0, t_end) where the closed loop changes (the solver restarts there)."""
        times = {e.time for e in self.config.edge_loss}
        times |= {f.time for f in self.config.agent_failure}
        if self.wind is not None:
            times |= set(self.wind.breakpoints())
        if self.config.drop_probability > 0.0 and not self.sampled:
            times |= set(self._drop_changes(t_end))
        return sorted(t for t in times if _EPS < t < t_end - _EPS)

    def _drop_changes(self, t_end: float) -> list[float]:
        """Slot starts where some link's message goes from received to lost or back."""
        edges = (self.graph_a + self.graph_b) > 0.0
        out = []
        prev = self._drop_matrix(0) & edges
        for k in range(1, int(math.floor(t_end * self.message_rate + _EPS)) + 1):
            cur = self._drop_matrix(k) & edges
            if (cur != prev).any():
                out.append(k / self.message_rate)
            prev = cur
        return out

    def max_step(self, max_step: float) -> float:
        """The solver's step cap: at most τ, so delayed values come from accepted steps."""
        return min(max_step, self.delay) if self.delay > 0.0 else max_step

    # ------------------------------------------------------------- hooks for the integrators
    def start(self, t: float, x: np.ndarray) -> None:
        """Reset to the start of a run at state x (t = 0)."""
        self._lost.clear()
        self._failed.clear()
        self.log.clear()
        self._phase = None
        if self.messages_active:
            stale = MAX_STALE_SLOTS / self.message_rate if self.config.drop_probability else 0.0
            window = self.delay + stale + 1.0  # how far back a message can reach
            self._history = History(t, x, window)
        self.advance(t, x)

    def advance(self, t: float, x: np.ndarray) -> None:
        """Apply every fault due by t (edges lost, agents failed); sampled runs: record x."""
        if self._history is not None and self.sampled:
            self._history.add_point(t, x)
        changed = self._phase is None
        for k, loss in enumerate(self.config.edge_loss):
            if loss.time <= t + _EPS:
                i, j = sorted(loss.edge)
                for g in ("position", "velocity"):
                    if loss.graphs in ("both", g) and (g, i, j) not in self._lost:
                        self._lost.add((g, i, j))
                        changed = True
                        self.log.append({"time": float(t), "fault": f"edge_loss.{k}",
                                         "what": f"{g} edge ({i}, {j}) lost"})
        for k, failure in enumerate(self.config.agent_failure):
            i = failure.agent
            if failure.time <= t + _EPS and i not in self._failed:
                self._failed[i] = (failure.mode, x[i, 0:3].copy(), float(t))
                changed = True
                self.log.append({
                    "time": float(t), "fault": f"agent_failure.{k}",
                    "what": f"agent {i} failed ({failure.mode}) at "
                            f"{np.round(x[i, 0:3], 3).tolist()}",
                })
        if changed:
            self._phase = self._phase_for()

    def observe(self, t0: float, t1: float, interp: Any, x1: np.ndarray) -> None:
        """Continuous runs: an accepted step [t0, t1] and its dense output."""
        if self._history is not None and not self.sampled:
            self._history.add_segment(t0, t1, interp, x1)

    # ------------------------------------------------------------- graphs
    def _phase_for(self) -> _Phase:
        key = (tuple(sorted(self._lost)),
               tuple(sorted((i, m) for i, (m, _, _) in self._failed.items())))
        cached = self._phases.get(key)
        n = self.n
        hover = np.zeros(n, dtype=bool)
        fall = np.zeros(n, dtype=bool)
        hold = np.zeros((n, 3))
        for i, (mode, point, _) in self._failed.items():
            (hover if mode == "hover" else fall)[i] = True
            hold[i] = point
        if cached is not None:
            return dataclasses.replace(cached, hover=hover, fall=fall, hold=hold)
        a = self._without(self.graph_a, "position")
        b = self._without(self.graph_b, "velocity")
        for i in self._failed:  # a failed agent stops transmitting: its edges go
            a[i, :] = a[:, i] = 0.0
            b[i, :] = b[:, i] = 0.0
        ga, gb = Graph(a), Graph(b)
        phase = _Phase(
            adjacency=np.asarray(ga.adjacency), velocity_adjacency=np.asarray(gb.adjacency),
            laplacian=np.asarray(ga.laplacian), velocity_laplacian=np.asarray(gb.laplacian),
            arm=(np.asarray(ga.adjacency) > 0).astype(float), hover=hover, fall=fall,
            hold=hold, hold_gain=self.graph_a.sum(axis=1),
        )
        self._phases[key] = phase
        return phase

    def adjacency_at(self, t: float, graph: str = "position") -> np.ndarray:
        """The adjacency in force at time t (``graph`` "position" or "velocity"): the
        scenario's, less the edges lost and the links of the agents failed by then."""
        a = np.array(self.graph_a if graph == "position" else self.graph_b)
        for loss in self.config.edge_loss:
            if loss.time <= t + _EPS and loss.graphs in ("both", graph):
                i, j = loss.edge
                a[i, j] = a[j, i] = 0.0
        for failure in self.config.agent_failure:
            if failure.time <= t + _EPS:
                a[failure.agent, :] = a[:, failure.agent] = 0.0
        return a

    def _without(self, adjacency: np.ndarray, graph: str) -> np.ndarray:
        edges = [(i, j) for g, i, j in self._lost if g == graph and adjacency[i, j] > 0.0]
        return np.array(Graph(adjacency).without_edges(edges).adjacency)

    def _controller(self, phase: _Phase) -> FaultyController:
        ctl = self._controllers.get(id(phase.laplacian))
        if ctl is None:
            values = {f.name: getattr(self.base, f.name) for f in dataclasses.fields(self.base)}
            values.update(
                position_laplacian=phase.laplacian,
                velocity_laplacian=phase.velocity_laplacian,
                arm_adjacency=phase.arm,
                fault=self,
            )
            ctl = FaultyController(**values)
            self._controllers[id(phase.laplacian)] = ctl
        return ctl

    # ------------------------------------------------------------- sensing
    def sensed(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) as the agents' own estimates: the truth plus the sensing noise at t."""
        if self.noise is None:
            return q, qd
        z = self.noise(t)
        q = q.copy()
        qd = qd.copy()
        q[:, 0:6] += z[:, 0:6]
        qd[:, 0:3] += z[:, 6:9]
        return q, qd

    def avoidance(self, positions: np.ndarray, phase: _Phase) -> np.ndarray:
        """Σ_j ∂V_ij/∂p_i over agents sensed within min(R, range); none for hoverers."""
        if self.sensing_range is None and not phase.hover.any() and self.base.avoidance:
            return self.base.avoidance(positions)
        R, r = self.detection_radius, self.safe_distance
        reach = R if self.sensing_range is None else min(R, self.sensing_range)
        grad = np.zeros_like(positions)
        if positions.shape[0] > 1:
            i, j, d = sensed_pairs(positions, reach)
            if i.size:
                coef = pair_gradient_coefficient(d * d, R, r)
                if reach < R:  # detection fades in over the range's outer edge
                    coef = coef * smoothstep((reach - d) / (RANGE_FADE * reach))[0]
                force = coef[:, None] * (positions[i] - positions[j])
                np.add.at(grad, i, force)
                np.add.at(grad, j, -force)
        grad[phase.hover] = 0.0
        return grad

    # ------------------------------------------------------------- messages
    def _drop_matrix(self, k: int) -> np.ndarray:
        if self._drops is None:
            p = float(self.config.drop_probability)

            def make(slot: int) -> np.ndarray:
                u = counter_generator(self.seed, STREAM_DROP, slot).random((self.n, self.n))
                return u < p

            self._drops = _LRU(make)
        return self._drops(k)

    def message_times(self, t: float) -> np.ndarray:
        """(n, n) times s_ij whose state of j agent i knows at t (delay and drops)."""
        n = self.n
        s = np.full((n, n), t - self.delay)
        p = float(self.config.drop_probability)
        if p <= 0.0:
            return s
        rate = self.message_rate
        k = int(math.floor(t * rate + _EPS))
        pending = self._drop_matrix(k).copy()
        np.fill_diagonal(pending, False)
        hold_shift = 0.0 if self.sampled else 1.0
        m = k - 1
        while pending.any() and m >= 0 and k - m <= MAX_STALE_SLOTS:
            got = pending & ~self._drop_matrix(m)
            s[got] = (m + hold_shift) / rate - self.delay
            pending &= ~got
            m -= 1
        s[pending] = 0.0 if m < 0 else (m + 1) / rate - self.delay  # nothing received yet
        return s

    def received(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p̂, v̂, ŝ_α) of shape (n, n, ·): what each agent i holds from each j at t."""
        assert self._history is not None
        s = self.message_times(t)
        n, k = self.n, self.n_dof
        times, inverse = np.unique(s, return_inverse=True)
        inverse = inverse.reshape(n, n)
        jr = self.base.joint_reference
        lam = self.base.gains.lambda_alpha
        pos = np.empty((times.size, n, 3))
        vel = np.empty((times.size, n, 3))
        slide = np.empty((times.size, n, k - 6))
        for m, tm in enumerate(times):
            xm = self._history.at(float(tm), t, x)
            qm, qdm = self.sensed(float(tm), xm[:, :k], xm[:, k : 2 * k])
            pos[m], vel[m] = qm[:, 0:3], qdm[:, 0:3]
            alpha_d, alpha_d_rate = jr(max(float(tm), 0.0))
            slide[m] = (qdm[:, 6:] - alpha_d_rate) + lam * (qm[:, 6:] - alpha_d)
        cols = np.broadcast_to(np.arange(n), (n, n))
        return pos[inverse, cols], vel[inverse, cols], slide[inverse, cols]

    # ------------------------------------------------------------- the loop
    def control(
        self, team: Any, t: float, x: np.ndarray, terms: tuple[np.ndarray, ...],
        euler_memory: np.ndarray | None, memory_time: float, acc: np.ndarray | None,
    ) -> Any:
        """Team.control under faults: sensed state, faulty messages, failed agents."""
        from quadmanip.sim.team import Signals

        if self._phase is None:
            self.start(0.0, x)
        phase = self._phase
        assert phase is not None
        k = self.n_dof
        q_true, qd_true = x[:, :k], x[:, k : 2 * k]
        q, qd = self.sensed(t, q_true, qd_true)
        if self.noise is not None:
            terms = team.robot.dynamics_terms(q, qd)  # the controller's own model
        ctl = self._controller(phase)
        p_hat = v_hat = s_hat = None
        if self.messages_active:
            p_hat, v_hat, s_hat = self.received(t, x)
        ctl.context = _Context(phase, p_hat, v_hat)
        try:
            out: ControlOutput = ctl(t, q, qd, terms, euler_memory, memory_time, acc)
        finally:
            ctl.context = None
        if s_hat is not None and k > 6:
            # the arm's K²_α Σ_j s_α,j with the received s_α,j instead of the current ones
            alpha_d, alpha_d_rate = self.base.joint_reference(t)
            lam = self.base.gains.lambda_alpha
            s_now = (qd[:, 6:] - alpha_d_rate) + lam * (q[:, 6:] - alpha_d)
            msg = np.einsum("ij,ijk->ik", phase.arm, s_hat)
            out.u[:, 6:] += self.base.gains.k_alpha2 * (msg - phase.arm @ s_now)
        act = team.actuators(q, out.u)  # allocation uses the agent's own attitude estimate
        if phase.fall.any():
            act = _dead(act, phase.fall)
        return Signals(out, act)

    def external_force(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """Σ_b J_v,bᵀ k_b (w(t, c_b) − v_b) per agent (n, n_dof), or None without wind."""
        if self.wind is None or self.drag is None:
            return None
        coms, vels, jac = body_kinematics(self.robot)(q, qd)
        nb = self.drag.size
        c = coms.reshape(q.shape[0], nb, 3)
        force = self.drag[None, :, None] * (self.wind(t, c) - vels.reshape(c.shape))
        return np.einsum("nkd,nk->nd", jac, force.reshape(q.shape[0], 3 * nb))

    def monitor(self, monitor: Monitor) -> Monitor:
        return FaultMonitor(monitor.safe_distance, monitor.n_dof, monitor.flip_angle, self)

    @property
    def falling(self) -> np.ndarray:
        if self._phase is None:
            return np.zeros(self.n, dtype=bool)
        return self._phase.fall

    # ------------------------------------------------------------- report
    def report(self, result: Any) -> dict[str, Any]:
        """What the faults did in this run (stored in ``result.extra["faults"]``)."""
        out: dict[str, Any] = {"seed": int(self.seed), "events": list(self.log)}
        t_end = float(result.time[-1]) if len(result.time) else 0.0
        if self.config.drop_probability > 0.0:
            slots = int(math.floor(t_end * self.message_rate + _EPS)) + 1
            edges = (self.graph_a + self.graph_b) > 0
            total = dropped = 0
            for m in range(min(slots, 200_000)):
                d = self._drop_matrix(m)
                total += int(edges.sum())
                dropped += int((d & edges).sum())
            out["messages"] = {"sent": total, "dropped": dropped,
                               "dropped_fraction": dropped / total if total else None,
                               "rate_hz": self.message_rate}
        if self.wind is not None and len(result.time):
            q, qd = np.asarray(result.q), np.asarray(result.qd)
            forces, speeds = [], []
            for m, tm in enumerate(result.time):
                f = self.external_force(float(tm), q[m], qd[m])
                assert f is not None
                forces.append(np.linalg.norm(f[:, 0:3], axis=1))
                speeds.append(np.linalg.norm(self.wind(float(tm), q[m][:, 0:3]), axis=1))
            out["wind"] = {
                "max_wind_speed": float(np.max(speeds)),
                "max_drag_force": float(np.max(forces)),
                "mean_drag_force": float(np.mean(forces)),
            }
        failed = {}
        for i, (mode, point, tf) in self._failed.items():
            failed[str(i)] = {"mode": mode, "time": tf, "position": point.tolist()}
        if failed:
            out["failed"] = failed
        return out


def _dead(act: Actuation, fall: np.ndarray) -> Actuation:
    """Zero rotor thrusts and joint torques of the fallen agents."""
    thrusts = act.rotor_thrusts.copy()
    torques = act.joint_torques.copy()
    sat, joint_sat = act.saturated.copy(), act.joint_saturated.copy()
    thrusts[fall] = 0.0
    torques[fall] = 0.0
    sat[fall] = False
    joint_sat[fall] = False
    return Actuation(thrusts, torques, sat, joint_sat)


@dataclass(frozen=True)
class FaultMonitor(Monitor):
    """The run's monitor, without flip checks on agents that have fallen."""

    fault: Any = None

    def check(self, t: float, x: np.ndarray) -> Any:
        fall = self.fault.falling if self.fault is not None else None
        if fall is not None and fall.any():
            x = x.copy()
            x[fall, 3:5] = 0.0
        return super().check(t, x)


# ----------------------------------------------------------------- building
def attach_faults(team: Any, scenario: Any, graph_a: Graph, graph_b: Graph) -> FaultModel | None:
    """Build the scenario's FaultModel and hang it on ``team`` (None when no fault is on)."""
    cfg = scenario.faults
    if not cfg.any_active:
        team.faults = None
        return None
    seed = int(cfg.seed if cfg.seed is not None else scenario.seed)
    n = team.n
    a = np.asarray(graph_a.adjacency)
    b = np.asarray(graph_b.adjacency)
    for k, loss in enumerate(cfg.edge_loss):
        i, j = loss.edge
        in_a, in_b = a[i, j] > 0.0, b[i, j] > 0.0
        wanted = {"both": in_a or in_b, "position": in_a, "velocity": in_b}[loss.graphs]
        if not wanted:
            raise QuadmanipInputError(
                f"faults.edge_loss.{k}.edge: ({i}, {j}) is not an edge of the "
                f"{'graphs' if loss.graphs == 'both' else loss.graphs + ' graph'}; "
                f"the position graph's edges are {graph_a.edges}"
            )
    sampled = scenario.control.rate is not None
    act = cfg.actuators
    if act.active:
        lim = team.actuators.rotor_limits
        low = act.thrust_min if act.thrust_min is not None else lim.low
        high = act.thrust_max if act.thrust_max is not None else lim.high
        if low is not None and high is not None and low > high:
            raise QuadmanipInputError(
                f"faults.actuators.thrust_min: {low:g} N is above thrust_max = {high:g} N; "
                "give thrust_min <= thrust_max"
            )
        torque = act.joint_torque_limit
        if torque is None:
            torque = team.actuators.joint_torque_limit
        team.actuators = dataclasses.replace(
            team.actuators, rotor_limits=RotorLimits(low, high), joint_torque_limit=torque
        )
    s = cfg.sensing
    noise = None
    if cfg.noise_active:
        noise = SensingNoise(seed, n, s.position_noise, s.attitude_noise, s.velocity_noise,
                             s.noise_rate)
    wind = drag = None
    if cfg.wind.active:
        wind = Wind.from_config(cfg.wind, seed)
        drag = drag_coefficients(team.robot, cfg.wind.drag)
    model = FaultModel(
        config=cfg, seed=seed, n=n, n_dof=team.n_dof, sampled=sampled,
        message_rate=float(scenario.control.rate) if sampled else float(cfg.message_rate),
        base=team.controller, graph_a=a, graph_b=b,
        detection_radius=float(scenario.avoidance.detection_radius),
        safe_distance=float(scenario.avoidance.safe_distance),
        robot=team.robot, noise=noise, wind=wind, drag=drag,
    )
    team.faults = model
    return model


# ----------------------------------------------------------------- summary
def _surviving_formation(result: Any, failed: set[int]) -> tuple[np.ndarray, list]:
    """Formation error over the original position-graph edges between agents still flying."""
    adj = np.asarray(result.position_adjacency, dtype=float)
    n = adj.shape[0]
    edges = [(i, j) for i, j in combinations(range(n), 2)
             if (adj[i, j] > 0 or adj[j, i] > 0) and i not in failed and j not in failed]
    p = np.asarray(result.positions, dtype=float)
    off = np.asarray(result.offsets, dtype=float)
    if not edges or p.shape[0] == 0:
        return np.full(p.shape[0], np.nan), edges
    i, j = np.array(edges).T
    err = np.linalg.norm((p[:, i] - p[:, j]) - (off[i] - off[j]), axis=-1)
    return err.max(axis=1), edges


def fault_summary(result: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The summary's ``faults`` entry: every active fault, what it did, and the outcome."""
    from quadmanip.analysis.metrics import FORMATION_TOLERANCE, _float, settling_time

    scenario = result.scenario
    cfg = getattr(scenario, "faults", None)
    if cfg is None or not cfg.any_active:
        return {"active": []}
    extra = result.extra.get("faults", {}) if isinstance(result.extra, dict) else {}
    events = extra.get("events", [])
    n = result.n_agents
    time = np.asarray(result.time, dtype=float)
    t_end = float(time[-1]) if time.size else 0.0
    positions = np.asarray(result.positions, dtype=float)
    active: list[dict[str, Any]] = []

    def happened(prefix: str) -> list[dict[str, Any]]:
        return [e for e in events if e["fault"] == prefix]

    for k, loss in enumerate(cfg.edge_loss):
        hits = happened(f"edge_loss.{k}")
        active.append({
            "type": "edge_loss", "edge": list(loss.edge), "time": loss.time,
            "graphs": loss.graphs, "applied": bool(hits),
            "what": "; ".join(h["what"] for h in hits) or f"not reached (run ended at {t_end:g} s)",
        })
    if cfg.message_delay > 0.0:
        active.append({"type": "message_delay", "delay": cfg.message_delay,
                       "what": f"neighbours' p, ṗ and s_α arrive {cfg.message_delay:g} s late"})
    if cfg.drop_probability > 0.0:
        entry: dict[str, Any] = {"type": "message_drop", "probability": cfg.drop_probability}
        entry.update(extra.get("messages", {}))
        active.append(entry)
    failed: set[int] = set()
    for k, failure in enumerate(cfg.agent_failure):
        hits = happened(f"agent_failure.{k}")
        entry = {"type": "agent_failure", "agent": failure.agent, "time": failure.time,
                 "mode": failure.mode, "applied": bool(hits)}
        if hits and time.size:
            failed.add(failure.agent)
            i = failure.agent
            after = time >= failure.time - _EPS
            if n > 1 and after.any():
                others = [j for j in range(n) if j != i]
                d = np.linalg.norm(
                    positions[after][:, others] - positions[after][:, [i]], axis=-1
                )
                entry["min_distance_to_others"] = _float(d.min())
                entry["closest_agent"] = int(others[int(np.argmin(d.min(axis=0)))])
            start = np.asarray(extra.get("failed", {}).get(str(i), {}).get(
                "position", positions[after][0, i]))
            entry["position_at_failure"] = [float(v) for v in start]
            entry["final_position"] = [float(v) for v in positions[-1, i]]
            entry["displacement_since_failure"] = _float(
                np.linalg.norm(positions[-1, i] - start))
        entry["what"] = hits[0]["what"] if hits else f"not reached (run ended at {t_end:g} s)"
        active.append(entry)
    s = cfg.sensing
    if cfg.noise_active:
        active.append({"type": "sensing_noise", "position_sigma": s.position_noise,
                       "velocity_sigma": s.velocity_noise, "attitude_sigma": s.attitude_noise,
                       "rate_hz": s.noise_rate, "seed": extra.get("seed")})
    if s.range is not None:
        active.append({"type": "sensing_range", "range": s.range,
                       "detection_radius": _float(result.detection_radius),
                       "what": ("avoidance senses agents within "
                                f"{min(s.range, float(result.detection_radius)):g} m")})
    if cfg.wind.active:
        w = cfg.wind
        entry = {"type": "wind", "velocity": list(w.velocity),
                 "gusts": [g.model_dump() for g in w.gusts],
                 "turbulence": w.turbulence.model_dump(), "drag": w.drag.model_dump(),
                 "centroid_drift": summary.get("formation_centroid_drift")}
        entry.update(extra.get("wind", {}))
        active.append(entry)
    if cfg.actuators.active:
        a = cfg.actuators
        active.append({"type": "actuator_limits", "thrust_min": a.thrust_min,
                       "thrust_max": a.thrust_max, "joint_torque_limit": a.joint_torque_limit,
                       "rotor_saturated_fraction": summary.get("saturated_fraction"),
                       "joint_saturated_fraction": summary.get("joint_saturated_fraction")})

    err, edges = _surviving_formation(result, failed)
    ftime = settling_time(time, err, FORMATION_TOLERANCE) if time.size else None
    min_d = summary.get("min_pair_distance")
    r = summary.get("safe_distance")
    outcome = {
        "status": summary.get("status"),
        "collisions": summary.get("collisions"),
        "formation_agents": [i for i in range(n) if i not in failed],
        "formation_edges": [list(e) for e in edges],
        "formation_reached": ftime is not None,
        "formation_time": ftime,
        "formation_error_final": _float(err[-1]) if err.size else None,
        "formation_tolerance": FORMATION_TOLERANCE,
        "min_pair_distance": min_d,
        "safe_distance": r,
        "min_distance_margin": (min_d - r) if min_d is not None and r is not None else None,
    }
    return {"active": active, "outcome": outcome}
