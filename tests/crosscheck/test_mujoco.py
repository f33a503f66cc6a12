"""Cross-check M, G and C q̇ + G against MuJoCo (mj_fullM and qfrc_bias after mj_forward).

MuJoCo's free-joint velocity is qvel = [ṗ (world), ω_b, α̇]; see ``builders.py`` for the
map and for how the paper's impossible quadrotor inertia is put into the compiled model.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from .builders import MujocoRobot, mjcf, random_states, robot_and_spec  # noqa: E402

#: hextilt: a URDF robot whose joints have fixed rotations (rpy), on six tilted rotors
ROBOTS = ["paper", "paper+component", "three-joint", "three-joint+component", "hextilt"]


@pytest.mark.parametrize("name", ROBOTS)
def test_matches_mujoco(name: str) -> None:
    robot, spec = robot_and_spec(name)
    engine = MujocoRobot(spec)
    assert engine.model.nv == spec.n_dof
    assert engine.model.body_subtreemass[1] == pytest.approx(spec.total_mass)
    for q, qd in random_states(spec.n_dof, count=20, seed=12):
        m, c, g = robot.dynamics_terms(q, qd)
        m_mj, h_mj, g_mj = engine.terms(q, qd)
        np.testing.assert_allclose(m, m_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(g, g_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(c @ qd + g, h_mj, rtol=0, atol=1e-9)


def test_mujoco_refuses_the_papers_quadrotor_inertia() -> None:
    """Errata 4: diag(1, 1, 2.48) breaks the triangle inequality; MuJoCo will not compile
    it, so the builder compiles a placeholder and writes the true moments afterwards."""
    _, spec = robot_and_spec("paper")
    xml, overwrite = mjcf(spec)
    assert list(overwrite) == [1]
    raw = xml.replace('diaginertia="1.0 1.0 2.0"', 'diaginertia="1.0 1.0 2.48"')
    assert raw != xml
    with pytest.raises(ValueError, match="(?i)inertia"):
        mujoco.MjModel.from_xml_string(raw)
    engine = MujocoRobot(spec)
    np.testing.assert_array_equal(engine.model.body_inertia[1], [1.0, 1.0, 2.48])
    np.testing.assert_allclose(engine.model.body_iquat[1], [1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("name", ["paper", "hextilt"])
def test_rotor_thrusts_match_mujoco_site_actuators(name: str) -> None:
    """Eq. (34)-(35) for any layout: u = [R_b Ω_f F; Qᵀ Ω_τ F; u_α] equals MuJoCo's
    generalised force of a thrust and drag torque at each rotor's site (the '+' of the
    paper; six tilted rotors of Hextilt, whose Ω is 6 × 6) and of the joint motors."""
    from quadmanip.model.actuation import generalized_force, quadrotor_mixer

    _, spec = robot_and_spec(name)
    engine = MujocoRobot(spec)
    mixer = quadrotor_mixer(spec.quadrotor)
    assert engine.model.nu == mixer.shape[1] + spec.n_joints
    rng = np.random.default_rng(7)
    for q, _ in random_states(spec.n_dof, count=10, seed=13):
        thrusts = rng.uniform(0.0, 10.0, mixer.shape[1])
        torques = rng.uniform(-2.0, 2.0, spec.n_joints)
        ours = generalized_force(q, thrusts, torques, mixer)
        np.testing.assert_allclose(ours, engine.actuation(q, thrusts, torques), rtol=0, atol=1e-9)


def test_a_mirrored_rotor_spin_is_caught() -> None:
    """The comparison has teeth: one rotor's drag torque with the wrong sign disagrees."""
    import dataclasses

    from quadmanip.model.actuation import generalized_force, quadrotor_mixer

    _, spec = robot_and_spec("hextilt")
    engine = MujocoRobot(spec)
    rotors = list(spec.quadrotor.rotors)
    rotors[0] = dataclasses.replace(rotors[0], spin=-rotors[0].spin)
    wrong = quadrotor_mixer(dataclasses.replace(spec.quadrotor, rotors=tuple(rotors)))
    q, _ = next(random_states(spec.n_dof, count=1, seed=4))
    thrusts, torques = np.full(6, 3.0), np.zeros(spec.n_joints)
    gap = generalized_force(q, thrusts, torques, wrong) - engine.actuation(q, thrusts, torques)
    assert np.abs(gap).max() > 1e-3
