"""Pairs and events of W independent worlds: no pair ever joins two worlds.

The W worlds' agents share one :class:`~quadmanip.sim.fast.team.FastTeam` (world-major on
the leading axis), whose own pair search (:mod:`quadmanip.sim.fast.pairs`) would see the
agents of other worlds flying at the same coordinates. :class:`WorldPairs` lists every pair
i < j inside each world once (W·n(n − 1)/2 of them, for the small teams of a world) and
hands the law the :class:`~quadmanip.sim.fast.pairs.Pairs` within the search radius at
each step, in the layout the team's safety filter takes. :func:`world_events` are
:class:`quadmanip.sim.monitor.Monitor`'s checks (divergence, flip, collision, in that
order), per world and in one pass over all of them.
"""

from __future__ import annotations

import numpy as np

from quadmanip.sim.fast.pairs import Pairs
from quadmanip.sim.monitor import DIVERGENCE_BOUND, Monitor

__all__ = ["EVENTS", "WorldPairs", "world_events"]

#: Event codes of :func:`world_events` (0: none), Monitor's names.
EVENTS = ("", "diverged", "flipped", "collision")


class WorldPairs:
    """Every pair (i < j) within each of W worlds of n agents, global indices."""

    def __init__(self, num_worlds: int, n: int) -> None:
        i, j = np.triu_indices(n, k=1)
        base = (np.arange(num_worlds) * n)[:, None]
        self.num_worlds, self.n = num_worlds, n
        self.i = (base + i).ravel().astype(np.intp)
        self.j = (base + j).ravel().astype(np.intp)
        self.world = np.repeat(np.arange(num_worlds), i.size)

    def distances(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p_i − p_j (P, 3), d² (P,)) of every pair."""
        diff = positions[self.i] - positions[self.j]
        return diff, np.einsum("ij,ij->i", diff, diff)

    def within(self, positions: np.ndarray, radius: float) -> Pairs:
        """The pairs within ``radius`` (the filter's, or r), as the team's pairs() gives."""
        diff, d2 = self.distances(positions)
        keep = d2 <= radius * radius  # NaN (a diverged world) is never kept
        return Pairs(self.i[keep], self.j[keep], d2[keep], None, diff[keep])


def world_events(
    x: np.ndarray, num_worlds: int, pairs: Pairs, monitor: Monitor
) -> tuple[np.ndarray, np.ndarray]:
    """(code per world (W,), collided per agent (W·n,)): Monitor.check's rules per world.

    ``pairs`` must hold every pair within r (``WorldPairs.within`` or the team's own).
    """
    n_total = x.shape[0]
    n = n_total // num_worlds
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(x).all(axis=1) | (np.abs(x).max(axis=1) > DIVERGENCE_BOUND)
        flip = (np.abs(x[:, 3:5]) >= monitor.flip_angle).any(axis=1)
    r2 = monitor.safe_distance**2
    close = pairs.d2 <= r2
    collided = np.zeros(n_total, dtype=bool)
    collided[pairs.i[close]] = True
    collided[pairs.j[close]] = True
    code = np.zeros(num_worlds, dtype=np.int8)
    per_world = collided.reshape(num_worlds, n).any(axis=1)
    code[per_world] = 3
    code[flip.reshape(num_worlds, n).any(axis=1)] = 2
    code[bad.reshape(num_worlds, n).any(axis=1)] = 1
    return code, collided
