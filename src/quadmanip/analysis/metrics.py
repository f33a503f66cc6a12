"""The numbers a paper's table would quote about one run, as plain JSON-ready values.

:func:`summarize` turns a :class:`quadmanip.sim.result.Result` into a flat dict of floats,
ints, strings, ``None`` and lists of event dicts: no numpy scalars and no NaN (a quantity
that cannot be computed, e.g. the pair distance of a single agent, is ``None``).

Definitions (positions are the quadrotor centres of mass, eq. 7):

* formation error e(t) = max over edges (i < j, a_ij > 0 or a_ji > 0 in the position
  graph) of ‖(p_i − p_j) − (δ_i − δ_j)‖; the *formation time* is the first logged time
  after which e stays below :data:`FORMATION_TOLERANCE` up to the last sample.
* tilt = arccos(cos φ cos θ), the angle between the body z axis and the world z axis.
* joint error e_α(t) = max over agents and joints of |α − α_d(t)|; the *joint time* is the
  first logged time after which e_α stays below :data:`JOINT_TOLERANCE`.
* collisions: distinct episodes, per pair, of distance ≤ r (the safe distance), from the
  logged samples and from the run's ``collision`` events (an event inside, or one sample
  next to, a logged episode of the same pair is the same episode).
* body clearance and assembly gap (``min_body_clearance``, ``assembly_gap``, …, and a
  ``body_collision`` event per overlap): :mod:`quadmanip.analysis.clearance_report`,
  defined in docs/metrics.md.
* backend: what computed the run, from ``result.extra["backend"]``: "compiled" (the C
  kernels) or "casadi-vm" (the same CasADi functions in CasADi's virtual machine, where
  no C compiler is found or asked for; "reference" in runs of the numpy test oracle);
  None for a Result that does not say.
* plant: which plant the loop drove, from ``result.extra["plant"]``: "native" (the
  compiled RK4) or "mujoco" (``[plant] engine``, docs/mujoco.md).
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Any

import numpy as np

from quadmanip.analysis.tracking import offsets_at, tracking_summary
from quadmanip.io.derived import (
    DENSE_PAIRS_MAX,
    event_to_dict,
    pair_minimum,
    pair_stats,
    plain_float,
    plain_value,
)

FORMATION_TOLERANCE = 0.05  # m
JOINT_TOLERANCE = 0.01  # rad

__all__ = [
    "DENSE_PAIRS_MAX",
    "FORMATION_TOLERANCE",
    "JOINT_TOLERANCE",
    "close_pairs",
    "collision_episodes",
    "event_to_dict",
    "formation_edges",
    "formation_error",
    "joint_error",
    "pair_minimum",
    "settling_time",
    "summarize",
    "tilt_deg",
]


# ----------------------------------------------------------------- plain values
def _finite_min(values: np.ndarray) -> float | None:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(arr.min()) if arr.size else None


def _finite_max(values: np.ndarray) -> float | None:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(arr.max()) if arr.size else None


# ----------------------------------------------------------------- time series
def formation_edges(result: Any) -> list[tuple[int, int]]:
    """Edges (i < j) of the position graph: a_ij > 0 or a_ji > 0, in row-major order.

    ``position_adjacency`` may be dense or ``scipy.sparse`` (large teams).
    """
    adj = result.position_adjacency
    n = result.n_agents
    if hasattr(adj, "tocoo"):  # scipy.sparse
        if adj.shape != (n, n):
            return []
        coo = adj.tocoo()
        keep = coo.data > 0
        i, j = coo.row[keep], coo.col[keep]
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        code = np.unique(lo[lo != hi].astype(np.int64) * n + hi[lo != hi])
        return [(int(c // n), int(c % n)) for c in code]
    adj = np.asarray(adj, dtype=float)
    if adj.shape != (n, n):
        return []
    linked = (adj > 0) | (adj.T > 0)
    i, j = np.nonzero(np.triu(linked, k=1))
    return [(int(a), int(b)) for a, b in zip(i, j, strict=True)]


def formation_error(result: Any) -> np.ndarray:
    """(T,) max over position-graph edges of ‖(p_i − p_j) − (δ_i − δ_j)‖ in m.

    NaN at every sample when the graph has no edge (a single agent).
    """
    p = np.asarray(result.positions, dtype=float)
    offsets = offsets_at(result)  # (T, n, 3): δ(t) under [[shape_changes]]
    edges = formation_edges(result)
    if not edges:
        return np.full(p.shape[0], np.nan)
    i, j = np.array(edges).T
    dev = (p[:, i, :] - p[:, j, :]) - (offsets[:, i] - offsets[:, j])
    return np.linalg.norm(dev, axis=-1).max(axis=1)


def tilt_deg(result: Any) -> np.ndarray:
    """(T, n) tilt of each quadrotor, arccos(cos φ cos θ), in degrees."""
    euler = np.asarray(result.euler, dtype=float)
    c = np.cos(euler[..., 0]) * np.cos(euler[..., 1])
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def joint_error(result: Any) -> np.ndarray:
    """(T,) max over agents and joints of |α − α_d,final| in rad (NaN without joints).

    Measured against the final target (the last logged α_d), so ``joint_time`` is when the
    arms reach the assembly pose, whether α_d arrived as a step or a ramp.
    """
    alpha = np.asarray(result.joints, dtype=float)
    target = np.asarray(result.joint_targets, dtype=float)
    if alpha.ndim < 3 or alpha.shape[-1] == 0 or alpha.shape[1] == 0:
        return np.full(alpha.shape[0], np.nan)
    return np.abs(alpha - target[-1]).reshape(alpha.shape[0], -1).max(axis=1)


def settling_time(time: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """First logged time after which ``error < tolerance`` holds up to the last sample.

    ``None`` when the last sample is not within tolerance (or nothing was logged). NaN
    counts as outside the tolerance.
    """
    time = np.asarray(time, dtype=float)
    error = np.asarray(error, dtype=float)
    if time.size == 0:
        return None
    inside = np.isfinite(error) & (error < tolerance)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return plain_float(time[k])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) index ranges of the True runs of a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    diff = np.diff(padded)
    starts = np.flatnonzero(diff == 1)
    ends = np.flatnonzero(diff == -1) - 1
    return [(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def close_pairs(result: Any, radius: float) -> np.ndarray:
    """(K, 3) int rows (sample, i, j), i < j, of every pair within ``radius`` at a sample,
    sorted by (i, j, sample): from the run's pair record when ``radius`` is the safe
    distance it recorded, else by a k-d tree per sample."""
    stats = pair_stats(result)
    if stats is not None and radius == float(result.safe_distance):
        rows = np.array([(k, i, j) for k, i, j, _ in stats.close], dtype=np.int64)
    else:
        from scipy.spatial import cKDTree

        p = np.asarray(result.positions, dtype=float)
        found = []
        for k in range(p.shape[0]):
            ok = np.flatnonzero(np.all(np.isfinite(p[k]), axis=1))
            if ok.size < 2:
                continue
            hit = cKDTree(p[k, ok]).query_pairs(radius, output_type="ndarray")
            if hit.size:
                ij = np.sort(ok[hit], axis=1)
                found.append(np.column_stack([np.full(len(ij), k), ij]))
        rows = np.concatenate(found) if found else np.zeros((0, 3), dtype=np.int64)
    rows = rows.reshape(-1, 3)
    return rows[np.lexsort((rows[:, 0], rows[:, 2], rows[:, 1]))] if rows.size else rows


def collision_episodes(result: Any) -> list[dict[str, Any]]:
    """Distinct pair-collision episodes (distance ≤ r), from samples and events.

    Each episode is ``{"agents": [i, j], "start": t0, "end": t1, "source": ...}`` with
    ``source`` "samples", "event" or "samples+event". An event whose agents are not a pair
    is matched against any pair's episode near its time.
    """
    time = np.asarray(result.time, dtype=float)
    n = result.n_agents
    r = float(result.safe_distance)
    episodes: list[dict[str, Any]] = []
    large = n > DENSE_PAIRS_MAX
    dist = result.pair_distances() if time.size and n >= 2 and not large else None
    close = close_pairs(result, r) if time.size and n >= 2 and large else None
    if dist is not None:
        for i, j in combinations(range(n), 2):
            d = dist[:, i, j]
            for s, e in _runs(np.isfinite(d) & (d <= r)):
                episodes.append(
                    {
                        "agents": [i, j],
                        "start": float(time[s]),
                        "end": float(time[e]),
                        "source": "samples",
                        "_idx": (s, e),
                    }
                )
    if close is not None and close.size:
        # the same runs per pair, from the sparse list of pairs within r
        keys = close[:, 1] * n + close[:, 2]
        for key in np.unique(keys):
            mask = np.zeros(time.size, dtype=bool)
            mask[close[keys == key, 0]] = True
            i, j = int(key // n), int(key % n)
            for s, e in _runs(mask):
                episodes.append(
                    {
                        "agents": [i, j],
                        "start": float(time[s]),
                        "end": float(time[e]),
                        "source": "samples",
                        "_idx": (s, e),
                    }
                )
    positions = np.asarray(result.positions) if close is not None else None

    def window(idx: tuple[int, int]) -> tuple[float, float]:
        s, e = idx
        lo = time[s - 1] if s > 0 else -math.inf
        hi = time[e + 1] if e + 1 < time.size else math.inf
        return float(lo), float(hi)

    def separated(pair: list[int] | None, t0: float, t1: float) -> bool:
        """Whether a logged sample strictly between t0 and t1 has the pair apart (> r)."""
        between = (time > t0) & (time < t1)
        if close is not None and positions is not None and between.any():
            if pair is None:
                dmin, _ = pair_minimum(result)
                return bool(np.any(np.isfinite(dmin[between]) & (dmin[between] > r)))
            i, j = pair
            apart = between & np.all(np.isfinite(positions[:, [i, j]]), axis=(1, 2))
            near = close[(close[:, 1] == min(i, j)) & (close[:, 2] == max(i, j)), 0]
            apart[near] = False
            return bool(apart.any())
        if dist is None:
            return False
        if not between.any():
            return False
        if pair is None:
            iu, ju = np.triu_indices(n, k=1)
            d = dist[between][:, iu, ju].min(axis=1)
        else:
            d = dist[between, pair[0], pair[1]]
        return bool(np.any(np.isfinite(d) & (d > r)))

    unmatched: dict[tuple[int, ...] | None, list[tuple[float, list[int]]]] = {}
    for event in result.events:
        if getattr(event, "kind", None) != "collision":
            continue
        t = float(event.time)
        agents = sorted({int(a) for a in event.agents})
        pairs: list[list[int] | None] = [list(p) for p in combinations(agents, 2)] or [None]
        for pair in pairs:
            matched = False
            for ep in episodes:
                if "_idx" not in ep or (pair is not None and ep["agents"] != pair):
                    continue
                lo, hi = window(ep["_idx"])
                if math.isfinite(t) and lo <= t <= hi:
                    ep["source"] = "samples+event"
                    matched = True
            if not matched:
                key = tuple(pair) if pair is not None else None
                unmatched.setdefault(key, []).append((t, pair if pair is not None else agents))

    # Events of one pair with no logged sample between them that has the pair apart are
    # one episode (a simulator may report the same contact more than once).
    for key, hits in unmatched.items():
        hits.sort(key=lambda h: (not math.isfinite(h[0]), h[0]))
        current: dict[str, Any] | None = None
        for t, agents in hits:
            pair = list(key) if key is not None else None
            if (
                current is not None
                and current["end"] is not None
                and math.isfinite(t)
                and not separated(pair, current["end"], t)
            ):
                current["end"] = t
                continue
            current = {
                "agents": agents,
                "start": plain_float(t),
                "end": plain_float(t),
                "source": "event",
            }
            episodes.append(current)
    for ep in episodes:
        ep.pop("_idx", None)
    return episodes


# ----------------------------------------------------------------- summary
def _plant(result: Any) -> str | None:
    """Which plant the loop drove (``extra["plant"]``: "native" or "mujoco"), or None."""
    extra = getattr(result, "extra", None)
    value = extra.get("plant") if isinstance(extra, dict) else None
    return None if value is None else str(value)


def _backend(result: Any) -> str | None:
    """Which backend ran (``extra["backend"]``), as a string, or None."""
    extra = getattr(result, "extra", None)
    value = extra.get("backend") if isinstance(extra, dict) else None
    return None if value is None else str(value)


def summarize(result: Any) -> dict[str, Any]:
    """The run's headline numbers (see the module docstring for the definitions)."""
    time = np.asarray(result.time, dtype=float)
    n = result.n_agents
    logged = time.size > 0
    r = plain_float(result.safe_distance)

    # Pair distances (large teams: per-sample minima, no (T, n, n) array).
    min_d = min_d_time = None
    if logged and n > DENSE_PAIRS_MAX:
        dmin, _ = pair_minimum(result)
        finite_min = np.where(np.isfinite(dmin), dmin, np.inf)
        k = int(np.argmin(finite_min))
        if math.isfinite(finite_min[k]):
            min_d, min_d_time = float(finite_min[k]), float(time[k])
    elif logged and n >= 2:
        dist = result.pair_distances()
        iu, ju = np.triu_indices(n, k=1)
        pairs = dist[:, iu, ju]
        finite = np.where(np.isfinite(pairs), pairs, np.inf)
        flat = int(np.argmin(finite))
        k = flat // pairs.shape[1]
        if math.isfinite(finite.flat[flat]):
            min_d = float(finite.flat[flat])
            min_d_time = float(time[k])

    # Formation.
    form_err = formation_error(result)
    formation_final = plain_float(form_err[-1]) if logged else None
    formation_time = settling_time(time, form_err, FORMATION_TOLERANCE)
    drift = None
    if logged:
        centroid = np.asarray(result.positions, dtype=float).mean(axis=1)
        drift = plain_float(np.linalg.norm(centroid[-1] - centroid[0]))

    # Attitude and actuation.
    max_tilt = _finite_max(tilt_deg(result)) if logged else None
    thrusts = np.asarray(result.rotor_thrusts, dtype=float)
    saturated = np.asarray(result.saturated, dtype=bool)
    sat_fraction = float(saturated.mean()) if saturated.size else None
    joint_sat = getattr(result, "joint_saturated", None)
    joint_sat = np.asarray(joint_sat, dtype=bool) if joint_sat is not None else np.zeros(0)
    joint_sat_fraction = float(joint_sat.mean()) if joint_sat.size else None

    # Joints.
    alpha = np.asarray(result.joints, dtype=float)
    targets = np.asarray(result.joint_targets, dtype=float)
    joint_final = None
    if logged and alpha.shape[-1] > 0 and n > 0:
        joint_final = _finite_max(np.abs(alpha[-1] - targets[-1]))
        if not np.all(np.isfinite(alpha[-1] - targets[-1])):
            joint_final = None
    joint_time = settling_time(time, joint_error(result), JOINT_TOLERANCE)

    summary: dict[str, Any] = {
        "status": str(result.status),
        "backend": _backend(result),
        "plant": _plant(result),
        "sim_time": plain_float(time[-1]) if logged else None,
        "wall_time": plain_float(result.wall_time),
        "steps": int(result.steps),
        "rhs_evaluations": int(result.rhs_evaluations),
        "n_agents": int(n),
        "min_pair_distance": min_d,
        "min_pair_distance_time": min_d_time,
        "safe_distance": r,
        "detection_radius": plain_float(result.detection_radius),
        "collisions": len(collision_episodes(result)),
        "formation_error_final": formation_final,
        "formation_time": formation_time,
        "formation_tolerance": FORMATION_TOLERANCE,
        "formation_centroid_drift": drift,
        "max_tilt_deg": max_tilt,
        "rotor_thrust_min": _finite_min(thrusts) if thrusts.size else None,
        "rotor_thrust_max": _finite_max(thrusts) if thrusts.size else None,
        "saturated_fraction": sat_fraction,
        "joint_saturated_fraction": joint_sat_fraction,
        "joint_error_final": joint_final,
        "joint_time": joint_time,
        "joint_tolerance": JOINT_TOLERANCE,
    }
    from quadmanip.analysis.clearance_report import clearance_fields  # whole bodies (issue 13)

    body_fields, body_events = clearance_fields(result)
    summary.update(body_fields)
    summary["events"] = [event_to_dict(e) for e in result.events] + list(body_events)
    from quadmanip.analysis.faults import fault_summary  # every active fault and what it did

    summary["faults"] = plain_value(fault_summary(result, summary))
    summary.update(tracking_summary(result))  # with a [reference]: analysis/tracking.py
    if result.extra.get("safety_filter") is not None:  # a per-agent filter's counters
        summary["safety_filter"] = plain_value(result.extra["safety_filter"])
    return summary
