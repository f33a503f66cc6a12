"""The batched least-correction QP of control/safety/qp.py and the "cbf" filter's QP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmanip.control.safety import AgentView, BarrierFilter, least_correction, pair_view
from quadmanip.control.safety.cbf import pair_constraints

quadprog = pytest.importorskip("quadprog")


def _reference(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """min ½‖x‖² s.t. a x ≥ b by quadprog (Goldfarb-Idnani); None when infeasible."""
    if a.shape[0] == 0:
        return np.zeros(3)
    try:
        return quadprog.solve_qp(np.eye(3), np.zeros(3), a.T.copy(), b.copy())[0]
    except ValueError:  # "constraints are inconsistent, no solution"
        return None


def test_single_constraint_is_a_projection() -> None:
    a = np.array([[[0.0, 0.0, 2.0]]])
    sol = least_correction(a, np.array([[3.0]]), np.array([[True]]))
    assert sol.feasible.all()
    np.testing.assert_allclose(sol.x, [[0.0, 0.0, 1.5]])


def test_inactive_when_nothing_is_violated() -> None:
    a = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    sol = least_correction(a, np.array([[-1.0, 0.0]]), np.ones((1, 2), bool))
    assert sol.rounds == 0 and sol.feasible.all()
    assert np.array_equal(sol.x, np.zeros((1, 3)))


def test_a_constraint_satisfied_at_zero_joins_when_the_first_step_breaks_it() -> None:
    # x·e1 ≥ 1 alone gives (1, 0, 0), which breaks −x1 + x2 ≥ −0.5: both become active
    a = np.array([[[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0]]])
    b = np.array([[1.0, -0.5]])
    sol = least_correction(a, b, np.ones((1, 2), bool))
    assert sol.rounds == 2 and sol.feasible.all()
    np.testing.assert_allclose(sol.x[0], _reference(a[0], b[0]), atol=1e-12)


def test_infeasible_opposite_constraints_are_reported() -> None:
    a = np.array([[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]])
    b = np.array([[1.0, 1.0], [1.0, 0.0]])
    valid = np.array([[True, True], [True, False]])
    sol = least_correction(a, b, valid)
    assert sol.feasible.tolist() == [False, True]
    assert _reference(a[0], b[0]) is None
    np.testing.assert_allclose(sol.x[1], [0.0, 1.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 7))
def test_agrees_with_quadprog(seed: int, width: int) -> None:
    rng = np.random.default_rng(seed)
    n = 12
    a = rng.normal(size=(n, width, 3))
    b = rng.normal(size=(n, width))
    valid = rng.random((n, width)) < 0.8
    sol = least_correction(a, b, valid)
    for k in range(n):
        ref = _reference(a[k][valid[k]], b[k][valid[k]])
        if ref is None:
            assert not sol.feasible[k]
            continue
        assert sol.feasible[k]
        # ill-conditioned random sets (‖x‖ ~ 10³) agree to their conditioning
        np.testing.assert_allclose(sol.x[k], ref, atol=1e-7 * (1.0 + np.linalg.norm(ref)))


def _view(p: np.ndarray, v: np.ndarray, acc: np.ndarray, mass: float = 2.0) -> AgentView:
    i, j = np.triu_indices(p.shape[0], k=1)
    pv = pair_view(0.0, i.astype(np.intp), j.astype(np.intp), p, v)
    return AgentView(pv, p, v, acc, mass * acc, mass, 4.0)


def test_cbf_inactive_when_every_pair_is_safe() -> None:
    flt = BarrierFilter(4.0, 1.0, alpha1=1.0, alpha2=2.0)
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    out = flt.agent_correction(_view(p, np.zeros((3, 3)), np.zeros((3, 3))))
    assert not out.active.any() and not out.infeasible.any()
    assert np.array_equal(out.force, np.zeros((3, 3)))


def test_cbf_brakes_a_head_on_pair_and_meets_its_half_constraint() -> None:
    flt = BarrierFilter(4.0, 1.0, alpha1=1.0, alpha2=2.0)
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    v = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    acc = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    mass = 2.0
    out = flt.agent_correction(_view(p, v, acc, mass))
    assert out.active.all() and not out.infeasible.any()
    # symmetric: equal and opposite, along the line of the pair
    np.testing.assert_allclose(out.force[0], -out.force[1])
    assert out.force[0, 0] < 0 and np.allclose(out.force[:, 1:], 0.0)
    # the two halves together give ψ2 = ḧ + (α1+α2) ḣ + α1 α2 h = 0 (active, exact)
    dp, dv = p[0] - p[1], v[0] - v[1]
    a_new = acc + out.force / mass
    h, hd = dp @ dp - 1.0, 2 * dp @ dv
    hdd = 2 * dv @ dv + 2 * dp @ (a_new[0] - a_new[1])
    assert abs(hdd + 3.0 * hd + 2.0 * h) < 1e-9


def test_cbf_split_constraints_match_the_hand_computed_half() -> None:
    p = np.array([[0.0, 0.0, 0.0], [0.0, 1.5, 0.0]])
    v = np.array([[0.0, 0.2, 0.0], [0.0, 0.0, 0.0]])
    acc = np.zeros((2, 3))
    agent, normal, rhs = pair_constraints(_view(p, v, acc, 3.0), 1.0, 1.0, 2.0, 16.0)
    dp, dv = p[0] - p[1], v[0] - v[1]
    c = 2 * dv @ dv + 3.0 * 2 * dp @ dv + 2.0 * (dp @ dp - 1.0)
    d = np.linalg.norm(dp)
    np.testing.assert_allclose(rhs, [-0.5 * c * 3.0 / (2 * d)] * 2)
    np.testing.assert_allclose(normal, [dp / d, -dp / d])
    assert agent.tolist() == [0, 1]


def test_cbf_reports_infeasible_and_limited() -> None:
    # agent 1 squeezed between 0 and 2, both rushing in: opposite constraints on agent 1
    flt = BarrierFilter(4.0, 1.0, alpha1=5.0, alpha2=5.0, max_force=5.0)
    p = np.array([[-1.2, 0.0, 0.0], [0.0, 0.0, 0.0], [1.2, 0.0, 0.0]])
    v = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-3.0, 0.0, 0.0]])
    out = flt.agent_correction(_view(p, v, np.zeros((3, 3))))
    # agent 1: pushed both ways (infeasible); 0 and 2: feasible, but above max_force
    # (agent 1 gets a best effort, limited too)
    assert out.infeasible.all() and out.active.all()
    np.testing.assert_allclose(np.linalg.norm(out.force, axis=1), [5.0, 5.0, 5.0])
    unlimited = BarrierFilter(4.0, 1.0, alpha1=5.0, alpha2=5.0)
    out = unlimited.agent_correction(_view(p, v, np.zeros((3, 3))))
    assert out.infeasible.tolist() == [False, True, False]


@pytest.mark.parametrize(
    ("option", "value"), [("alpha1", 0.0), ("alpha2", -1.0), ("max_force", float("nan"))]
)
def test_cbf_refuses_bad_gains(option: str, value: float) -> None:
    from quadmanip.errors import QuadmanipInputError

    with pytest.raises(QuadmanipInputError, match=f"avoidance.options.{option}: must be"):
        BarrierFilter(4.0, 1.0, **{option: value})
