"""URDF import (issue 15, item 1): the paper's URDF, joint rpy, round trips, bad files."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from quadmanip.errors import PhysicalConsistencyWarning, QuadmanipInputError
from quadmanip.model import AerialManipulator, presets
from quadmanip.model.lean import lean_terms
from quadmanip.model.rotations import axis_angle
from quadmanip.model.spec import AerialManipulatorSpec, Joint, Link, RigidBody
from quadmanip.model.urdf import PAPER_COMPONENT_URDF, PAPER_URDF, spec_from_urdf
from quadmanip.model.urdf_writer import rpy_of, urdf_text


@pytest.fixture(autouse=True)
def _no_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every robot here is new: CasADi's VM builds it in a blink, a C compile in minutes."""
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")


def _quiet(fn, *args, **kwargs):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return fn(*args, **kwargs)


def test_paper_urdf_is_the_paper_robot() -> None:
    spec = _quiet(spec_from_urdf, PAPER_URDF, arm_length=0.4, physical_inertia="warn")
    assert spec == presets.paper_spec()
    comp = _quiet(
        spec_from_urdf,
        PAPER_COMPONENT_URDF,
        arm_length=0.4,
        physical_inertia="warn",
        component="component",
    )
    assert comp == presets.paper_spec(component=True)
    robot = _quiet(AerialManipulator.from_urdf, PAPER_URDF, arm_length=0.4, physical_inertia="warn")
    assert robot.joint_names == ["joint1", "joint2"]
    paper = _quiet(AerialManipulator.paper)
    q = np.array([0.3, -0.2, 1.0, 0.1, -0.2, 0.7, 0.4, 1.1])
    qd = np.linspace(-1.0, 1.0, 8)
    for ours, ref in zip(robot.dynamics_terms(q, qd), paper.dynamics_terms(q, qd), strict=True):
        np.testing.assert_array_equal(ours, ref)


def test_shipped_paper_urdf_is_the_writers_text() -> None:
    assert PAPER_URDF.read_text() == urdf_text(_quiet(presets.paper_spec))
    assert PAPER_COMPONENT_URDF.read_text() == urdf_text(_quiet(presets.paper_spec, component=True))


def test_the_paper_urdf_strict_refuses_the_impossible_inertia() -> None:
    with pytest.raises(QuadmanipInputError, match="root link 'base'.*triangle"):
        spec_from_urdf(PAPER_URDF, arm_length=0.4)


def _turned_spec(rot0: np.ndarray) -> tuple[AerialManipulatorSpec, AerialManipulatorSpec]:
    """The three-joint arm with a fixed rotation R₀ at joint 2, and the same robot with R₀
    folded into the later links by hand (axes, origins, centres and inertias turned)."""
    base = presets.three_joint_spec(component=True)
    l1, l2, l3 = base.links
    turned = dataclasses.replace(
        base,
        links=(l1, dataclasses.replace(l2, joint=dataclasses.replace(l2.joint, rotation=rot0)), l3),
    )
    # By hand: link 2's frame F' = F R₀ with F the unturned one; so in F, link 2's axis is
    # R₀ a, and its body and the next joint are turned by R₀ (the arm after it is rigidly
    # attached, so its later frames are unchanged if expressed via the new frame).
    # Equivalently: keep frames, express everything of link 2 in its unturned frame.
    # We instead turn R₀ into an equivalent joint on an identity-rotation chain:
    #   R₀ R(a, α) = R(R₀ a, α) R₀, so link 2 with axis R₀ a and its body turned by R₀,
    #   and link 3's joint origin and rotation taken through R₀ too.
    axis2 = rot0 @ np.array(l2.joint.axis)
    body2 = RigidBody(
        l2.body.mass,
        tuple(rot0 @ np.array(l2.body.com)),
        tuple(map(tuple, rot0 @ np.array(l2.body.inertia) @ rot0.T)),
    )
    j3 = l3.joint
    joint3 = Joint(axis=tuple(rot0 @ np.array(j3.axis)), origin=tuple(rot0 @ np.array(j3.origin)))
    body3 = RigidBody(
        l3.body.mass,
        tuple(rot0 @ np.array(l3.body.com)),
        tuple(map(tuple, rot0 @ np.array(l3.body.inertia) @ rot0.T)),
    )
    comp = base.component
    assert comp is not None
    comp2 = RigidBody(
        comp.mass,
        tuple(rot0 @ np.array(comp.com)),
        tuple(map(tuple, rot0 @ np.array(comp.inertia) @ rot0.T)),
    )
    by_hand = dataclasses.replace(
        base,
        links=(
            l1,
            Link(Joint(axis=tuple(axis2), origin=l2.joint.origin), body2, name="link2"),
            Link(joint3, body3, name="link3"),
        ),
        component=comp2,
    )
    return turned, by_hand


def test_a_joint_rotation_equals_the_arm_turned_by_hand() -> None:
    rot0 = axis_angle(np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5]), 0.9)
    turned, by_hand = _turned_spec(rot0)
    a, b = AerialManipulator(turned), AerialManipulator(by_hand)
    rng = np.random.default_rng(1)
    n = turned.n_dof
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    lean = [lean_terms(s, q, qd) for s in (turned, by_hand)]
    f = [ca.Function("f", [q, qd], [t.mass, t.coriolis, t.gravity, t.bias]) for t in lean]
    for _ in range(5):
        qs, qds = rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n)
        for x, y in zip(a.dynamics_terms(qs, qds), b.dynamics_terms(qs, qds), strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
        m, c, g = a.dynamics_terms(qs, qds)
        lean_a = [np.array(v) for v in f[0](qs, qds)]
        np.testing.assert_allclose(lean_a[0], m, atol=1e-12)  # the kernels' lean form too
        np.testing.assert_allclose(lean_a[1], c, atol=1e-12)
        np.testing.assert_allclose(lean_a[3].ravel(), c @ qds + g, atol=1e-12)
        np.testing.assert_allclose(
            np.array(f[1](qs, qds)[3]).ravel(), lean_a[3].ravel(), atol=1e-12
        )


def test_a_rotated_spec_round_trips_through_urdf(tmp_path: Path) -> None:
    rot0 = axis_angle(np.array([0.0, 0.6, 0.8]), -1.2)
    turned, _ = _turned_spec(rot0)
    np.testing.assert_allclose(
        axis_angle(np.array([0.0, 0.0, 1.0]), 0.0), np.eye(3)
    )  # sanity of the helper
    r, p, y = rpy_of(tuple(map(tuple, rot0)))  # type: ignore[arg-type]
    rebuilt = (
        axis_angle(np.array([0.0, 0.0, 1.0]), y)
        @ axis_angle(np.array([0.0, 1.0, 0.0]), p)
        @ axis_angle(np.array([1.0, 0.0, 0.0]), r)
    )
    np.testing.assert_allclose(rebuilt, rot0, atol=1e-14)
    file = tmp_path / "turned.urdf"
    file.write_text(urdf_text(turned))
    back = AerialManipulator.from_urdf(file, arm_length=0.4, component="component")
    ref = AerialManipulator(turned)
    q = np.linspace(-0.8, 0.9, turned.n_dof)
    qd = np.linspace(1.0, -0.7, turned.n_dof)
    for x, y in zip(back.dynamics_terms(q, qd), ref.dynamics_terms(q, qd), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ bad files
LINK = (
    '<link name="{n}"><inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/>'
    '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/></inertial></link>'
)
BASE = (
    '<link name="base"><inertial><mass value="1"/>'
    '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.039"/></inertial></link>'
)


def _joint(name: str, parent: str, child: str, kind: str = "revolute") -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        '<origin xyz="0 0 -0.1" rpy="0.1 0 0"/><axis xyz="0 1 0"/>'
        '<limit effort="1" lower="-1" upper="1" velocity="1"/></joint>'
    )


def _robot(*parts: str) -> str:
    return '<?xml version="1.0"?><robot name="bad">' + "".join(parts) + "</robot>"


BAD = {
    "loop": (
        _robot(
            BASE,
            LINK.format(n="a"),
            LINK.format(n="b"),
            _joint("j1", "base", "a"),
            _joint("j2", "a", "b"),
            _joint("j3", "b", "a"),
        ),  # fmt: skip
        "link 'a' is the child of joints 'j1' and 'j3', a closed loop",
    ),
    "no revolute joint": (
        _robot(BASE, LINK.format(n="a"), _joint("j1", "base", "a", "fixed")),
        "no revolute joint",
    ),
    "missing inertial": (
        _robot(BASE, '<link name="a"/>', _joint("j1", "base", "a")),
        "link 'a' has no <inertial>",
    ),
    "non-positive-definite inertia": (
        _robot(
            BASE,
            LINK.format(n="a").replace('izz="0.0005"', 'izz="-0.0005"'),
            _joint("j1", "base", "a"),
        ),  # fmt: skip
        "link 'a' <inertia> is not positive definite",
    ),
    "prismatic": (
        _robot(BASE, LINK.format(n="a"), _joint("slide", "base", "a", "prismatic")),
        "joint 'slide' has type='prismatic'",
    ),
    "continuous": (
        _robot(BASE, LINK.format(n="a"), _joint("spin", "base", "a", "continuous")),
        "joint 'spin' has type='continuous'",
    ),
    "not urdf": ("just some text, no XML", "not a URDF file"),
    "not urdf xml": ("<robot><link/></robot>", "not a URDF file"),
    "branching arm": (
        _robot(
            BASE,
            LINK.format(n="a"),
            LINK.format(n="b"),
            _joint("j1", "base", "a"),
            _joint("j2", "base", "b"),
        ),  # fmt: skip
        "joint 'j2' starts a second branch",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_urdf_is_one_line_naming_the_element(case: str, tmp_path: Path) -> None:
    text, expected = BAD[case]
    file = tmp_path / "robot.urdf"
    file.write_text(text)
    with pytest.raises(QuadmanipInputError) as info:
        AerialManipulator.from_urdf(file, arm_length=0.3)
    message = str(info.value)
    assert "\n" not in message
    assert expected in message
    assert message.startswith(str(file))


def test_the_good_version_of_the_bad_files_loads(tmp_path: Path) -> None:
    file = tmp_path / "robot.urdf"
    file.write_text(
        _robot(
            BASE,
            LINK.format(n="a"),
            LINK.format(n="tip"),
            _joint("j1", "base", "a"),
            _joint("fix", "a", "tip", "fixed"),
        )  # fmt: skip
    )
    spec = spec_from_urdf(file, arm_length=0.3)
    assert spec.n_joints == 1
    assert spec.links[0].body.mass == pytest.approx(0.4)  # the fixed tip merged into a
    assert spec.links[0].joint.turned


def test_an_inertial_rpy_turns_the_inertia(tmp_path: Path) -> None:
    turned = (
        LINK.format(n="a")
        .replace('<origin xyz="0 0 -0.1"/>', '<origin xyz="0 0 -0.1" rpy="0.3 -0.4 1.1"/>')
        .replace('ixy="0"', 'ixy="0.0002"')
    )
    file = tmp_path / "robot.urdf"
    file.write_text(_robot(BASE, turned, _joint("j1", "base", "a")))
    spec = spec_from_urdf(file, arm_length=0.3)
    rot = (
        axis_angle(np.array([0.0, 0.0, 1.0]), 1.1)
        @ axis_angle(np.array([0.0, 1.0, 0.0]), -0.4)
        @ axis_angle(np.array([1.0, 0.0, 0.0]), 0.3)
    )
    local = np.array([[0.001, 0.0002, 0.0], [0.0002, 0.001, 0.0], [0.0, 0.0, 0.0005]])
    np.testing.assert_allclose(spec.links[0].body.inertia, rot @ local @ rot.T, atol=1e-15)
    assert spec.links[0].body.com == (0.0, 0.0, -0.1)
