"""The sparse adjacency of a named topology, from plain values, in O(n) memory.

The scenario checks (connectivity, Theorem 4.4's λ_max) and the simulator both need the
graph of a team of 10,000 agents without an n × n dense array (800 MB), so the sparse
construction sits here, below both: it takes the topology's name, weight, positions and
k, never a scenario. Equal, entry for entry, to :class:`quadmanip.control.graph.Graph`'s
dense adjacency (tests/unit/test_topology.py); topologies with O(n²) edges (complete,
custom) go through the dense :func:`~quadmanip.control.graph.make_graph` and are
converted. Its home after the control rewrite (issue 9) is the control layer's topologies.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from quadmanip.control.graph import make_graph

__all__ = ["sparse_adjacency"]


def _symmetric(rows: np.ndarray, cols: np.ndarray, weight: float, n: int) -> sp.csr_matrix:
    data = np.full(rows.size, float(weight))
    a = sp.coo_matrix((data, (rows, cols)), shape=(n, n)).tocsr()
    a.sum_duplicates()
    a.data[:] = float(weight)  # duplicates (i -> j listed twice) keep one weight
    sym = a.maximum(a.T).tocsr()
    sym.sort_indices()
    return sym


def sparse_adjacency(
    topology: str,
    weight: float,
    positions: np.ndarray,
    k: int | None = None,
    adjacency: Any = None,
) -> sp.csr_matrix:
    """The weighted adjacency A of ``topology`` for agents at ``positions`` (n, 3), as CSR.

    ``k`` is the neighbour count of "k_nearest", ``adjacency`` the matrix of "custom".
    """
    n = positions.shape[0]
    w = float(weight)
    if n == 1:
        return sp.csr_matrix((1, 1))
    if topology == "ring":
        idx = np.arange(n)
        return _symmetric(idx, (idx + 1) % n, w, n)
    if topology == "path":
        idx = np.arange(n - 1)
        return _symmetric(idx, idx + 1, w, n)
    if topology == "star":
        idx = np.arange(1, n)
        return _symmetric(np.zeros(n - 1, dtype=np.intp), idx, w, n)
    if topology == "k_nearest" and k is not None and 1 <= k <= n - 1:
        k = int(k)
        _, found = cKDTree(positions).query(positions, k=k + 1)
        nearest = np.asarray(found).reshape(n, k + 1)
        keep = nearest != np.arange(n)[:, None]
        keep[keep.all(axis=1), -1] = False  # as Graph.k_nearest with coincident points
        rows = np.repeat(np.arange(n), k)
        return _symmetric(rows, nearest[keep], w, n)
    graph = make_graph(topology, n, w, adjacency=adjacency, positions=positions, k=k)
    out = sp.csr_matrix(np.asarray(graph.adjacency))
    out.sort_indices()
    return out

