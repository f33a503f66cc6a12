"""Cross-check M, G and C q̇ + G against MuJoCo (mj_fullM and qfrc_bias after mj_forward).

MuJoCo's free-joint velocity is qvel = [ṗ (world), ω_b, α̇]; see ``builders.py`` for the
map and for how the paper's impossible quadrotor inertia is put into the compiled model.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from .builders import MujocoRobot, mjcf, random_states, robot_and_spec  # noqa: E402

ROBOTS = ["paper", "paper+component", "three-joint", "three-joint+component"]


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
