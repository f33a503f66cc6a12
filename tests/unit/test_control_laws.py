"""Each control law of Sec. 4 against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oracle.attitude import attitude_torque, desired_attitude, sliding_reference
from oracle.manipulator import arm_torque, coupling_condition
from oracle.position import (
    consensus_force,
    position_force,
    velocity_consensus_force,
)
from quadmanip.control.graph import Graph
from quadmanip.control.references import JointReference, SoftStart, smoothstep
from quadmanip.model.rotations import body_z_axis, rotation_body


def test_desired_attitude_hand_values() -> None:
    # a pure x demand tilts pitch by 45 deg: R_b e3 = [sin θ, −sin φ cos θ, cos φ cos θ]
    out = desired_attitude(np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 9.81]]), np.zeros(2))
    np.testing.assert_allclose(out[0], [0.0, np.pi / 4, 0.0], atol=1e-15)
    np.testing.assert_allclose(out[1], [0.0, 0.0, 0.0], atol=1e-15)
    # a +y demand needs a negative roll
    out = desired_attitude(np.array([[0.0, 1.0, 1.0]]), np.zeros(1))
    np.testing.assert_allclose(out[0], [-np.pi / 4, 0.0, 0.0], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.1, 40), st.floats(-3.1, 3.1))
def test_desired_attitude_points_thrust_along_force(
    ux: float, uy: float, uz: float, yaw: float
) -> None:
    """Errata 7: the corrected inverse of R_b e3 reproduces the force direction exactly."""
    force = np.array([[ux, uy, uz]])
    euler_d = desired_attitude(force, np.array([yaw]))
    euler_d[0, 2] = yaw  # the direction is exact at the current yaw
    b3 = body_z_axis(euler_d)[0]
    np.testing.assert_allclose(b3, force[0] / np.linalg.norm(force), atol=1e-12)


def test_paper_eqs_61_62_turn_an_x_demand_into_a_y_force() -> None:
    """The literal (61)-(62) swap roll and pitch for R_b = Rz Rx Ry (errata 7)."""
    ux, uy, uz = 1.0, 0.0, 1.0
    phi_paper = np.arctan((ux * 1.0 + uy * 0.0) / uz)
    theta_paper = np.arcsin((ux * 0.0 - uy * 1.0) / np.linalg.norm([ux, uy, uz]))
    b3 = rotation_body(np.array([phi_paper, theta_paper, 0.0]))[:, 2]
    assert b3[0] == pytest.approx(0.0, abs=1e-15)
    assert b3[1] < -0.7  # a -y force instead of +x


def test_sliding_reference_hand_values() -> None:
    err = np.array([[0.1, -0.2, 0.0]])
    rate = np.array([[1.0, 0.0, 2.0]])
    rate_d = np.array([[0.5, 0.5, 0.0]])
    lam = np.array([20.0, 20.0, 10.0])
    ref_rate, ref_acc, s = sliding_reference(err, rate, rate_d, lam, feedforward=False)
    np.testing.assert_allclose(ref_rate, [[-2.0, 4.0, 0.0]])
    np.testing.assert_allclose(ref_acc, [[-10.0, 10.0, -20.0]])
    np.testing.assert_allclose(s, [[3.0, -4.0, 2.0]])
    ref_rate, _, s = sliding_reference(err, rate, rate_d, lam, feedforward=True)
    np.testing.assert_allclose(ref_rate, [[-1.5, 4.5, 0.0]])
    np.testing.assert_allclose(s, [[2.5, -4.5, 2.0]])


def test_consensus_terms_on_a_ring() -> None:
    ring = Graph.ring(4, 0.5)
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0.0, 2, 0]])
    delta = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0], [0.0, 1, 0]])
    # agent 3 is 1 m off in y; its ring neighbours are agents 2 and 0
    # Σ_j a_ij[(p_i - p_j) - (δ_i - δ_j)]: agent 3: 0.5*[0,1,0] + 0.5*[0,1,0] = [0,1,0]
    out = consensus_force(ring.laplacian, p, delta)
    np.testing.assert_allclose(out[3], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(out[0], [0.0, -0.5, 0.0])
    np.testing.assert_allclose(out[2], [0.0, -0.5, 0.0])
    np.testing.assert_allclose(out[1], [0.0, 0.0, 0.0])
    v = np.array([[1.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0]])
    out = velocity_consensus_force(ring.laplacian, v)
    np.testing.assert_allclose(out[0], [1.0, 0, 0])  # 0.5*(1-0) twice
    np.testing.assert_allclose(out[1], [-0.5, 0, 0])


def test_position_force_adds_terms_with_the_papers_signs() -> None:
    one = np.ones((1, 3))
    out = position_force(
        coupling=1.0 * one,
        gravity=np.array([[0.0, 0.0, 15.696]]),
        avoidance_gradient=2.0 * one,
        consensus=3.0 * one,
        velocity_consensus=4.0 * one,
        velocities=np.array([[1.0, 0.0, -1.0]]),
        k_p=np.array([5.0, 5.0, 5.0]),
    )
    np.testing.assert_allclose(
        out, [[1 - 2 - 3 - 4 - 5, 1 - 2 - 3 - 4, 15.696 + 1 - 2 - 3 - 4 + 5]]
    )


def test_attitude_torque_hand_values() -> None:
    inertia = np.diag([1.0, 2.0, 3.0])[None]
    cor = np.zeros((1, 3, 3))
    cor[0, 0, 1] = 0.5
    out = attitude_torque(
        coupling=np.array([[0.1, 0.0, 0.0]]),
        gravity=np.array([[0.0, 0.2, 0.0]]),
        inertia=inertia,
        coriolis=cor,
        ref_rate=np.array([[0.0, 2.0, 0.0]]),
        ref_acc=np.array([[1.0, 1.0, 1.0]]),
        sliding=np.array([[1.0, 0.0, -1.0]]),
        k_phi=np.array([10.0, 10.0, 10.0]),
    )
    # [0.1 + 1 + 0.5*2 - 10, 0.2 + 2, 3 + 10]
    np.testing.assert_allclose(out, [[-7.9, 2.2, 13.0]])


def test_arm_torque_ring_coupling_hand_values() -> None:
    ring = (Graph.ring(4, 1.0).adjacency > 0).astype(float)
    s = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    zeros = np.zeros((4, 2))
    out = arm_torque(
        coupling=zeros,
        gravity=zeros,
        inertia=np.zeros((4, 2, 2)),
        coriolis=np.zeros((4, 2, 2)),
        ref_rate=zeros,
        ref_acc=zeros,
        sliding=s,
        neighbours=ring,
        k1=np.array([5.0, 5.0]),
        k2=np.array([2.0, 2.0]),
    )
    # agent 0: -5 + 2 (s_1 + s_3) = -1; 1: 2 (s_0 + s_2) = 2;
    # agent 2: 2 (s_1 + s_3) = 4; agent 3: -10 + 2 (s_2 + s_0) = -8
    np.testing.assert_allclose(out[:, 0], [-1.0, 2.0, 4.0, -8.0])
    # Theorem 4.4 on a ring: K1 - 2 K2 > 0
    np.testing.assert_allclose(coupling_condition(np.array([5.0]), np.array([2.0]), ring), [1.0])


def test_joint_reference_step_and_ramp() -> None:
    init, target = np.zeros((1, 2)), np.array([[1.0, 2.0]])
    step = JointReference(init, target, switch_time=30.0, shape="step")
    np.testing.assert_allclose(step(29.9)[0], init)
    np.testing.assert_allclose(step(30.0)[0], target)
    ramp = JointReference(init, target, switch_time=30.0, shape="ramp", ramp_duration=4.0)
    value, rate = ramp(32.0)
    np.testing.assert_allclose(value, 0.5 * target)  # smoothstep(1/2) = 1/2
    np.testing.assert_allclose(rate, 1.5 / 4.0 * target)  # 6 x (1 - x) / T at x = 1/2
    np.testing.assert_allclose(ramp(40.0)[0], target)
    assert smoothstep(0.0)[0] == 0.0 and smoothstep(1.0)[0] == 1.0
    assert SoftStart(0.0)(0.0) == 1.0 and SoftStart(5.0)(2.5) == pytest.approx(0.5)
