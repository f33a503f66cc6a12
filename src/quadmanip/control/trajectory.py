"""The formation's reference: a virtual leader's path r(t) and the team's shape δ(t).

Both are smooth in time, so what the agents are asked to follow stays physical:

* :class:`ReferencePath` — the formation centre's reference r(t), ṙ(t), r̈(t): hold a point,
  or pass through waypoints on straight segments, each a minimum-jerk time law
  (the quintic 10x³ − 15x⁴ + 6x⁵, zero velocity and acceleration at both ends), timed so
  that no segment's peak speed (1.875 L/T) exceeds ``speed``; ``closed`` returns to the
  first waypoint and repeats.
* :class:`ShapeSchedule` — the offsets δ_i(t) of (45)/(76): the starting shape, then each
  change blended in over its own duration by the same quintic (line → square → diamond).

Plain functions of time, known in full to the pinned agents (the reference) and to each
agent for its own offset; how the others learn the reference is the simulator's
(sim/fast/tracking.py, docs/transport.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "MIN_JERK_PEAK",
    "ReferencePath",
    "ShapeChange",
    "ShapeSchedule",
    "TrackingSettings",
    "min_jerk",
]

#: A minimum-jerk move of length L over T peaks at 1.875 L/T (at its midpoint).
MIN_JERK_PEAK = 1.875


def min_jerk(x: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(x) = 10x³ − 15x⁴ + 6x⁵ on [0, 1] (clamped) with ds/dx and d²s/dx²."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    x2 = x * x
    s = x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    ds = 30.0 * x2 * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return np.asarray(s), np.asarray(ds), np.asarray(dds)


@dataclass(frozen=True)
class ReferencePath:
    """r(t) through ``waypoints`` (k, 3) from ``start_time``, at most ``speed`` m/s.

    One waypoint: hover there. Each segment lasts max(L/speed · 1.875, ``min_segment``)
    seconds; ``dwell`` seconds are held at each waypoint reached. ``closed``: after the
    last waypoint the path returns to the first and repeats for ever; otherwise it holds
    the last one.
    """

    waypoints: np.ndarray
    speed: float = 1.0
    start_time: float = 0.0
    dwell: float = 0.0
    closed: bool = False
    min_segment: float = 1.0
    _knots: np.ndarray = field(init=False, repr=False)
    _points: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        if self.closed and len(pts) > 1:
            pts = np.vstack([pts, pts[:1]])
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        durations = np.maximum(MIN_JERK_PEAK * lengths / self.speed, self.min_segment)
        # each segment: [dwell at its start, move]; knots are the moves' start/end times
        starts = np.concatenate([[0.0], np.cumsum(durations + self.dwell)])[:-1] + self.dwell
        knots = np.stack([starts, starts + durations], axis=1) if len(lengths) else np.zeros((0, 2))
        object.__setattr__(self, "_knots", knots)
        object.__setattr__(self, "_points", pts)

    @property
    def duration(self) -> float:
        """Seconds from ``start_time`` to the end of the last move (one lap if closed)."""
        return float(self._knots[-1, 1]) if len(self._knots) else 0.0

    @property
    def length(self) -> float:
        """The path's length in metres (one lap if closed)."""
        return float(np.linalg.norm(np.diff(self._points, axis=0), axis=1).sum())

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r, ṙ, r̈) at time t, each (3,)."""
        pts, knots = self._points, self._knots
        if not len(knots):
            return pts[0].copy(), np.zeros(3), np.zeros(3)
        tau = float(t) - self.start_time
        lap = self.duration + self.dwell
        if self.closed and tau > lap:
            tau = tau % lap
        if tau <= knots[0, 0]:
            return pts[0].copy(), np.zeros(3), np.zeros(3)
        k = int(np.searchsorted(knots[:, 0], tau, side="right")) - 1
        t0, t1 = knots[k]
        if tau >= t1:
            return pts[k + 1].copy(), np.zeros(3), np.zeros(3)
        span = t1 - t0
        s, ds, dds = min_jerk((tau - t0) / span)
        delta = pts[k + 1] - pts[k]
        return pts[k] + s * delta, (ds / span) * delta, (dds / span**2) * delta


@dataclass(frozen=True)
class ShapeChange:
    """From ``time``, blend the offsets into ``offsets`` (n, 3) over ``duration`` seconds."""

    time: float
    offsets: np.ndarray
    duration: float


@dataclass(frozen=True)
class ShapeSchedule:
    """δ(t), δ̇(t), δ̈(t) (n, 3) each: ``initial``, then each of ``changes`` in time order."""

    initial: np.ndarray
    changes: Sequence[ShapeChange] = ()

    @property
    def static(self) -> bool:
        return not self.changes

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        delta = np.asarray(self.initial, dtype=float)
        rate = np.zeros_like(delta)
        acc = np.zeros_like(delta)
        for change in self.changes:
            if t <= change.time:
                break
            s, ds, dds = min_jerk((t - change.time) / change.duration)
            step = np.asarray(change.offsets, dtype=float) - delta
            if t < change.time + change.duration:
                d = change.duration
                return delta + s * step, (ds / d) * step, (dds / d**2) * step
            delta = np.asarray(change.offsets, dtype=float)
        return delta, rate, acc


@dataclass(frozen=True)
class TrackingSettings:
    """The plain parts of formation tracking a run carries (sim/spec.py's RunSpec).

    ``path``: the leader's r(t) (None: no leader, only the shape moves); ``shapes``: δ(t);
    ``pinned`` (n,) bool; ``gain``/``velocity_gain``: k_r, k_v; ``hops`` (n,): each agent's
    distance in hops from the nearest pinned agent over graph A (0 for the pinned).
    """

    path: ReferencePath | None
    shapes: ShapeSchedule
    pinned: np.ndarray
    gain: float
    velocity_gain: float
    hops: np.ndarray
    ramp: float = 0.0  # the pinning gains rise over this time (smoothstep); 0: a step

    def pinning_scale(self, t: float) -> float:
        """The pinning gains' factor at t: smoothstep(t/ramp), 1 without a ramp."""
        if self.ramp <= 0.0:
            return 1.0
        x = min(max(t / self.ramp, 0.0), 1.0)
        return x * x * (3.0 - 2.0 * x)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r, ṙ, r̈) of the leader at t, each (3,) (zeros without a leader)."""
        if self.path is None:
            return np.zeros(3), np.zeros(3), np.zeros(3)
        return self.path(t)
