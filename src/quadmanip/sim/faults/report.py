"""What the faults did in one run, for ``result.extra["faults"]`` (both paths).

The summary built from it (every active fault, the outcome) is analysis:
:func:`quadmanip.analysis.faults.fault_summary`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from quadmanip.sim.faults.disturbance import AirFlow
from quadmanip.sim.faults.exchange import Drops, message_counts
from quadmanip.sim.faults.failures import Timeline
from quadmanip.sim.faults.wind import Wind
from quadmanip.sim.layout import POSITION

ForceAt = Callable[[float, np.ndarray, np.ndarray], "np.ndarray | None"]


def fault_report(
    result: Any,
    seed: int,
    timeline: Timeline,
    drops: Drops | None,
    links: np.ndarray | bool,
    rate: float,
    wind: Any,
    external_force: ForceAt,
) -> dict[str, Any]:
    """The seed, the events, messages sent and lost, the disturbance's forces (and the
    wind's speed at the airframes: ``wind`` is the run's disturbance, or None), the
    failed agents. The built-in wind reports under "wind", another under "disturbance"."""
    out: dict[str, Any] = {"seed": int(seed), "events": list(timeline.log)}
    t_end = float(result.time[-1]) if len(result.time) else 0.0
    if drops is not None:
        out["messages"] = message_counts(drops, links, t_end, rate)
    if wind is not None and len(result.time):
        q, qd = np.asarray(result.q), np.asarray(result.qd)
        air = isinstance(wind, AirFlow)
        forces, speeds = [], []
        for m, tm in enumerate(result.time):
            f = external_force(float(tm), q[m], qd[m])
            assert f is not None
            forces.append(np.linalg.norm(f[:, 0:3], axis=1))
            if air:
                at = wind.air_velocity(float(tm), q[m][:, POSITION])
                speeds.append(np.linalg.norm(np.broadcast_to(at, q[m][:, POSITION].shape), axis=1))
        if isinstance(wind, Wind):
            out["wind"] = {
                "max_wind_speed": float(np.max(speeds)),
                "max_drag_force": float(np.max(forces)),
                "mean_drag_force": float(np.mean(forces)),
            }
        else:
            out["disturbance"] = {
                "max_force": float(np.max(forces)),
                "mean_force": float(np.mean(forces)),
            }
            if speeds:
                out["disturbance"]["max_air_speed"] = float(np.max(speeds))
    failed = timeline.report()
    if failed:
        out["failed"] = failed
    return out
