"""What a run's files and its metrics both take from a Result: JSON-ready values and the
closest pair at each sample.

:mod:`quadmanip.io.results` stores these (the events and offsets as JSON attributes, the
closest pair in place of the (T, n, n) distances of a large team) and
:mod:`quadmanip.analysis.metrics` summarizes with them; they live here, below both, so the
files never need the metrics.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

#: Up to this many agents pair quantities use the (T, n, n) distance array; above, per-sample
#: minima and a sparse list of pairs within r (k-d tree), the same numbers in O(T n log n).
DENSE_PAIRS_MAX = 64

__all__ = [
    "DENSE_PAIRS_MAX",
    "event_to_dict",
    "pair_minimum",
    "pair_stats",
    "plain_float",
    "plain_value",
]


def plain_float(value: Any) -> float | None:
    """A plain float, or None for NaN/inf/None."""
    if value is None:
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def plain_value(value: Any) -> Any:
    """Recursively turn numpy scalars/arrays, tuples and non-finite floats into JSON values."""
    if isinstance(value, dict):
        return {str(k): plain_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return [plain_value(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return plain_float(value)
    return value


def event_to_dict(event: Any) -> dict[str, Any]:
    """An :class:`~quadmanip.sim.result.Event` as a JSON-ready dict."""
    raw = asdict(event) if hasattr(event, "__dataclass_fields__") else dict(event)
    out = plain_value(raw)
    out["agents"] = [int(a) for a in raw.get("agents", ())]
    return out


def pair_stats(result: Any) -> Any:
    """The run's own per-sample pair record (fast path), if it kept one for these samples."""
    extra = getattr(result, "extra", None)
    stats = extra.get("pair_stats") if isinstance(extra, dict) else None
    if stats is None or len(stats.min_distance) != len(np.asarray(result.time)):
        return None
    return stats


def pair_minimum(result: Any) -> tuple[np.ndarray, np.ndarray]:
    """(T,) the smallest distance between two quadrotor centres at each sample, (T, 2) that
    pair (i < j); NaN and −1 where fewer than two agents have finite positions.

    Needs no (T, n, n) array: the run's own pair record (fast path) or one k-d tree per
    sample, O(T n log n).
    """
    stats = pair_stats(result)
    if stats is not None:
        return np.asarray(stats.min_distance, dtype=float), np.asarray(stats.min_pair)
    from scipy.spatial import cKDTree

    p = np.asarray(result.positions, dtype=float)
    dmin = np.full(p.shape[0], np.nan)
    pair = np.full((p.shape[0], 2), -1, dtype=np.int64)
    for k in range(p.shape[0]):
        ok = np.flatnonzero(np.all(np.isfinite(p[k]), axis=1))
        if ok.size < 2:
            continue
        d, idx = cKDTree(p[k, ok]).query(p[k, ok], k=2)
        a = int(np.argmin(d[:, 1]))
        i, j = int(ok[a]), int(ok[idx[a, 1]])
        dmin[k], pair[k] = d[a, 1], (min(i, j), max(i, j))
    return dmin, pair
