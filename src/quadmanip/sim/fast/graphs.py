"""Sparse adjacency and Laplacian of the scenario's graphs, without n × n dense arrays.

Equal, entry for entry, to :class:`quadmanip.control.graph.Graph`'s dense adjacency
(tests/integration/test_fast_path.py), but stored as ``scipy.sparse`` CSR so a team of
10,000 agents costs O(n) memory. Topologies with O(n²) edges (complete, custom) go
through the dense :class:`Graph` and are converted.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from quadmanip.control.graph import make_graph
from quadmanip.scenario.schema import GraphConfig


def _symmetric(rows: np.ndarray, cols: np.ndarray, weight: float, n: int) -> sp.csr_matrix:
    data = np.full(rows.size, float(weight))
    a = sp.coo_matrix((data, (rows, cols)), shape=(n, n)).tocsr()
    a.sum_duplicates()
    a.data[:] = float(weight)  # duplicates (i -> j listed twice) keep one weight
    sym = a.maximum(a.T).tocsr()
    sym.sort_indices()
    return sym


def sparse_adjacency(cfg: GraphConfig, positions: np.ndarray) -> sp.csr_matrix:
    """The weighted adjacency A of ``cfg`` for agents at ``positions`` (n, 3), as CSR."""
    n = positions.shape[0]
    w = float(cfg.weight)
    topo = cfg.topology
    if n == 1:
        return sp.csr_matrix((1, 1))
    if topo == "ring":
        idx = np.arange(n)
        return _symmetric(idx, (idx + 1) % n, w, n)
    if topo == "path":
        idx = np.arange(n - 1)
        return _symmetric(idx, idx + 1, w, n)
    if topo == "star":
        idx = np.arange(1, n)
        return _symmetric(np.zeros(n - 1, dtype=np.intp), idx, w, n)
    if topo == "k_nearest" and cfg.k is not None and 1 <= cfg.k <= n - 1:
        k = int(cfg.k)
        _, found = cKDTree(positions).query(positions, k=k + 1)
        nearest = np.asarray(found).reshape(n, k + 1)
        keep = nearest != np.arange(n)[:, None]
        keep[keep.all(axis=1), -1] = False  # as Graph.k_nearest with coincident points
        rows = np.repeat(np.arange(n), k)
        return _symmetric(rows, nearest[keep], w, n)
    graph = make_graph(topo, n, w, adjacency=cfg.adjacency, positions=positions, k=cfg.k)
    out = sp.csr_matrix(np.asarray(graph.adjacency))
    out.sort_indices()
    return out


def laplacian(adjacency: sp.csr_matrix) -> sp.csr_matrix:
    """L = D − A (Sec. 2.1), sparse."""
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    lap = (sp.diags(degree) - adjacency).tocsr()
    lap.sort_indices()
    return lap
