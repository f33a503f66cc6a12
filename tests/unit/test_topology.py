"""quadmanip.topology: the sparse graphs equal control.graph's dense ones, entry for entry."""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.control.graph import make_graph
from quadmanip.topology import sparse_adjacency

CUSTOM = [[0, 1, 0, 0], [1, 0, 2, 0], [0, 2, 0, 1], [0, 0, 1, 0]]


@pytest.mark.parametrize("topology,k,n", [
    ("ring", None, 9), ("ring", None, 2), ("path", None, 9), ("star", None, 9),
    ("k_nearest", 3, 9), ("k_nearest", 8, 9), ("complete", None, 9), ("custom", None, 4),
])
def test_sparse_graphs_equal_the_dense_ones(topology: str, k: int | None, n: int) -> None:
    positions = np.random.default_rng(4).uniform(-5, 5, (n, 3))
    adjacency = CUSTOM if topology == "custom" else None
    sparse = sparse_adjacency(topology, 0.7, positions, k=k, adjacency=adjacency)
    dense = make_graph(topology, n, 0.7, adjacency=adjacency, positions=positions, k=k)
    np.testing.assert_array_equal(sparse.toarray(), dense.adjacency)


def test_k_nearest_with_coincident_points_and_a_single_agent() -> None:
    positions = np.zeros((5, 3))
    positions[3:] = 1.0
    sparse = sparse_adjacency("k_nearest", 1.0, positions, k=2)
    dense = make_graph("k_nearest", 5, 1.0, positions=positions, k=2)
    np.testing.assert_array_equal(sparse.toarray(), dense.adjacency)
    assert sparse_adjacency("ring", 1.0, np.zeros((1, 3))).shape == (1, 1)

