"""A graph given as its weighted adjacency matrix, and the checks every adjacency passes.

:func:`validated` is the one definition of a well-formed adjacency (Sec. 2.1: square,
finite, non-negative, zero diagonal, symmetric for an undirected graph); the custom
topology, the dense :class:`quadmanip.control.graph.Graph` and the output of every
registered topology go through it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology.protocol import StaticTopology
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register

__all__ = ["Custom", "as_matrix", "validated"]

_SYMMETRY_TOL = 1e-12


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def as_matrix(matrix: object, name: str = "graph.adjacency") -> sp.csr_matrix:
    """A square matrix of numbers (nested lists, array or sparse) as float CSR."""
    if sp.issparse(matrix):
        a = sp.csr_matrix(matrix, dtype=float)
    else:
        try:
            dense = np.array(matrix, dtype=float)
        except (TypeError, ValueError):
            raise QuadmanipInputError(
                f"{name}: must be a square matrix of numbers, got an object numpy cannot read "
                "as floats; pass a list of equal-length rows"
            ) from None
        if dense.ndim != 2:
            raise QuadmanipInputError(
                f"{name}: must be a square n x n matrix with n >= 1, got shape {dense.shape}; "
                "give one row and one column per agent"
            )
        a = sp.csr_matrix(dense)
    if a.shape[0] != a.shape[1] or a.shape[0] < 1:
        raise QuadmanipInputError(
            f"{name}: must be a square n x n matrix with n >= 1, got shape {a.shape}; "
            "give one row and one column per agent"
        )
    return a


def validated(
    matrix: object, name: str = "graph.adjacency", subject: str = "", symmetric: bool = True
) -> sp.csr_matrix:
    """``matrix`` as CSR once it is a well-formed adjacency, else one line naming ``name``.

    ``subject`` starts each message ("the 'wheel' topology's adjacency "); an undirected
    (``symmetric``) one comes back exactly symmetric (round-off below 1e-12 removed).
    """
    a = as_matrix(matrix, name)
    a.sum_duplicates()
    a.sort_indices()
    coo = a.tocoo()
    bad = ~np.isfinite(coo.data)
    if bad.any():
        i, j, v = int(coo.row[bad][0]), int(coo.col[bad][0]), coo.data[bad][0]
        raise QuadmanipInputError(
            f"{name}: {subject}entries must be finite; entry ({i}, {j}) is {v}; use 0 for no edge"
        )
    neg = coo.data < 0.0
    if neg.any():
        i, j, v = int(coo.row[neg][0]), int(coo.col[neg][0]), coo.data[neg][0]
        raise QuadmanipInputError(
            f"{name}: {subject}must be non-negative; entry ({i}, {j}) is {_fmt(v)}; use 0 for "
            "no edge and a positive weight for an edge"
        )
    diag = (coo.row == coo.col) & (coo.data != 0.0)
    if diag.any():
        i, v = int(coo.row[diag][0]), coo.data[diag][0]
        raise QuadmanipInputError(
            f"{name}: {subject}diagonal must be zero (no self-loops); entry ({i}, {i}) is "
            f"{_fmt(v)}; set it to 0"
        )
    a.eliminate_zeros()
    if symmetric:
        scale = max(1.0, float(a.max()) if a.nnz else 0.0)
        diff = abs(a - a.T).tocoo()
        over = diff.data > _SYMMETRY_TOL * scale
        if over.any():
            order = np.lexsort((diff.col[over], diff.row[over]))[0]
            i, j = int(diff.row[over][order]), int(diff.col[over][order])
            raise QuadmanipInputError(
                f"{name}: {subject}must be symmetric (undirected graph); entry ({i}, {j}) is "
                f"{_fmt(a[i, j])} but ({j}, {i}) is {_fmt(a[j, i])}; make a_ij = a_ji, or set "
                "graph.directed = true (a_ij > 0: agent i hears agent j)"
            )
        a = ((a + a.T) * 0.5).tocsr()  # remove round-off asymmetry below tolerance
        a.eliminate_zeros()
    a.sort_indices()
    return a


@register("topology", "custom")
class Custom(StaticTopology):
    """The scenario's ``graph.adjacency``: n x n weights (``weight`` unused), symmetric
    unless ``directed`` (``graph.directed = true``: a_ij > 0 means agent i hears agent j)."""

    def __init__(self, adjacency: object, directed: bool = False) -> None:
        self.directed = bool(directed)
        self.matrix = validated(adjacency, symmetric=not self.directed)

    def __repr__(self) -> str:
        edges = self.matrix.nnz if self.directed else self.matrix.nnz // 2
        return f"Custom(n={self.matrix.shape[0]}, edges={edges}, directed={self.directed})"

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        a, n = self.matrix, len(positions)
        if a.shape[0] != n:
            raise QuadmanipInputError(
                f"graph.adjacency: is {a.shape[0]} x {a.shape[0]} but n = {n}; give one row "
                "per agent"
            )
        return a.copy()
