"""URDF import against Pinocchio's own URDF parser: M, C q̇ + G and G to 1e-9.

The robots are public aerial manipulators of ``example-robot-data`` (PyPI): Borinot, a
quadrotor with a 2-DOF arm, and Hextilt, a hexarotor with a 5-DOF arm (both with joint
origins that have ``rpy``, inertials off their link origin and fixed links), and the
package's URDF of the paper's robot. Pinocchio builds them with a free-flyer root
(``buildModelFromUrdf(path, JointModelFreeFlyer())``), at the base link's frame, merging
fixed links as we do. Ours put p at the base's centre of mass c (in the base frame,
Pinocchio's ``inertias[1].lever``): the base frame's origin is p − R c, so

    v_pin = [R_bᵀ ṗ + S(c) ω_b, ω_b, α̇],  ω_b = Q φ̇,

a velocity map T(q) with T[0:3, 3:6] = S(c) Q, and the transforms of builders.py.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from quadmanip.model import AerialManipulator
from quadmanip.model.urdf import PAPER_COMPONENT_URDF, PAPER_URDF

from .builders import _q_matrix, _q_matrix_dot, _rot, quaternion_wxyz, random_states

pin = pytest.importorskip("pinocchio")


def example_robot(relative: str) -> Path:
    """A file of the example-robot-data wheel (skips where it is not installed)."""
    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    for f in files:
        if str(f).endswith(relative):
            return Path(str(f.locate()))
    pytest.skip(f"example-robot-data has no {relative}")


BORINOT = "borinot_description/urdf/borinot_flying_arm_2.urdf"
HEXTILT = "hextilt_description/urdf/hextilt_flying_arm_5.urdf"


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class PinocchioURDF:
    """Pinocchio's model of a URDF file and our-coordinates wrappers around it."""

    def __init__(self, path: Path, gravity: float) -> None:
        self.model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        self.model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
        self.data = self.model.createData()
        self.c = np.array(self.model.inertias[1].lever)  # the base's centre of mass

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
        rot, qm = _rot(q[3:6]), _q_matrix(q[3:6])
        n = q.shape[0]
        t = np.eye(n)
        t[0:3, 0:3] = rot.T
        t[0:3, 3:6] = _skew(self.c) @ qm
        t[3:6, 3:6] = qm
        omega = qm @ qd[3:6]
        qmd = _q_matrix_dot(q[3:6], qd[3:6]) @ qd[3:6]
        tdot_qd = np.zeros(n)
        tdot_qd[0:3] = -np.cross(omega, rot.T @ qd[0:3]) + _skew(self.c) @ qmd
        tdot_qd[3:6] = qmd
        w, x, y, z = quaternion_wxyz(rot)
        qp = np.concatenate([q[0:3] - rot @ self.c, [x, y, z, w], q[6:]])
        v = t @ qd
        m_eng = pin.crba(self.model, self.data, qp)
        m_eng = np.triu(m_eng) + np.triu(m_eng, 1).T
        bias = pin.nle(self.model, self.data, qp, v)
        grav = pin.computeGeneralizedGravity(self.model, self.data, qp)
        return t.T @ m_eng @ t, t.T @ (bias + m_eng @ tdot_qd), t.T @ grav


CASES = {
    "borinot": (lambda: example_robot(BORINOT), {"rotors": "x", "arm_length": 0.25}),
    "hextilt": (lambda: example_robot(HEXTILT), {"rotors": "hex", "arm_length": 0.25}),
    "paper": (lambda: PAPER_URDF, {"arm_length": 0.4, "physical_inertia": "warn"}),
    "paper-component": (
        lambda: PAPER_COMPONENT_URDF,
        {"arm_length": 0.4, "physical_inertia": "warn", "component": "component"},
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_urdf_matches_pinocchio(case: str) -> None:
    where, kwargs = CASES[case]
    path = where()
    robot = AerialManipulator.from_urdf(path, **kwargs)  # type: ignore[arg-type]
    engine = PinocchioURDF(path, robot.spec.gravity)
    assert engine.model.nv == robot.n_dof
    assert sum(i.mass for i in engine.model.inertias) == pytest.approx(robot.spec.total_mass)
    pin_joints = [engine.model.names[i] for i in range(2, engine.model.njoints)]
    assert robot.joint_names == pin_joints  # chain order
    for q, qd in random_states(robot.n_dof, count=20, seed=5):
        m, c, g = robot.dynamics_terms(q, qd)
        m_pin, h_pin, g_pin = engine.terms(q, qd)
        np.testing.assert_allclose(m, m_pin, rtol=0, atol=1e-9)
        np.testing.assert_allclose(g, g_pin, rtol=0, atol=1e-9)
        np.testing.assert_allclose(c @ qd + g, h_pin, rtol=0, atol=1e-9)


def test_a_dropped_joint_rotation_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The comparison has teeth: Hextilt with its joints' rpy ignored disagrees."""
    import dataclasses

    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")  # CasADi's VM: no C build for one M(q)

    path = example_robot(HEXTILT)
    robot = AerialManipulator.from_urdf(path, rotors="hex", arm_length=0.25)
    links = tuple(
        dataclasses.replace(link, joint=dataclasses.replace(link.joint, rotation=np.eye(3)))
        for link in robot.spec.links
    )
    wrong = AerialManipulator(dataclasses.replace(robot.spec, links=links))
    engine = PinocchioURDF(path, robot.spec.gravity)
    q, qd = next(random_states(robot.n_dof, count=1, seed=2))
    # M alone (no Christoffel symbols to build for an 11-DOF robot): the rpy shows there
    assert np.abs(wrong.mass_matrix(q) - engine.terms(q, qd)[0]).max() > 1e-6
