"""Weighted undirected communication graphs (Sec. 2.1 of the paper).

A :class:`Graph` holds the symmetric, non-negative adjacency A = [a_ij] with zero diagonal
that enters the consensus terms of eq. (45) (graphs G_A and G_B) and the Laplacian
L = D − A used in eq. (46). The paper only names the topology of its examples, a two-way
ring (Fig. 3b); the weights a_ij, b_ij are never given (errata item 12), so every factory
takes the weight explicitly.

The graphs themselves are built once, sparse, by the topologies of
:mod:`quadmanip.control.topology` (the registered ones included: :func:`make_graph` takes
any registered name); a :class:`Graph` is their dense view for the reference path.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy.sparse.csgraph import connected_components

from quadmanip import registry
from quadmanip.control.topology import (
    Complete,
    KNearest,
    Path,
    Ring,
    Star,
    Topology,
    adjacency_of,
    make_topology,
    validated,
)
from quadmanip.errors import QuadmanipInputError

#: The built-in topologies; ``quadmanip.registry.names("topology")`` adds the plugins'.
TOPOLOGIES = ("ring", "complete", "path", "star", "k_nearest", "custom")
_ALIASES = {"knn": "k_nearest", "adjacency": "custom"}


def _check_n(n: object, name: str = "graph.n") -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
        raise QuadmanipInputError(f"{name}: must be an integer >= 1 (number of agents), got {n!r}")
    return int(n)


def _validated_adjacency(matrix: object) -> np.ndarray:
    """Check a weighted adjacency (Sec. 2.1) and return it as a read-only float array."""
    dense = validated(matrix).toarray()
    dense.setflags(write=False)
    return dense


def _dense(topology: Topology, positions: np.ndarray) -> Graph:
    return Graph(adjacency_of(topology, positions).toarray())


@dataclass(frozen=True, eq=False)
class Graph:
    """Undirected weighted graph G with adjacency A (Sec. 2.1); immutable.

    ``adjacency`` is validated on construction (square, finite, symmetric, non-negative,
    zero diagonal) and stored as a read-only copy.
    """

    adjacency: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "adjacency", _validated_adjacency(self.adjacency))

    def __repr__(self) -> str:
        return f"Graph(n={self.n}, edges={len(self.edges)})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Graph):
            return NotImplemented
        return bool(np.array_equal(self.adjacency, other.adjacency))

    __hash__ = None  # type: ignore[assignment]

    @property
    def n(self) -> int:
        """Number of agents (nodes)."""
        return int(self.adjacency.shape[0])

    @cached_property
    def laplacian(self) -> np.ndarray:
        """L = D − A with l_ii = Σ_{j≠i} a_ij, l_ij = −a_ij (Sec. 2.1); read-only."""
        lap = np.diag(self.adjacency.sum(axis=1)) - self.adjacency
        lap.setflags(write=False)
        return lap

    @cached_property
    def edges(self) -> list[tuple[int, int]]:
        """Edges (i, j) with i < j and a_ij > 0, in row-major order."""
        i, j = np.nonzero(np.triu(self.adjacency, k=1))
        return [(int(a), int(b)) for a, b in zip(i, j, strict=True)]

    def is_connected(self) -> bool:
        """Whether G is connected (then L has a simple zero eigenvalue, Sec. 2.1)."""
        if self.n == 1:
            return True
        count, _ = connected_components(self.adjacency > 0.0, directed=False)
        return bool(count == 1)

    def neighbors(self, i: int) -> np.ndarray:
        """Indices j with a_ij > 0, ascending."""
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < self.n:
            raise QuadmanipInputError(
                f"graph.neighbors: agent index must be an integer in [0, {self.n - 1}], got {i!r}"
            )
        return np.flatnonzero(self.adjacency[int(i)] > 0.0)

    def without_edges(self, edges: Iterable[tuple[int, int]]) -> Graph:
        """A copy with the given undirected edges removed (link faults)."""
        a = np.array(self.adjacency)
        for edge in edges:
            try:
                i, j = (int(v) for v in edge)
            except (TypeError, ValueError):
                raise QuadmanipInputError(
                    f"graph.without_edges: each edge must be a pair of agent indices (i, j), "
                    f"got {edge!r}"
                ) from None
            if not (0 <= i < self.n and 0 <= j < self.n) or i == j:
                raise QuadmanipInputError(
                    f"graph.without_edges: edge ({i}, {j}) needs two different indices in "
                    f"[0, {self.n - 1}]"
                )
            if a[i, j] == 0.0 and self.adjacency[i, j] == 0.0:
                raise QuadmanipInputError(
                    f"graph.without_edges: edge ({i}, {j}) is not in the graph; "
                    f"remove only edges listed in Graph.edges"
                )
            a[i, j] = a[j, i] = 0.0
        return Graph(a)

    # ----------------------------------------------------------------- factories
    @classmethod
    def from_adjacency(cls, matrix: object) -> Graph:
        """Graph from a user adjacency matrix, validated as in Sec. 2.1."""
        return cls(np.asarray(matrix))

    @classmethod
    def of(cls, topology: Topology, positions: object) -> Graph:
        """The dense graph of any :class:`~quadmanip.control.topology.Topology` at ``positions``."""
        return _dense(topology, np.asarray(positions, dtype=float))

    @classmethod
    def ring(cls, n: int, weight: float) -> Graph:
        """Two-way ring i ↔ i±1 (mod n), the paper's Fig. 3b; one edge for n = 2."""
        return _dense(Ring(weight), np.zeros((_check_n(n), 3)))

    @classmethod
    def complete(cls, n: int, weight: float) -> Graph:
        """Every pair connected."""
        return _dense(Complete(weight), np.zeros((_check_n(n), 3)))

    @classmethod
    def path(cls, n: int, weight: float) -> Graph:
        """Chain 0 – 1 – … – n−1."""
        return _dense(Path(weight), np.zeros((_check_n(n), 3)))

    @classmethod
    def star(cls, n: int, weight: float, center: int = 0) -> Graph:
        """Every agent connected to ``center`` only."""
        return _dense(Star(weight, center), np.zeros((_check_n(n), 3)))

    @classmethod
    def k_nearest(cls, positions: object, k: int, weight: float) -> Graph:
        """Symmetrised k-nearest-neighbour graph: i ~ j if either is among the other's k."""
        return _dense(KNearest(weight, k), np.asarray(positions, dtype=float))


def make_graph(
    topology: str,
    n: int,
    weight: float,
    adjacency: object | None = None,
    positions: object | None = None,
    k: int | None = None,
    options: Mapping[str, Any] | None = None,
) -> Graph:
    """Build a :class:`Graph` by registered name (:data:`TOPOLOGIES` and the plugins').

    ``positions`` (n, 3) are needed by topologies that look at them (k_nearest); the
    others get n agents at the origin. Weights per errata 12.
    """
    name = str(topology).strip()
    if name not in registry.names("topology"):
        key = name.lower().replace("-", "_")
        name = _ALIASES.get(key, key) if key in TOPOLOGIES or key in _ALIASES else name
    n = _check_n(n)
    if name == "k_nearest" and (positions is None or k is None):
        raise QuadmanipInputError("graph.positions/graph.k: both required for topology 'k_nearest'")
    if name == "custom" and adjacency is None:
        raise QuadmanipInputError(
            "graph.adjacency: required for topology 'custom'; give an n x n matrix"
        )
    topo = make_topology(name, weight, k=k, adjacency=adjacency, options=options)
    where = np.zeros((n, 3)) if positions is None else np.asarray(positions, dtype=float)
    if where.ndim == 2 and where.shape[0] != n:
        raise QuadmanipInputError(
            f"graph.positions: has {where.shape[0]} rows but n = {n}; give one row per agent"
        )
    return _dense(topo, where)
