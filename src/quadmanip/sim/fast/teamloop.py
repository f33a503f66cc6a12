"""Many control periods of a small team per C call (issue 12): the Python side.

:class:`SmallTeamLoop` drives ``quadmanip_team_loop`` (:mod:`.loopkernel`, compiled into
the sampled library) for :func:`quadmanip.sim.fast.run.run_sampled_fast`: one call runs
the periods up to the next logged sample, so Python is entered once per sample. What
the C needs and numpy already knows comes from the team's own code, never a second
transcription: the messages' matrices from :func:`.messages.linear_blocks` on the team's
graphs, their constant parts from :meth:`FastTeam.messages` at the zero state, the
references from :meth:`FastTeam.reference` and the soft start's s(t) from
:func:`quadmanip.control.references.smoothstep`, as :class:`SoftStart` evaluates it.

:func:`obstacle` says when it cannot run (then the Python loop runs): more than
:data:`MAX_AGENTS` agents, faults, a safety filter other than the potential "apf", a
per-agent safety filter, the CasADi VM (no C), or a monitor other than the plain one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadmanip.control.laws import law_source_key
from quadmanip.control.references import SoftStart, smoothstep
from quadmanip.control.safety.apf import ArtificialPotential
from quadmanip.sim.fast.messages import linear_blocks
from quadmanip.sim.fast.pairs import Pairs
from quadmanip.sim.fast.team import SMALL_TEAM, FastTeam, sampled_library
from quadmanip.sim.monitor import DIVERGENCE_BOUND, Monitor
from quadmanip.sim.signals import Signals

__all__ = ["MAX_AGENTS", "SIGNAL_ORDER", "SmallTeamLoop", "obstacle"]

#: Up to this many agents the sampled loop runs in C (every pair searched, as the team).
MAX_AGENTS = SMALL_TEAM
#: Where (φ_d, thrust, thrust_raw, torque, torque_raw, u) sit among cl_control's outputs.
SIGNAL_ORDER = (4, 0, 1, 2, 3, 5)


def _potential(team: FastTeam) -> tuple[float, float] | None:
    """(R, r) of the team's potential "apf"; None without avoidance (ValueError: another
    safety filter)."""
    if team.avoidance is None:
        return None
    flt = team.safety
    if flt is None:  # the team's default filter: the potential of (R, r)
        return float(team.avoidance[0]), float(team.avoidance[1])
    if type(flt) is not ArtificialPotential:
        raise ValueError(type(flt).__name__)
    return float(flt.radius), float(flt.safe_distance)


def obstacle(team: FastTeam, monitor: Any, plant: Any = None) -> str | None:
    """Why the small-team C loop cannot run this sampled team (None: it can); ``plant``:
    one other than the team's own compiled one (None), e.g. MuJoCo's."""
    if team.mode != "sampled":
        return "a continuous team"
    if plant is not None:
        return f"a plant of its own ({type(plant).__name__}: stepped from Python each period)"
    if team.n > MAX_AGENTS:
        return f"more than {MAX_AGENTS} agents"
    if team.faults is not None or getattr(monitor, "fault", None) is not None:
        return "faults"
    if type(monitor) is not Monitor:
        return "a monitor of its own"
    if getattr(team, "agent_filter", None) is not None:
        return "a per-agent safety filter"
    if getattr(team, "tracking", None) is not None:
        return "formation tracking (a leader or a moving shape: sim/fast/tracking.py)"
    if team.reach is not None or team.mute is not None:
        return "a sensing range or agents without avoidance"
    try:
        _potential(team)
    except ValueError as exc:
        return f"the safety filter {exc}"
    if type(team.soft_start) is not SoftStart:
        return "a soft start of its own"
    if getattr(_library(team), "team_loop", None) is None:
        return "no C loop in this backend (CasADi VM)"
    return None


def soft_start_values(soft_start: SoftStart, times: np.ndarray) -> np.ndarray:
    """s(t) of :class:`SoftStart` at every time, vectorised (the same numbers)."""
    if soft_start.duration <= 0.0:
        return np.ones(times.shape)
    return np.asarray(smoothstep(times / soft_start.duration)[0], dtype=float)


def _library(team: FastTeam) -> Any:
    """The team's sampled kernels (the same cached library its own calls use)."""
    return sampled_library(team.spec, team.law_name, law_source_key(team.law_name) or "", team.vm)


def _addr(a: np.ndarray) -> int:
    return int(a.ctypes.data)


class SmallTeamLoop:
    """The sampled loop of ``team`` in C, period ``period``, ``sub`` RK4 sub-steps of h.

    ``rate_on``: φ̇_d from the filter (its state z updated each period with ``blend``),
    ``par`` the kernels' parameters to match; ``last``: the run's last period (no plant
    step after it).
    """

    def __init__(
        self,
        team: FastTeam,
        monitor: Monitor,
        *,
        period: float,
        sub: int,
        h: float,
        rate_on: bool,
        par: np.ndarray,
        blend: float,
        last: int,
    ) -> None:
        self.team, self.period, self.sub, self.last = team, period, sub, last
        self.lib = _library(team)
        self._fun = self.lib.team_loop
        self._offsets = self.lib["cl_control"].offsets
        self._cw = int(self._offsets[-1])
        n, k = team.n, team.n_dof
        w_pos, w_rest = linear_blocks(
            team.lap_a, team.lap_b, team.arm, k, team.width, team.k2, team.lambda_alpha
        )
        csr = []
        for mat in (w_pos, w_rest):
            mat = mat.tocsr()
            mat.sort_indices()
            csr += [
                np.ascontiguousarray(mat.indptr, dtype=np.int64),
                np.ascontiguousarray(mat.indices, dtype=np.int64),
                np.ascontiguousarray(mat.data, dtype=float),
            ]
        self._zero_q = np.zeros((n, k))
        self._zero_ref = np.zeros((n, team.p))
        self._none = Pairs(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0))
        # s = 1 at t = ∞ for every SoftStart: the messages' constant of the zero state with
        # the consensus in full and no joint reference is the position part c_pos
        self._c_pos = self._constant(self._zero_ref, self._zero_ref)
        self._c_rest: dict[int, tuple[Any, ...]] = {}
        # the C's buffers, their addresses taken once (a.ctypes.data costs µs per call)
        self._x = np.zeros((n, 2 * k))
        self._z = np.zeros((n, 3))
        self._m = np.zeros((n, max(1, team.memory_size)))
        self._ctl = np.zeros((n, self._cw))
        self._x_log = np.zeros((n, 2 * k))
        self._min_d2 = np.full(1, math.inf)
        self._counts = np.zeros(2, dtype=np.int64)  # reached, steps
        self._par = np.ascontiguousarray(par, dtype=float)
        self._one = np.ones(1)
        self._per_period: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._keep = [*csr]
        pot = _potential(team)
        big, small = (0.0, 0.0) if pot is None else pot
        safe = monitor.safe_distance
        self._args: list[Any] = [
            n, _addr(self._x), _addr(self._z), _addr(self._m),
            0, 0, last,  # k0, k1 (4, 5)
            0, 0, 0, 0, 0, 0,  # scale, ref, c_rest and their strides (7 … 12)
            _addr(self._c_pos), *[_addr(a) for a in csr],
            _addr(self._par), 1 if rate_on else 0, float(blend),
            1 if pot is not None else 0, big * big, small * small,
            float(h), int(sub), DIVERGENCE_BOUND, float(monitor.flip_angle), safe * safe,
            _addr(self._ctl), _addr(self._x_log), _addr(self._min_d2),
            _addr(self._counts), _addr(self._counts) + 8,
        ]  # fmt: skip
        self._scale_one = (_addr(self._one), 0)

    def _constant(self, alpha_d: np.ndarray, alpha_d_rate: np.ndarray) -> np.ndarray:
        """The messages of the zero state at s = 1 (flat, n·m)."""
        t = self.team
        w = t.messages(math.inf, self._zero_q, self._zero_q, alpha_d, alpha_d_rate, self._none)
        return np.ascontiguousarray(w, dtype=float).reshape(-1)

    def _rest(self, ref: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[Any, ...]:
        """(α_d, c_rest(t), address of [α_d, α̇_d], address of c_rest): c_rest is the
        constant's part that the soft start does not scale (exact: the position rows
        cancel, the arm rows of c_pos are zero)."""
        key = id(ref[0])
        hit = self._c_rest.get(key)
        if hit is not None and hit[0] is ref[0]:
            return hit
        out = self._constant(ref[0], ref[1]) - self._c_pos
        both = np.ascontiguousarray(ref[2], dtype=float)
        entry = (ref[0], out, _addr(both), _addr(out), both)
        if not ref[0].flags.writeable:  # a cached reference (a step's): safe to keep
            self._c_rest[key] = entry
        return entry

    def _buffers(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-period (s, [α_d, α̇_d], c_rest) buffers for ``count`` periods."""
        have = self._per_period
        if have is None or have[0].shape[0] < count:
            size = max(count, 2 * (0 if have is None else have[0].shape[0]))
            team = self.team
            have = (
                np.zeros(size),
                np.zeros((size, team.n * 2 * team.p)),
                np.zeros((size, self._c_pos.size)),
            )
            self._per_period = have
        return have

    def run(
        self,
        x: np.ndarray,
        z: np.ndarray | None,
        memory: np.ndarray | None,
        k0: int,
        k1: int,
    ) -> tuple[int, int, int, Signals | None, np.ndarray | None]:
        """Periods k0 … k1 from state x (updated in place, with z and the law's memory).

        Returns (status, reached, steps, signals, x): status 0: period k1 ran, its
        signals and its state (before its plant step) are returned for the log (views of
        this loop's buffers, valid until the next call); 1: a cheap event check fired at
        period ``reached`` before its controller ran (x, z and the memory are that
        period's): Python runs it. ``steps``: plant steps taken.
        """
        team = self.team
        period = self.period
        args = self._args
        count = k1 - k0 + 1
        first = team.reference(k0 * period)
        if team.joint_reference.shape == "step" and first[2] is team.reference(k1 * period)[2]:
            entry = self._rest(first)
            args[9], args[10], args[11], args[12] = entry[2], 0, entry[3], 0
        else:  # a ramp, or the step's switch inside this stretch: one per period
            _, refs, rests = self._buffers(count)
            for i in range(count):
                entry = self._rest(team.reference((k0 + i) * period))
                refs[i] = entry[4].reshape(-1)
                rests[i] = entry[1]
            args[9], args[10] = _addr(refs), refs.shape[1]
            args[11], args[12] = _addr(rests), rests.shape[1]
        if team.soft_start.duration <= 0.0:
            args[7], args[8] = self._scale_one
        else:
            scale = self._buffers(count)[0]
            times = np.arange(k0, k1 + 1) * period
            scale[:count] = soft_start_values(team.soft_start, times)
            args[7], args[8] = _addr(scale), 1
        args[4], args[5] = k0, k1
        self._x[...] = x
        if z is not None:
            self._z[...] = z
        if memory is not None:
            self._m[...] = memory
        status = self._fun(*args)
        if status < 0:
            raise RuntimeError(f"the small-team sampled loop failed ({status})")
        x[...] = self._x
        if z is not None:
            z[...] = self._z
        if memory is not None:
            memory[...] = self._m
        reached, steps = int(self._counts[0]), int(self._counts[1])
        if status == 1:
            return 1, reached, steps, None, None
        alpha_d = team.reference(k1 * period)[0]
        sig = team.signals(self._ctl, self._offsets, SIGNAL_ORDER, alpha_d)
        return 0, reached, steps, sig, self._x_log

    def closest_distance(self) -> float:
        """The closest approach over the periods run so far (inf: none, or one agent)."""
        return math.sqrt(float(self._min_d2[0]))
