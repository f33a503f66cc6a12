"""The paper's simple graphs, one weight on every edge: ring (Fig. 3b), complete, path, star.

Each needs only the number of agents (the rows of ``positions``); the weight a_ij is the
scenario's ``graph.weight``, which the paper never gives (errata 12).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology.protocol import StaticTopology, check_weight, from_edges
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register

__all__ = ["Complete", "Path", "Ring", "Star"]


class _Weighted(StaticTopology):
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", check_weight(self.weight))


@register("topology", "ring")
@dataclass(frozen=True)
class Ring(_Weighted):
    """Two-way ring i ↔ i ± 1 (mod n), the paper's Fig. 3b; one edge for n = 2."""

    weight: float

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        idx = np.arange(n) if n > 1 else np.arange(0)
        return from_edges(idx, (idx + 1) % max(n, 1), self.weight, n)


@register("topology", "complete")
@dataclass(frozen=True)
class Complete(_Weighted):
    """Every pair connected (n (n − 1) / 2 edges)."""

    weight: float

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        rows, cols = np.nonzero(~np.eye(n, dtype=bool))
        return from_edges(rows, cols, self.weight, n)


@register("topology", "path")
@dataclass(frozen=True)
class Path(_Weighted):
    """Chain 0 – 1 – … – n − 1."""

    weight: float

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        idx = np.arange(max(n - 1, 0))
        return from_edges(idx, idx + 1, self.weight, n)


@register("topology", "star")
@dataclass(frozen=True)
class Star(_Weighted):
    """Every agent joined to agent ``center`` only (``[graph.options] center = …``)."""

    weight: float
    center: int = 0

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        c = self.center
        if isinstance(c, bool) or not isinstance(c, int | np.integer) or not 0 <= c < n:
            raise QuadmanipInputError(
                f"graph.center: must be an agent index in [0, {n - 1}], got {c!r}"
            )
        others = np.delete(np.arange(n), int(c))
        return from_edges(np.full(others.size, int(c)), others, self.weight, n)
