"""Communication graphs of Sec. 2.1: Laplacian, factories, connectivity, validation."""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.control.graph import TOPOLOGIES, Graph, make_graph
from quadmanip.errors import QuadmanipInputError


def _all_factories(n: int, w: float = 0.5) -> list[Graph]:
    rng = np.random.default_rng(n)
    graphs = [Graph.ring(n, w), Graph.complete(n, w), Graph.path(n, w), Graph.star(n, w)]
    if n >= 2:
        graphs.append(Graph.k_nearest(rng.normal(size=(n, 3)), min(2, n - 1), w))
    return graphs


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7])
def test_laplacian_rows_sum_to_zero_and_symmetric_psd(n: int) -> None:
    for g in _all_factories(n):
        lap = g.laplacian
        np.testing.assert_allclose(lap.sum(axis=1), 0.0, atol=1e-12)
        np.testing.assert_array_equal(lap, lap.T)
        assert np.linalg.eigvalsh(lap).min() > -1e-12
        np.testing.assert_allclose(np.diag(lap), g.adjacency.sum(axis=1))


def test_laplacian_quadratic_form_matches_sec_2_1() -> None:
    """xᵀ(L⊗I)x = ½ Σ_ij a_ij ‖x_i − x_j‖² (Sec. 2.1)."""
    rng = np.random.default_rng(0)
    g = Graph.ring(5, 0.7)
    x = rng.normal(size=(5, 3))
    lhs = np.einsum("ik,ij,jk->", x, g.laplacian, x)
    diff = x[:, None, :] - x[None, :, :]
    rhs = 0.5 * np.sum(g.adjacency * np.sum(diff**2, axis=-1))
    assert lhs == pytest.approx(rhs, rel=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 10])
def test_edge_counts(n: int) -> None:
    ring = {1: 0, 2: 1}.get(n, n)
    assert len(Graph.ring(n, 1.0).edges) == ring
    assert len(Graph.complete(n, 1.0).edges) == n * (n - 1) // 2
    assert len(Graph.path(n, 1.0).edges) == n - 1
    assert len(Graph.star(n, 1.0).edges) == n - 1
    for g in _all_factories(n):
        assert g.n == n
        assert all(i < j for i, j in g.edges)


def test_ring_matches_fig_3b() -> None:
    g = Graph.ring(4, 0.5)
    assert g.edges == [(0, 1), (0, 3), (1, 2), (2, 3)]
    assert np.all(g.adjacency[g.adjacency > 0] == 0.5)
    np.testing.assert_array_equal(g.neighbors(0), [1, 3])
    np.testing.assert_array_equal(g.neighbors(2), [1, 3])
    assert g.is_connected()


def test_star_center_and_neighbors() -> None:
    g = Graph.star(5, 2.0, center=3)
    np.testing.assert_array_equal(g.neighbors(3), [0, 1, 2, 4])
    np.testing.assert_array_equal(g.neighbors(0), [3])
    assert g.is_connected()


def test_connectivity() -> None:
    for g in _all_factories(6):
        assert g.is_connected()
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 0] = 1.0
    a[2, 3] = a[3, 2] = 1.0
    g = Graph.from_adjacency(a)
    assert not g.is_connected()
    # Disconnected: L has a double zero eigenvalue.
    assert np.sum(np.abs(np.linalg.eigvalsh(g.laplacian)) < 1e-12) == 2
    assert not Graph.from_adjacency(np.zeros((3, 3))).is_connected()
    assert Graph.ring(1, 1.0).is_connected()


def test_without_edges() -> None:
    g = Graph.ring(4, 1.0)
    h = g.without_edges([(0, 1)])
    assert h.edges == [(0, 3), (1, 2), (2, 3)]
    assert h.is_connected()
    assert g.edges == [(0, 1), (0, 3), (1, 2), (2, 3)]  # original untouched
    cut = g.without_edges([(1, 0), (2, 3)])
    assert not cut.is_connected()
    with pytest.raises(QuadmanipInputError, match=r"edge \(0, 2\) is not in the graph"):
        g.without_edges([(0, 2)])
    with pytest.raises(QuadmanipInputError, match="graph.without_edges"):
        g.without_edges([(0, 9)])


def test_k_nearest_is_symmetric_union() -> None:
    # Points on a line at 0, 1, 3, 7: 1-NN gives 0-1, 1-0, 3-1, 7-3 -> edges 0-1, 1-2, 2-3.
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0], [7.0, 0, 0]])
    g = Graph.k_nearest(pos, 1, 0.5)
    assert g.edges == [(0, 1), (1, 2), (2, 3)]
    coincident = np.zeros((3, 3))
    assert len(Graph.k_nearest(coincident, 1, 1.0).edges) >= 1
    assert np.all(np.diag(Graph.k_nearest(coincident, 2, 1.0).adjacency) == 0)


def test_immutable() -> None:
    g = Graph.ring(3, 1.0)
    with pytest.raises(ValueError):
        g.adjacency[0, 1] = 5.0
    with pytest.raises(AttributeError):
        g.adjacency = np.zeros((3, 3))  # type: ignore[misc]


def test_make_graph_dispatch() -> None:
    assert make_graph("ring", 4, 0.5) == Graph.ring(4, 0.5)
    assert make_graph("complete", 3, 1.0) == Graph.complete(3, 1.0)
    assert make_graph("path", 3, 1.0) == Graph.path(3, 1.0)
    assert make_graph("star", 3, 1.0) == Graph.star(3, 1.0)
    pos = np.random.default_rng(1).normal(size=(6, 3))
    assert make_graph("knn", 6, 1.0, positions=pos, k=2) == Graph.k_nearest(pos, 2, 1.0)
    a = Graph.path(3, 2.0).adjacency
    assert make_graph("custom", 3, 1.0, adjacency=a) == Graph.path(3, 2.0)
    assert set(TOPOLOGIES) >= {"ring", "complete", "path", "star", "k_nearest", "custom"}


@pytest.mark.parametrize(
    ("matrix", "pattern"),
    [
        (
            [[0, 1, 0.5], [1, 0, 1], [0, 1, 0]],
            r"^graph\.adjacency: must be symmetric.*entry \(0, 2\) is 0\.5 but \(2, 0\) is 0;",
        ),
        ([[0, -1], [-1, 0]], r"^graph\.adjacency: must be non-negative; entry \(0, 1\)"),
        ([[1, 0], [0, 0]], r"^graph\.adjacency: diagonal must be zero.*\(0, 0\)"),
        ([[0, 1, 2]], r"^graph\.adjacency: must be a square"),
        ([[0, np.nan], [np.nan, 0]], r"^graph\.adjacency: entries must be finite"),
    ],
)
def test_adjacency_validation(matrix: list, pattern: str) -> None:
    with pytest.raises(QuadmanipInputError, match=pattern) as info:
        Graph.from_adjacency(matrix)
    assert "\n" not in str(info.value)


def test_factory_validation() -> None:
    with pytest.raises(QuadmanipInputError, match=r"graph\.weight: must be a finite number > 0"):
        Graph.ring(4, 0.0)
    with pytest.raises(QuadmanipInputError, match=r"graph\.weight"):
        Graph.complete(4, float("inf"))
    with pytest.raises(QuadmanipInputError, match=r"graph\.n: must be an integer >= 1"):
        Graph.path(0, 1.0)
    with pytest.raises(QuadmanipInputError, match=r"graph\.center"):
        Graph.star(3, 1.0, center=3)
    with pytest.raises(QuadmanipInputError, match=r"graph\.k: must be an integer in \[1, 3\]"):
        Graph.k_nearest(np.zeros((4, 3)), 4, 1.0)
    with pytest.raises(QuadmanipInputError, match=r"graph\.topology: unknown topology 'torus'"):
        make_graph("torus", 4, 1.0)
    with pytest.raises(QuadmanipInputError, match=r"graph\.adjacency: required"):
        make_graph("custom", 4, 1.0)
    with pytest.raises(QuadmanipInputError, match=r"graph\.adjacency: is 3 x 3 but n = 4"):
        make_graph("custom", 4, 1.0, adjacency=Graph.ring(3, 1.0).adjacency)
    with pytest.raises(QuadmanipInputError, match=r"graph\.neighbors"):
        Graph.ring(3, 1.0).neighbors(3)
