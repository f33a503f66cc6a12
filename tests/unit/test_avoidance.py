"""Artificial potential of eqs. (42)-(44): values, gradient, antisymmetry, neighbour search."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadmanip.control import avoidance
from quadmanip.control.avoidance import (
    KDTREE_MIN_AGENTS,
    avoidance_gradient,
    make_apf,
    pair_gradient_coefficient,
    potential,
    sensed_pairs,
    total_potential,
)
from quadmanip.errors import QuadmanipInputError


def _pair_potential(pi: np.ndarray, pj: np.ndarray, R: float, r: float) -> float:
    return float(potential(np.sum((pi - pj) ** 2), R, r))


def _fixed_density(n: int, seed: int, density: float = 0.5) -> np.ndarray:
    side = (n / density) ** (1.0 / 3.0)
    return np.random.default_rng(seed).uniform(0.0, side, size=(n, 3))


def test_hand_computed_values() -> None:
    """R = 8, r = 2, p_i − p_j along x.

    d = 5: d² = 25, (d² − R²)/(d² − r²) = −39/21 = −13/7, so V = 169/49;
    c = 4·60·(−39)/21³ = −9360/9261, gradient = 5c e_x = −46800/9261 e_x ≈ −5.0535 e_x.
    d = 3: d² = 9, ratio = −55/5 = −11, so V = 121; c = 4·60·(−55)/5³ = −105.6,
    gradient = 3c e_x = −316.8 e_x.
    """
    R, r = 8.0, 2.0
    assert float(potential(25.0, R, r)) == pytest.approx(169.0 / 49.0, rel=1e-14)
    assert float(potential(9.0, R, r)) == pytest.approx(121.0, rel=1e-14)
    assert float(pair_gradient_coefficient(25.0, R, r)) == pytest.approx(-9360.0 / 9261.0, 1e-14)
    assert float(pair_gradient_coefficient(9.0, R, r)) == pytest.approx(-105.6, rel=1e-14)
    for d, expected in [(5.0, -46800.0 / 9261.0), (3.0, -316.8)]:
        pos = np.array([[d, 0.0, 0.0], [0.0, 0.0, 0.0]])
        grad = avoidance_gradient(pos, R, r)
        np.testing.assert_allclose(grad[0], [expected, 0.0, 0.0], rtol=1e-14)
        np.testing.assert_allclose(grad[1], [-expected, 0.0, 0.0], rtol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_gradient_matches_finite_difference_of_potential(seed: int) -> None:
    rng = np.random.default_rng(seed)
    R, r = 8.0, 2.0
    for _ in range(20):
        d = rng.uniform(1.05 * r, 0.98 * R)
        u = rng.normal(size=3)
        pj = rng.normal(size=3)
        pi = pj + d * u / np.linalg.norm(u)
        grad = avoidance_gradient(np.stack([pi, pj]), R, r)[0]
        h = 1e-5
        fd = np.array(
            [
                (_pair_potential(pi + h * e, pj, R, r) - _pair_potential(pi - h * e, pj, R, r))
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_gradient_zero_outside_R_at_r_and_inside_r() -> None:
    R, r = 1.5, 0.5
    d2 = np.array([0.0, 0.1**2, 0.49**2, r * r, R * R, 1.6**2, 100.0])
    np.testing.assert_array_equal(pair_gradient_coefficient(d2, R, r), 0.0)
    for d in [0.0, 0.3, r, R, 2.0, 10.0]:
        pos = np.array([[0.0, 0.0, 0.0], [0.0, d, 0.0]])
        np.testing.assert_array_equal(avoidance_gradient(pos, R, r), 0.0)
    # Just inside the band it is non-zero and attracts i towards j (so −∇ repels).
    c = pair_gradient_coefficient(np.array([(r * 1.01) ** 2, (R * 0.99) ** 2]), R, r)
    assert np.all(c < 0.0)


def test_potential_literal_values() -> None:
    """Eq. (42) as printed: 0 outside R, +inf at r, and 0 inside r (errata 8)."""
    R, r = 1.5, 0.5
    v = potential(np.array([0.0, 0.2**2, r * r, R * R, 4.0]), R, r)
    np.testing.assert_array_equal(v, [0.0, 0.0, np.inf, 0.0, 0.0])
    band = np.linspace(r * r * 1.0001, R * R * 0.9999, 50)
    v = potential(band, R, r)
    assert np.all(v > 0.0) and np.all(np.diff(v) < 0.0)


@pytest.mark.parametrize("method", ["all_pairs", "kdtree"])
def test_antisymmetry_eq_44(method: str) -> None:
    pos = _fixed_density(120, seed=3, density=0.5)
    grad = avoidance_gradient(pos, 1.5, 0.5, method=method)
    assert np.abs(grad).max() > 0.0
    np.testing.assert_allclose(grad.sum(axis=0), 0.0, atol=1e-12 * np.abs(grad).sum())


@pytest.mark.parametrize("seed", range(4))
def test_kdtree_equals_all_pairs_500_agents(seed: int) -> None:
    pos = _fixed_density(500, seed=seed, density=0.5)
    R, r = 1.5, 0.5
    g_all = avoidance_gradient(pos, R, r, method="all_pairs")
    g_tree = avoidance_gradient(pos, R, r, method="kdtree")
    np.testing.assert_allclose(g_tree, g_all, rtol=1e-12, atol=1e-12 * np.abs(g_all).max())
    assert total_potential(pos, R, r, method="kdtree") == pytest.approx(
        total_potential(pos, R, r, method="all_pairs"), rel=1e-12
    )
    np.testing.assert_allclose(avoidance_gradient(pos, R, r), g_tree, rtol=0, atol=0)


@settings(max_examples=60, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(2, 30), st.just(3)),
        elements=st.floats(-4.0, 4.0, allow_nan=False),
    )
)
def test_kdtree_equals_all_pairs_hypothesis(pos: np.ndarray) -> None:
    R, r = 1.5, 0.5
    g_all = avoidance_gradient(pos, R, r, method="all_pairs")
    g_tree = avoidance_gradient(pos, R, r, method="kdtree")
    scale = max(1.0, float(np.abs(g_all).max()))
    np.testing.assert_allclose(g_tree, g_all, rtol=1e-12, atol=1e-12 * scale)
    for a, b in zip(sensed_pairs(pos, R, "all_pairs"), sensed_pairs(pos, R, "kdtree"), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", ["all_pairs", "kdtree", "auto"])
def test_sensed_pairs_match_brute_force(method: str) -> None:
    pos = _fixed_density(200, seed=7, density=0.5)
    R = 1.5
    i, j, d = sensed_pairs(pos, R, method=method)
    expected = [
        (a, b, float(np.linalg.norm(pos[a] - pos[b])))
        for a, b in itertools.combinations(range(len(pos)), 2)
        if np.linalg.norm(pos[a] - pos[b]) <= R
    ]
    assert len(expected) > 100
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(a, b) for a, b, _ in expected]
    np.testing.assert_allclose(d, [e[2] for e in expected], rtol=1e-14)
    assert np.all(i < j)


def test_total_potential_and_gradient_match_brute_force() -> None:
    pos = _fixed_density(40, seed=11, density=0.5)
    R, r = 1.5, 0.5
    v = 0.0
    grad = np.zeros_like(pos)
    for a, b in itertools.permutations(range(len(pos)), 2):
        d2 = float(np.sum((pos[a] - pos[b]) ** 2))
        if a < b:
            v += float(potential(d2, R, r))
        grad[a] += float(pair_gradient_coefficient(d2, R, r)) * (pos[a] - pos[b])
    assert total_potential(pos, R, r) == pytest.approx(v, rel=1e-12)
    np.testing.assert_allclose(avoidance_gradient(pos, R, r), grad, rtol=1e-12, atol=1e-12)


def test_auto_switches_to_kdtree(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*_args: object) -> None:
        raise RuntimeError("kdtree used")

    monkeypatch.setattr(avoidance, "_pairs_kdtree", boom)
    small = _fixed_density(KDTREE_MIN_AGENTS - 1, seed=0)
    avoidance_gradient(small, 1.5, 0.5)  # all-pairs: no k-d tree
    with pytest.raises(RuntimeError, match="kdtree used"):
        avoidance_gradient(_fixed_density(KDTREE_MIN_AGENTS, seed=0), 1.5, 0.5)
    with pytest.raises(RuntimeError, match="kdtree used"):
        avoidance_gradient(small, 1.5, 0.5, method="kdtree")


def test_make_apf_is_pure_callable() -> None:
    pos = _fixed_density(30, seed=5)
    apf = make_apf(1.5, 0.5)
    before = pos.copy()
    np.testing.assert_array_equal(apf(pos), avoidance_gradient(pos, 1.5, 0.5))
    np.testing.assert_array_equal(pos, before)
    np.testing.assert_array_equal(apf(pos), apf(pos))


def test_edge_cases() -> None:
    assert avoidance_gradient(np.zeros((1, 3)), 1.5, 0.5).shape == (1, 3)
    assert avoidance_gradient(np.zeros((0, 3)), 1.5, 0.5, method="kdtree").shape == (0, 3)
    i, j, d = sensed_pairs(np.zeros((1, 3)), 1.5, method="kdtree")
    assert i.size == j.size == d.size == 0
    assert total_potential(np.array([[0.0, 0, 0], [0.5, 0, 0]]), 1.5, 0.5) == np.inf


def test_validation_messages() -> None:
    pos = np.zeros((2, 3))
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.safe_distance: must be"):
        avoidance_gradient(pos, 1.5, 0.0)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.safe_distance"):
        potential(1.0, 1.5, -1.0)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.detection_radius: .*R > r = 2"):
        make_apf(1.5, 2.0)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.detection_radius"):
        pair_gradient_coefficient(1.0, 2.0, 2.0)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.detection_radius"):
        sensed_pairs(pos, 0.0)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.method"):
        make_apf(1.5, 0.5, method="grid")  # type: ignore[arg-type]
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.positions"):
        avoidance_gradient(np.zeros(3), 1.5, 0.5)
    with pytest.raises(QuadmanipInputError, match=r"^avoidance\.positions"):
        total_potential(np.array([[np.nan, 0, 0]]), 1.5, 0.5)
