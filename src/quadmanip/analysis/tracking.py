"""Formation tracking metrics (issue 14), from a Result and the scenario it carries.

The formation's centre is c(t) = mean_i(p_i − δ_i(t)) (the centroid when the offsets sum
to zero); with a ``[reference]`` its error against the leader r(t) is

* ``tracking_error_final`` — ‖c − r‖ at the last sample (m);
* ``tracking_error_rms`` — the root mean square of ‖c − r‖ over the logged samples (m).

δ(t) follows ``[[shape_changes]]`` (control/trajectory.py), so the formation error of a
run whose shape changes is measured against the shape in force at each sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmanip.scenario.build_transport import reference_path, shape_schedule

__all__ = ["offsets_at", "reference_at", "tracking_summary"]


def _scenario(result: Any) -> Any:
    scn = getattr(result, "scenario", None)
    return scn if hasattr(scn, "reference") else None


def offsets_at(result: Any) -> np.ndarray:
    """δ at every logged sample, (T, n, 3); the static offsets broadcast without changes."""
    time = np.asarray(result.time, dtype=float)
    offsets = np.asarray(result.offsets, dtype=float)
    scn = _scenario(result)
    if scn is None or not scn.shape_changes:
        return np.broadcast_to(offsets, (time.size, *offsets.shape))
    shapes = shape_schedule(scn, offsets)
    return np.stack([shapes(float(t))[0] for t in time]) if time.size else offsets[None]


def reference_at(result: Any) -> np.ndarray | None:
    """The leader's r(t) at every logged sample, (T, 3); None without a reference."""
    scn = _scenario(result)
    path = reference_path(scn) if scn is not None else None
    if path is None:
        return None
    time = np.asarray(result.time, dtype=float)
    return np.array([path(float(t))[0] for t in time]).reshape(time.size, 3)


def tracking_summary(result: Any) -> dict[str, Any]:
    """``tracking_error_final`` and ``tracking_error_rms`` (m), or {} without a reference."""
    ref = reference_at(result)
    if ref is None:
        return {}
    if not ref.size:
        return {"tracking_error_final": None, "tracking_error_rms": None}
    p = np.asarray(result.positions, dtype=float)
    centre = (p - offsets_at(result)).mean(axis=1)
    err = np.linalg.norm(centre - ref, axis=1)
    finite = err[np.isfinite(err)]
    return {
        "tracking_error_final": float(err[-1]) if np.isfinite(err[-1]) else None,
        "tracking_error_rms": float(np.sqrt(np.mean(finite**2))) if finite.size else None,
    }
