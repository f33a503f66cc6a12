"""The k-nearest-neighbour graph: each agent hears the k closest at the start, symmetrised."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology.protocol import StaticTopology, check_weight, from_edges
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register

__all__ = ["KNearest"]


@register("topology", "k_nearest")
@dataclass(frozen=True)
class KNearest(StaticTopology):
    """i ~ j if either is among the other's ``k`` nearest (a k-d tree: O(n log n))."""

    weight: float
    k: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", check_weight(self.weight))

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        p = np.asarray(positions, dtype=float)
        n = p.shape[0]
        k = self.k
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= n - 1:
            raise QuadmanipInputError(
                f"graph.k: must be an integer in [1, {n - 1}] (1 to n - 1 neighbours), got {k!r}"
            )
        k = int(k)
        from scipy.spatial import cKDTree  # here: scipy.spatial costs ~0.1 s to import

        _, found = cKDTree(p).query(p, k=k + 1)
        nearest = np.asarray(found).reshape(n, k + 1)
        keep = nearest != np.arange(n)[:, None]
        # With coincident points a row may not list itself; then drop its farthest hit.
        keep[keep.all(axis=1), -1] = False
        rows = np.repeat(np.arange(n), k)
        return from_edges(rows, nearest[keep], self.weight, n)
