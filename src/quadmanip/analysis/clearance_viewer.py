"""The viewer's mark of the closest bodies: per frame, which two bodies and where.

The run folder's summary.json names the agent pairs whose plates are meant to be
assembled (``assembly_pairs``); they are left out as in the summary.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from quadmanip.analysis.clearance import body_clearance
from quadmanip.analysis.clearance_report import spec_of
from quadmanip.model.kinematics import kinematics_for

__all__ = ["closest_bodies_payload"]


def closest_bodies_payload(run: Any, samples: np.ndarray, agents: np.ndarray) -> dict[str, Any]:
    """{"names", "v": (F,) clearance, "a": (2F,) agents (index into ``agents``, −1: none),
    "b": (2F,) bodies, "p": (6F,) the two closest points} for the viewer's frames."""
    robot = kinematics_for(spec_of(run.scenario))
    if robot.n_dof != run.n_dof or len(agents) < 2:
        return {}
    exempt: set[tuple[int, int]] = set()
    summary = run.path / "summary.json"
    if summary.is_file():
        where = {int(a): k for k, a in enumerate(agents)}
        for i, j in json.loads(summary.read_text()).get("assembly_pairs") or []:
            if i in where and j in where:
                exempt.add((min(where[i], where[j]), max(where[i], where[j])))
    trace = body_clearance(robot, run.q(samples, agents), frozenset(exempt))
    value = [round(float(v), 4) if np.isfinite(v) else None for v in trace.value]
    points = np.where(np.isfinite(trace.points), trace.points, 0.0)
    return {
        "names": list(trace.names),
        "v": value,
        "a": [int(x) for x in trace.agents.ravel()],
        "b": [int(x) for x in trace.bodies.ravel()],
        "p": [round(float(x), 4) for x in points.ravel()],
    }
