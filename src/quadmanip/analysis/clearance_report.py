"""A run's whole-body clearance and assembly gap, as summary.json fields and events.

:func:`clearance_report` computes them once per Result (the summary and the figure share
it); :func:`clearance_fields` gives the summary's fields and ``body_collision`` events:
one per episode (consecutive logged samples) in which bodies of two agents overlap.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmanip.analysis.clearance import (
    AssemblyPair,
    ClearanceTrace,
    assembly_gap_series,
    assembly_pairs,
    body_clearance,
)
from quadmanip.analysis.geometry import robot_for_scenario
from quadmanip.analysis.tracking import offsets_at
from quadmanip.model.kinematics import kinematics_for

__all__ = [
    "ClearanceReport",
    "clearance_fields",
    "clearance_report",
    "goal_coordinates",
    "spec_of",
]


@dataclass(frozen=True)
class ClearanceReport:
    """What :func:`body_clearance` and the assembly found in one run."""

    trace: ClearanceTrace
    assembly: list[AssemblyPair]
    gaps: np.ndarray  # (T, A) facing-edge gap of each assembly pair with facing edges
    gap_pairs: list[tuple[int, int]]  # (A,) their agents


_CACHE: list[tuple[weakref.ref[Any], ClearanceReport | None]] = []


def goal_coordinates(result: Any) -> np.ndarray:
    """(n, n_dof) the goal: δ_i about the final centroid, level, final ψ_d and α_d."""
    q = np.asarray(result.q, dtype=float)
    n, n_dof = q.shape[1], q.shape[2]
    offsets = np.asarray(offsets_at(result)[-1], dtype=float).reshape(n, 3)  # δ at the end
    goal = np.zeros((n, n_dof))
    goal[:, :3] = np.nanmean(q[-1, :, :3], axis=0) + offsets - offsets.mean(axis=0)
    yaw = np.asarray(result.euler_desired, dtype=float)
    goal[:, 5] = yaw[-1, :, 2] if yaw.size else 0.0
    targets = np.asarray(result.joint_targets, dtype=float)
    if n_dof > 6 and targets.size:
        goal[:, 6:] = targets[-1].reshape(n, n_dof - 6)
    return goal


def spec_of(scenario: Any) -> Any:
    """The robot spec a scenario flies: ``robot_spec`` for a Scenario, else the preset."""
    from quadmanip.scenario.build import robot_spec
    from quadmanip.scenario.schema import Scenario

    if isinstance(scenario, Scenario):
        return robot_spec(scenario)
    return robot_for_scenario(scenario).spec  # a dict read back from a run, or None


def clearance_report(result: Any) -> ClearanceReport | None:
    """The run's clearance (cached for this Result), or None without two agents, a
    logged sample and a robot whose coordinates match the log."""
    for ref, report in _CACHE:
        if ref() is result:
            return report
    report = _compute(result)
    _CACHE[:] = [(weakref.ref(result), report)]
    return report


def _compute(result: Any) -> ClearanceReport | None:
    q = np.asarray(result.q, dtype=float)
    if q.ndim != 3 or q.shape[0] == 0 or q.shape[1] < 2:
        return None
    robot = kinematics_for(spec_of(result.scenario))
    if robot.n_dof != q.shape[2]:
        return None
    pairs = assembly_pairs(robot, goal_coordinates(result))
    trace = body_clearance(robot, q, frozenset(pair.agents for pair in pairs))
    gaps = assembly_gap_series(robot, q, pairs)
    gap_pairs = [pair.agents for pair in pairs if pair.edges is not None]
    return ClearanceReport(trace, pairs, gaps, gap_pairs)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) index ranges of the True runs of a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    diff = np.diff(padded)
    return list(zip(np.flatnonzero(diff == 1), np.flatnonzero(diff == -1) - 1, strict=True))


def _events(trace: ClearanceTrace, time: np.ndarray) -> list[dict[str, Any]]:
    """One ``body_collision`` event per agent pair and run of samples with an overlap."""
    rows, values = trace.contacts, trace.contact_value
    events: list[dict[str, Any]] = []
    if rows.size == 0:
        return events
    codes = rows[:, 1] * (int(rows[:, 2].max()) + 1) + rows[:, 2]
    for key in np.unique(codes):
        sel = codes == key
        r, v = rows[sel], values[sel]
        mask = np.zeros(time.size, dtype=bool)
        mask[r[:, 0]] = True
        for s, e in _runs(mask):
            inside = (r[:, 0] >= s) & (r[:, 0] <= e)
            worst = int(np.argmin(np.where(inside, v, np.inf)))
            i, j, a, b = (int(x) for x in r[worst, 1:])
            depth = float(v[worst])
            body_i, body_j = trace.names[a], trace.names[b]
            events.append(
                {
                    "kind": "body_collision",
                    "time": float(time[s]),
                    "end": float(time[e]),
                    "agents": [i, j],
                    "bodies": [body_i, body_j],
                    "clearance": depth,
                    "message": (
                        f"{body_i} of agent {i} and {body_j} of agent {j} overlap by "
                        f"{-depth:.4f} m (body clearance {depth:.4f} m < 0) until "
                        f"t = {time[e]:.4g} s"
                    ),
                }
            )
    events.sort(key=lambda ev: (ev["time"], ev["agents"]))
    return events


def clearance_fields(result: Any) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """summary.json's clearance fields and the run's ``body_collision`` events."""
    fields: dict[str, Any] = {
        "min_body_clearance": None,
        "min_body_clearance_time": None,
        "min_body_clearance_agents": None,
        "min_body_clearance_bodies": None,
        "body_collisions": 0,
        "assembly_gap": None,
        "assembly_gap_agents": None,
        "assembly_pairs": [],
    }
    report = clearance_report(result)
    if report is None:
        return fields, []
    time = np.asarray(result.time, dtype=float)
    trace = report.trace
    finite = np.where(np.isfinite(trace.value), trace.value, np.inf)
    k = int(np.argmin(finite))
    if math.isfinite(finite[k]):
        i, j = (int(x) for x in trace.agents[k])
        a, b = (int(x) for x in trace.bodies[k])
        fields["min_body_clearance"] = float(finite[k])
        fields["min_body_clearance_time"] = float(time[k])
        fields["min_body_clearance_agents"] = [i, j]
        fields["min_body_clearance_bodies"] = [trace.names[a], trace.names[b]]
    events = _events(trace, time)
    fields["body_collisions"] = len(events)
    fields["assembly_pairs"] = [list(pair.agents) for pair in report.assembly]
    if report.gaps.shape[1] and np.all(np.isfinite(report.gaps[-1])):
        worst = int(np.argmax(report.gaps[-1]))
        fields["assembly_gap"] = float(report.gaps[-1, worst])
        fields["assembly_gap_agents"] = list(report.gap_pairs[worst])
    return fields, events
