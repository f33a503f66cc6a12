"""The leader's reference in the run viewer (issue 14): its whole path and where it is now."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from quadmanip.analysis.geometry import scenario_get

__all__ = ["reference_payload"]

#: Points of the drawn path (the whole run), enough for a smooth polyline.
PATH_POINTS = 400


def reference_payload(scenario: Any, times: np.ndarray, t_end: float) -> dict[str, Any] | None:
    """{"path": [[x, y, z], …] over the run, "now": r(t) at each frame}; None without one.

    ``scenario`` is the run's (a Scenario, or the dict a run folder stores)."""
    from quadmanip.scenario.build_transport import reference_path
    from quadmanip.scenario.schema_transport import ReferenceConfig

    raw = scenario_get(scenario, "reference", default=None)
    if raw is None:
        return None
    cfg = raw if isinstance(raw, ReferenceConfig) else ReferenceConfig.model_validate(dict(raw))
    path = reference_path(SimpleNamespace(reference=cfg))
    if path is None:
        return None

    def points(ts: np.ndarray) -> list[list[float]]:
        return [[round(float(v), 4) for v in path(float(t))[0]] for t in ts]

    return {
        "path": points(np.linspace(0.0, float(t_end), PATH_POINTS)),
        "now": points(np.asarray(times, dtype=float)),
    }
