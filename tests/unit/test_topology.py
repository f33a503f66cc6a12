"""quadmanip.control.topology: one sparse implementation of every graph, and its protocol."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from quadmanip import registry
from quadmanip.control.graph import Graph, make_graph
from quadmanip.control.topology import (
    BUILTINS,
    StaticTopology,
    Topology,
    adjacency_of,
    laplacian,
    make_topology,
    parameters,
)
from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario.schema import GraphConfig
from quadmanip.sim.fast.graphs import sparse_adjacency

CUSTOM = [[0, 1, 0, 0], [1, 0, 2, 0], [0, 2, 0, 1], [0, 0, 1, 0]]


def test_the_builtins_are_registered_topologies() -> None:
    assert set(BUILTINS) <= set(registry.names("topology"))
    for name in BUILTINS:
        options = (
            {"adjacency": CUSTOM} if name == "custom" else {"k": 2} if name == "k_nearest" else {}
        )
        topology = make_topology(name, 0.5, **options)
        assert isinstance(topology, Topology)
        assert not topology.directed and not topology.time_varying
        a = adjacency_of(topology, np.random.default_rng(0).uniform(-5, 5, (4, 3)), name)
        assert sp.isspmatrix_csr(a) and a.shape == (4, 4)
        assert (a != a.T).nnz == 0 and a.diagonal().max() == 0.0
    assert parameters("k_nearest") == {"weight": True, "k": True}
    assert parameters("star") == {"weight": True, "center": False}
    assert parameters("custom") == {"adjacency": True, "directed": False}


def test_a_custom_adjacency_may_be_directed() -> None:
    one_way = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]  # 1 hears 0, 2 hears 1
    with pytest.raises(Exception, match="or set graph.directed = true"):
        make_topology("custom", adjacency=one_way)
    topology = make_topology("custom", adjacency=one_way, directed=True)
    a = adjacency_of(topology, np.zeros((3, 3)), "custom")
    assert topology.directed and a[1, 0] == 1.0 and a[0, 1] == 0.0
    with pytest.raises(Exception, match="graph.directed: is given but topology = 'ring'"):
        make_topology("ring", 0.5, directed=True)


@pytest.mark.parametrize(
    "topology,k,n",
    [
        ("ring", None, 9),
        ("ring", None, 2),
        ("path", None, 9),
        ("star", None, 9),
        ("k_nearest", 3, 9),
        ("k_nearest", 8, 9),
        ("complete", None, 9),
        ("custom", None, 4),
    ],
)
def test_dense_graph_fast_path_and_topology_agree(topology: str, k: int | None, n: int) -> None:
    positions = np.random.default_rng(4).uniform(-5, 5, (n, 3))
    adjacency = CUSTOM if topology == "custom" else None
    direct = adjacency_of(make_topology(topology, 0.7, k=k, adjacency=adjacency), positions)
    dense = make_graph(topology, n, 0.7, adjacency=adjacency, positions=positions, k=k)
    fast = sparse_adjacency(
        GraphConfig(topology=topology, weight=0.7, k=k, adjacency=adjacency), positions
    )
    np.testing.assert_array_equal(direct.toarray(), dense.adjacency)
    np.testing.assert_array_equal(fast.toarray(), dense.adjacency)
    np.testing.assert_allclose(
        laplacian(direct).toarray(), dense.laplacian, rtol=1e-15, atol=1e-15
    )  # row sums in another order


def test_ring_of_fig_3b_and_the_star_option() -> None:
    ring = adjacency_of(make_topology("ring", 0.5), np.zeros((4, 3))).toarray()
    assert ring.tolist() == [[0, 0.5, 0, 0.5], [0.5, 0, 0.5, 0], [0, 0.5, 0, 0.5], [0.5, 0, 0.5, 0]]
    star = adjacency_of(make_topology("star", 1.0, options={"center": 2}), np.zeros((5, 3)))
    assert sorted(star[2].indices.tolist()) == [0, 1, 3, 4] and star.nnz == 8
    assert make_graph("star", 5, 1.0, options={"center": 2}) == Graph.star(5, 1.0, center=2)


def test_k_nearest_with_coincident_points_and_a_single_agent() -> None:
    positions = np.zeros((5, 3))
    positions[3:] = 1.0
    sparse = adjacency_of(make_topology("k_nearest", 1.0, k=2), positions)
    dense = make_graph("k_nearest", 5, 1.0, positions=positions, k=2)
    np.testing.assert_array_equal(sparse.toarray(), dense.adjacency)
    assert adjacency_of(make_topology("ring", 1.0), np.zeros((1, 3))).shape == (1, 1)


def test_options_a_topology_does_not_take_or_needs() -> None:
    with pytest.raises(
        QuadmanipInputError,
        match=r"^graph\.k: is given but topology = 'ring' "
        r"does not use it; set topology = 'k_nearest' to use it, or remove k$",
    ):
        make_topology("ring", 0.5, k=2)
    with pytest.raises(
        QuadmanipInputError,
        match=r"^graph\.options\.hub: topology 'ring' has "
        r"no option 'hub'; it takes none$",
    ):
        make_topology("ring", 0.5, options={"hub": 1})
    with pytest.raises(
        QuadmanipInputError,
        match=r"graph\.options\.hub: .* its options are "
        r"center$",
    ):
        make_topology("star", 0.5, options={"hub": 1})
    with pytest.raises(
        QuadmanipInputError,
        match=r"^graph\.options\.k: k is a field of \[graph\] "
        r"itself; write k = … there",
    ):
        make_topology("k_nearest", 0.5, options={"k": 1})
    with pytest.raises(QuadmanipInputError, match=r"^graph\.k: required for topology"):
        make_topology("k_nearest", 0.5)
    with pytest.raises(
        QuadmanipInputError,
        match=r"^graph\.topology: unknown topology 'torus'; "
        r"choose one of complete, custom, .*star, (.*, )?or register your own",
    ):
        make_topology("torus", 0.5)


class _Directed(StaticTopology):
    directed = True

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        return sp.csr_matrix((np.ones(n - 1), (np.arange(n - 1), np.arange(1, n))), (n, n))


def test_adjacency_checks_what_a_topology_answers() -> None:
    a = adjacency_of(_Directed(), np.zeros((3, 3)))  # directed: kept asymmetric
    assert a.toarray().tolist() == [[0, 1, 0], [0, 0, 1], [0, 0, 0]]

    class Undirected(_Directed):
        directed = False

    with pytest.raises(QuadmanipInputError, match=r"must be symmetric"):
        adjacency_of(Undirected(), np.zeros((3, 3)))

    class Wrong(StaticTopology):
        def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
            return sp.csr_matrix((2, 2))

    with pytest.raises(QuadmanipInputError, match=r"is \(2, 2\) for 3 agents"):
        adjacency_of(Wrong(), np.zeros((3, 3)))
    with pytest.raises(QuadmanipInputError, match=r"graph\.positions: must be a finite"):
        adjacency_of(Wrong(), np.full((3, 3), np.nan))
    assert laplacian(sp.csr_matrix(np.array([[0.0, 2.0], [2.0, 0.0]]))).toarray().tolist() == [
        [2.0, -2.0],
        [-2.0, 2.0],
    ]
