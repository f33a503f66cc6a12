"""Weighted undirected communication graphs (Sec. 2.1 of the paper).

A :class:`Graph` holds the symmetric, non-negative adjacency A = [a_ij] with zero diagonal
that enters the consensus terms of eq. (45) (graphs G_A and G_B) and the Laplacian
L = D − A used in eq. (46). The paper only names the topology of its examples, a two-way
ring (Fig. 3b); the weights a_ij, b_ij are never given (errata item 12), so every factory
takes the weight explicitly.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from quadmanip.errors import QuadmanipInputError

TOPOLOGIES = ("ring", "complete", "path", "star", "k_nearest", "custom")
_SYMMETRY_TOL = 1e-12


def _check_n(n: object, name: str = "graph.n") -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 1:
        raise QuadmanipInputError(f"{name}: must be an integer >= 1 (number of agents), got {n!r}")
    return int(n)


def _check_weight(weight: object, name: str = "graph.weight") -> float:
    try:
        w = float(weight)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise QuadmanipInputError(
            f"{name}: must be a finite number > 0 (edge weight a_ij), got {weight!r}"
        ) from None
    if not np.isfinite(w) or w <= 0.0:
        raise QuadmanipInputError(
            f"{name}: must be a finite number > 0 (edge weight a_ij), got {weight!r}"
        )
    return w


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _validated_adjacency(matrix: object) -> np.ndarray:
    """Check a weighted adjacency (Sec. 2.1) and return it as a read-only float array."""
    try:
        a = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise QuadmanipInputError(
            "graph.adjacency: must be a square matrix of numbers, got an object numpy "
            "cannot read as floats; pass a list of equal-length rows"
        ) from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 1:
        raise QuadmanipInputError(
            f"graph.adjacency: must be a square n x n matrix with n >= 1, got shape {a.shape}; "
            "give one row and one column per agent"
        )
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise QuadmanipInputError(
            f"graph.adjacency: entries must be finite; entry ({i}, {j}) is {a[i, j]}; "
            "use 0 for no edge"
        )
    neg = np.argwhere(a < 0.0)
    if neg.size:
        i, j = (int(v) for v in neg[0])
        raise QuadmanipInputError(
            f"graph.adjacency: must be non-negative; entry ({i}, {j}) is {_fmt(a[i, j])}; "
            "use 0 for no edge and a positive weight for an edge"
        )
    diag = np.flatnonzero(np.diag(a) != 0.0)
    if diag.size:
        i = int(diag[0])
        raise QuadmanipInputError(
            f"graph.adjacency: diagonal must be zero (no self-loops); entry ({i}, {i}) is "
            f"{_fmt(a[i, i])}; set it to 0"
        )
    scale = max(1.0, float(np.max(a)))
    asym = np.argwhere(np.abs(a - a.T) > _SYMMETRY_TOL * scale)
    if asym.size:
        i, j = (int(v) for v in asym[0])
        raise QuadmanipInputError(
            f"graph.adjacency: must be symmetric (undirected graph); entry ({i}, {j}) is "
            f"{_fmt(a[i, j])} but ({j}, {i}) is {_fmt(a[j, i])}; make a_ij = a_ji"
        )
    a = 0.5 * (a + a.T)  # remove round-off asymmetry below tolerance
    a.setflags(write=False)
    return a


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
    def ring(cls, n: int, weight: float) -> Graph:
        """Two-way ring i ↔ i±1 (mod n), the paper's Fig. 3b; one edge for n = 2."""
        n, w = _check_n(n), _check_weight(weight)
        a = np.zeros((n, n))
        if n >= 2:
            idx = np.arange(n)
            a[idx, (idx + 1) % n] = w
            a[(idx + 1) % n, idx] = w
        return cls(a)

    @classmethod
    def complete(cls, n: int, weight: float) -> Graph:
        """Every pair connected."""
        n, w = _check_n(n), _check_weight(weight)
        return cls(w * (np.ones((n, n)) - np.eye(n)))

    @classmethod
    def path(cls, n: int, weight: float) -> Graph:
        """Chain 0 – 1 – … – n−1."""
        n, w = _check_n(n), _check_weight(weight)
        a = np.zeros((n, n))
        idx = np.arange(n - 1)
        a[idx, idx + 1] = w
        a[idx + 1, idx] = w
        return cls(a)

    @classmethod
    def star(cls, n: int, weight: float, center: int = 0) -> Graph:
        """Every agent connected to ``center`` only."""
        n, w = _check_n(n), _check_weight(weight)
        if (
            isinstance(center, bool)
            or not isinstance(center, int | np.integer)
            or not (0 <= center < n)
        ):
            raise QuadmanipInputError(
                f"graph.center: must be an agent index in [0, {n - 1}], got {center!r}"
            )
        a = np.zeros((n, n))
        a[center, :] = w
        a[:, center] = w
        a[center, center] = 0.0
        return cls(a)

    @classmethod
    def k_nearest(cls, positions: object, k: int, weight: float) -> Graph:
        """Symmetrised k-nearest-neighbour graph: i ~ j if either is among the other's k."""
        w = _check_weight(weight)
        p = np.asarray(positions, dtype=float)
        if p.ndim != 2 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
            raise QuadmanipInputError(
                f"graph.positions: must be a finite (n, dim) array, one row per agent, "
                f"got shape {p.shape}"
            )
        n = p.shape[0]
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= n - 1:
            raise QuadmanipInputError(
                f"graph.k: must be an integer in [1, {n - 1}] (1 to n - 1 neighbours), got {k!r}"
            )
        k = int(k)
        _, idx = cKDTree(p).query(p, k=k + 1)
        idx = np.asarray(idx).reshape(n, k + 1)
        keep = idx != np.arange(n)[:, None]
        # With coincident points a row may not list itself; then drop its farthest hit.
        keep[keep.all(axis=1), -1] = False
        rows = np.repeat(np.arange(n), k)
        cols = idx[keep]
        a = np.zeros((n, n))
        a[rows, cols] = w
        a = np.maximum(a, a.T)
        return cls(a)


def make_graph(
    topology: str,
    n: int,
    weight: float,
    adjacency: object | None = None,
    positions: object | None = None,
    k: int | None = None,
) -> Graph:
    """Build a :class:`Graph` by name: one of :data:`TOPOLOGIES` (weights per errata 12)."""
    name = str(topology).strip().lower().replace("-", "_")
    name = {"knn": "k_nearest", "adjacency": "custom"}.get(name, name)
    if name not in TOPOLOGIES:
        raise QuadmanipInputError(
            f"graph.topology: unknown topology {topology!r}; choose one of {', '.join(TOPOLOGIES)}"
        )
    n = _check_n(n)
    if name == "custom":
        if adjacency is None:
            raise QuadmanipInputError(
                "graph.adjacency: required for topology 'custom'; give an n x n matrix"
            )
        g = Graph.from_adjacency(adjacency)
        if g.n != n:
            raise QuadmanipInputError(
                f"graph.adjacency: is {g.n} x {g.n} but n = {n}; give one row per agent"
            )
        return g
    if name == "k_nearest":
        if positions is None or k is None:
            raise QuadmanipInputError(
                "graph.positions/graph.k: both required for topology 'k_nearest'"
            )
        g = Graph.k_nearest(positions, k, weight)
        if g.n != n:
            raise QuadmanipInputError(
                f"graph.positions: has {g.n} rows but n = {n}; give one row per agent"
            )
        return g
    factory = {
        "ring": Graph.ring,
        "complete": Graph.complete,
        "path": Graph.path,
        "star": Graph.star,
    }[name]
    return factory(n, weight)
