"""The Topology protocol: what a communication graph of n agents must answer.

A topology is built from its options (``weight`` and whatever else its constructor takes:
``k``, ``adjacency``, ``[graph.options]``) and then asked for the weighted adjacency
A = [a_ij] of a team at given positions, as a ``scipy.sparse`` CSR matrix: a_ij > 0 where
agent i hears agent j (Sec. 2.1). Sparse, so a team of 10,000 agents costs O(edges).

The simulator asks once, at the start positions (the graphs of eq. (45) are fixed for a
run). ``directed`` and ``time_varying`` say what a topology promises beyond that; the
controllers of today need ``directed = False`` and ``time_varying = False`` (the scenario
checks refuse others), and :meth:`Topology.adjacency_at` is where a graph that changes
with time will answer.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from quadmanip.errors import QuadmanipInputError

__all__ = ["StaticTopology", "Topology", "check_weight", "from_edges"]


@runtime_checkable
class Topology(Protocol):
    """A communication graph over the n agents of a team."""

    #: Whether a_ij may differ from a_ji (i hears j but not j hears i).
    directed: bool
    #: Whether the graph changes during a run (then :meth:`adjacency_at` is asked).
    time_varying: bool

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        """The n x n weighted adjacency of agents at ``positions`` (n, 3): non-negative,
        finite, zero diagonal; symmetric unless ``directed``."""
        ...

    def adjacency_at(self, t: float, positions: np.ndarray) -> sp.csr_matrix:
        """The adjacency at time ``t`` (s) for agents at ``positions``."""
        ...


class StaticTopology:
    """Base for an undirected graph that is fixed for a run: write :meth:`adjacency` only."""

    directed = False
    time_varying = False

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:  # pragma: no cover
        raise NotImplementedError(f"{type(self).__name__} must define adjacency(positions)")

    def adjacency_at(self, t: float, positions: np.ndarray) -> sp.csr_matrix:
        """The same graph at every time."""
        return self.adjacency(positions)


def check_weight(weight: object, name: str = "graph.weight") -> float:
    """``weight`` as a finite float > 0, or one line naming ``name``."""
    try:
        w = float(weight)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        w = float("nan")
    if not np.isfinite(w) or w <= 0.0:
        raise QuadmanipInputError(
            f"{name}: must be a finite number > 0 (edge weight a_ij), got {weight!r}"
        )
    return w


def from_edges(rows: np.ndarray, cols: np.ndarray, weight: float, n: int) -> sp.csr_matrix:
    """The symmetric n x n adjacency with ``weight`` on each edge (rows[e], cols[e]).

    An edge listed twice, or in both directions, keeps one weight; the result is CSR with
    sorted indices.
    """
    rows = np.asarray(rows, dtype=np.intp)
    cols = np.asarray(cols, dtype=np.intp)
    data = np.full(rows.size, float(weight))
    a = sp.coo_matrix((data, (rows, cols)), shape=(n, n)).tocsr()
    a.sum_duplicates()
    a.data[:] = float(weight)  # duplicates (i -> j listed twice) keep one weight
    sym = a.maximum(a.T).tocsr()
    sym.sort_indices()
    return sym
