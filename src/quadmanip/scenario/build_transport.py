"""``[reference]`` and ``[[shape_changes]]`` of a Scenario → the run's TrackingSettings."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology.reach import hop_distances
from quadmanip.control.trajectory import (
    ReferencePath,
    ShapeChange,
    ShapeSchedule,
    TrackingSettings,
)

__all__ = ["reference_path", "shape_schedule", "tracking_settings"]


def reference_path(scenario: Any) -> ReferencePath | None:
    """The leader's path of ``[reference]`` (None when kind = "none")."""
    ref = scenario.reference
    if not ref.active:
        return None
    points = [ref.point] if ref.kind == "hover" else list(ref.waypoints)
    return ReferencePath(
        np.asarray(points, dtype=float),
        speed=ref.speed,
        start_time=ref.start_time,
        dwell=ref.dwell,
        closed=ref.closed,
    )


def shape_schedule(scenario: Any, offsets: np.ndarray) -> ShapeSchedule:
    """δ(t) of ``scenario``: its offsets, then each ``[[shape_changes]]`` entry."""
    changes = tuple(
        ShapeChange(c.time, np.asarray(c.offsets, dtype=float), c.duration)
        for c in scenario.shape_changes
    )
    return ShapeSchedule(np.asarray(offsets, dtype=float), changes)


def tracking_settings(
    scenario: Any, offsets: np.ndarray, adjacency_a: sp.csr_matrix
) -> TrackingSettings | None:
    """The leader, the pinned agents and δ(t) of ``scenario``; None for the paper's runs."""
    ref = scenario.reference
    if not ref.active and not scenario.shape_changes:
        return None
    n = scenario.n_agents
    pinned = np.zeros(n, dtype=bool)
    hops = np.zeros(n)
    if ref.active:
        pinned[list(ref.pinned)] = True
        hops = hop_distances(adjacency_a, list(ref.pinned)) if n > 1 else hops
    weight_b = scenario.velocity_graph_or_default.weight
    return TrackingSettings(
        path=reference_path(scenario),
        shapes=shape_schedule(scenario, offsets),
        pinned=pinned,
        gain=float(scenario.graph.weight if ref.gain is None else ref.gain),
        velocity_gain=float(weight_b if ref.velocity_gain is None else ref.velocity_gain),
        hops=np.where(np.isfinite(hops), hops, 0.0),
        ramp=float(ref.ramp),
    )
