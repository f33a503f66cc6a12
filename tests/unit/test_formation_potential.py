"""The formation-aware potential "apf_formation" (control/safety/formation.py)."""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.control.safety import (
    ArtificialPotential,
    FormationPotential,
    make_filter,
    numeric_pair_jacobian,
    pair_view,
)
from quadmanip.errors import QuadmanipInputError

# a unit square's corners: neighbours 1 m apart, diagonals √2 (R = 1.5, r = 0.5)
SQUARE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])


def _pairs(p: np.ndarray):
    i, j = np.triu_indices(p.shape[0], k=1)
    return pair_view(0.0, i.astype(np.intp), j.astype(np.intp), p)


def test_zero_at_the_formation_where_the_paper_potential_pushes() -> None:
    flt = FormationPotential(1.5, 0.5, SQUARE)
    at_goal = _pairs(SQUARE + 3.0)
    assert np.array_equal(flt.pair_force(at_goal), np.zeros((6, 3)))
    assert np.abs(ArtificialPotential(1.5, 0.5).pair_force(at_goal)).max() > 0.1


def test_pushes_a_pair_closer_than_its_formation_distance_as_eq_42_with_R_ij() -> None:
    flt = FormationPotential(1.5, 0.5, SQUARE)
    p = SQUARE.copy()
    p[1, 0] = 0.8  # agents 0 and 1: 0.8 m < 1 m apart
    # off the kinks at d = R_ij, where eq. (42)'s Hessian jumps
    p[2:] = [[1.05, 1.02, 0.0], [0.0, 1.03, 0.0]]
    pairs = _pairs(p)
    force = flt.pair_force(pairs)
    ref = ArtificialPotential(1.0, 0.5).pair_force(pairs)  # R_01 = 1
    np.testing.assert_array_equal(force[0], ref[0])
    assert force[0, 0] < 0.0  # pushes 0 away from 1 (−x)
    dp, _ = flt.pair_jacobian(pairs)
    num, _ = numeric_pair_jacobian(flt, pairs)
    np.testing.assert_allclose(dp, num, rtol=1e-5, atol=1e-6)


def test_the_paper_potential_where_every_formation_distance_is_beyond_R() -> None:
    far = 4.0 * SQUARE
    flt = FormationPotential(1.5, 0.5, far)
    pairs = _pairs(np.array([[0.0, 0, 0], [1.2, 0, 0], [10, 0, 0], [0, 10, 0]]))
    np.testing.assert_array_equal(
        flt.pair_force(pairs), ArtificialPotential(1.5, 0.5).pair_force(pairs)
    )


def test_refuses_a_formation_that_collides_by_design() -> None:
    with pytest.raises(QuadmanipInputError, match=r"agents.offset: agents 0 and 1 are 0.4 m"):
        FormationPotential(1.5, 0.5, 0.4 * SQUARE)


def test_make_filter_passes_the_offsets_and_refuses_them_as_an_option() -> None:
    flt = make_filter("apf_formation", 1.5, 0.5, {}, offsets=SQUARE)
    assert isinstance(flt, FormationPotential) and flt.offsets.shape == (4, 3)
    with pytest.raises(QuadmanipInputError, match="avoidance.options.offsets"):
        make_filter("apf_formation", 1.5, 0.5, {"offsets": SQUARE.tolist()}, offsets=SQUARE)
