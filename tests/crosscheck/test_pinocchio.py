"""Cross-check M, G and C q̇ + G against Pinocchio (crba, nle, generalized gravity).

Pinocchio's free-flyer velocity is v = [R_bᵀ ṗ, ω_b, α̇]; see ``builders.py`` for the map
v = T(q) q̇ and how M, C q̇ + G and G transform.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from .builders import PinocchioRobot, random_states, robot_and_spec  # noqa: E402

#: hextilt: a URDF robot whose joints have fixed rotations (rpy), on six tilted rotors
ROBOTS = ["paper", "paper+component", "three-joint", "three-joint+component", "hextilt"]


@pytest.mark.parametrize("name", ROBOTS)
def test_matches_pinocchio(name: str) -> None:
    robot, spec = robot_and_spec(name)
    engine = PinocchioRobot(spec)
    assert engine.model.nv == spec.n_dof
    assert sum(i.mass for i in engine.model.inertias) == pytest.approx(spec.total_mass)
    for q, qd in random_states(spec.n_dof, count=20, seed=11):
        m, c, g = robot.dynamics_terms(q, qd)
        m_pin, h_pin, g_pin = engine.terms(q, qd)
        np.testing.assert_allclose(m, m_pin, rtol=0, atol=1e-9)
        np.testing.assert_allclose(g, g_pin, rtol=0, atol=1e-9)
        np.testing.assert_allclose(c @ qd + g, h_pin, rtol=0, atol=1e-9)


def test_pinocchio_coriolis_matrix_agrees_on_the_velocity_product() -> None:
    """Pinocchio's own C(q, v) v equals nle − g (a sanity check of the engine calls)."""
    import pinocchio as pin

    _, spec = robot_and_spec("three-joint+component")
    engine = PinocchioRobot(spec)
    for q, qd in random_states(spec.n_dof, count=5, seed=3):
        qp = engine.configuration(q)
        v = engine.velocity(q, qd)
        c_pin = pin.computeCoriolisMatrix(engine.model, engine.data, qp, v)
        nle = pin.nle(engine.model, engine.data, qp, v)
        grav = pin.computeGeneralizedGravity(engine.model, engine.data, qp)
        np.testing.assert_allclose(c_pin @ v, nle - grav, atol=1e-10)


def test_hextilt_exercises_joint_rotations_and_tilted_rotors() -> None:
    """The "hextilt" spec is the case the builders' rotations and rotor sites are for."""
    _, spec = robot_and_spec("hextilt")
    assert sum(link.joint.turned for link in spec.links) >= 2
    axes = np.array([r.axis for r in spec.quadrotor.rotors])
    assert axes.shape == (6, 3) and np.abs(axes[:, :2]).max() > 0.1
