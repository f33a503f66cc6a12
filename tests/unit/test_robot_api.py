"""Every `AerialManipulator` method the README lists takes one state or a batch of agents.

The batch of 3 must equal the three single-state calls stacked, and one state against a
batch must broadcast like a repeated state (issue 10).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadmanip import AerialManipulator
from quadmanip.errors import PhysicalConsistencyWarning, QuadmanipInputError
from quadmanip.model import presets

README = Path(__file__).resolve().parents[2] / "README.md"


def _robots() -> dict[str, AerialManipulator]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return {
            "paper+component": AerialManipulator.paper(component=True),
            "three-joint": AerialManipulator(presets.three_joint_spec()),
        }


ROBOTS = _robots()


def _states(robot: AerialManipulator, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.6, 0.6, (n, robot.n_dof))
    q[:, :3] = rng.uniform(-5.0, 5.0, (n, 3))
    return {
        "q": q,
        "qd": rng.normal(size=(n, robot.n_dof)),
        "u": rng.normal(scale=5.0, size=(n, robot.n_dof)),
        "thrusts": rng.uniform(0.0, 10.0, (n, 4)),
        "torques": rng.normal(size=(n, robot.n_joints)),
    }


# method name -> (call on the robot and one row of inputs)
Call = Callable[[AerialManipulator, dict[str, np.ndarray]], Any]
CALLS: dict[str, Call] = {
    "mass_matrix": lambda r, s: r.mass_matrix(s["q"]),
    "coriolis_matrix": lambda r, s: r.coriolis_matrix(s["q"], s["qd"]),
    "gravity_vector": lambda r, s: r.gravity_vector(s["q"]),
    "dynamics_terms": lambda r, s: r.dynamics_terms(s["q"], s["qd"]),
    "forward_dynamics": lambda r, s: r.forward_dynamics(s["q"], s["qd"], s["u"]),
    "kinetic_energy": lambda r, s: r.kinetic_energy(s["q"], s["qd"]),
    "potential_energy": lambda r, s: r.potential_energy(s["q"]),
    "generalized_force": lambda r, s: r.generalized_force(s["q"], s["thrusts"], s["torques"]),
    "allocate": lambda r, s: r.allocate(s["q"], s["u"]),
    "hover_thrusts": lambda r, s: r.hover_thrusts(s["q"]),
    "blocks": lambda r, s: r.blocks(r.mass_matrix(s["q"])),
    "body_poses": lambda r, s: r.body_poses(s["q"]),
}


def _flatten(value: Any, prefix: str = "") -> dict[str, np.ndarray]:
    """Every array in a result (tuples, dicts of dicts) under a path name."""
    if isinstance(value, dict):
        out: dict[str, np.ndarray] = {}
        for key, item in value.items():
            out.update(_flatten(item, f"{prefix}/{key}"))
        return out
    if isinstance(value, tuple | list):
        out = {}
        for k, item in enumerate(value):
            out.update(_flatten(item, f"{prefix}/{k}"))
        return out
    return {prefix: np.asarray(value)}


def test_the_table_covers_every_method_the_readme_lists() -> None:
    text = README.read_text("utf-8")
    found = re.search(r"`AerialManipulator` methods:(.*?)Every one takes", text, re.S)
    assert found, "README: the list of AerialManipulator methods moved; update this test"
    listed = set(re.findall(r"`(\w+)`", found.group(1)))
    assert listed == set(CALLS)
    for name in listed:
        assert callable(getattr(AerialManipulator, name))


@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
@pytest.mark.parametrize("method", sorted(CALLS))
def test_a_batch_of_three_equals_the_stacked_singles(robot_name: str, method: str) -> None:
    robot = ROBOTS[robot_name]
    batch = _states(robot, 3)
    together = _flatten(CALLS[method](robot, batch))
    singles = [
        _flatten(CALLS[method](robot, {k: v[i] for k, v in batch.items()})) for i in range(3)
    ]
    assert together and set(together) == set(singles[0])
    for key, value in together.items():
        single_shape = singles[0][key].shape
        assert value.shape == (3, *single_shape), (method, key)
        stacked = np.stack([s[key] for s in singles])
        np.testing.assert_allclose(value, stacked, rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("method", sorted(CALLS))
def test_one_state_broadcasts_against_a_batch(method: str) -> None:
    """Only q is a batch: the rest of the inputs are one state, shared by every agent."""
    robot = ROBOTS["paper+component"]
    batch = _states(robot, 3, seed=1)
    mixed = {k: (v if k == "q" else v[0]) for k, v in batch.items()}
    repeated = {k: (v if k == "q" else np.repeat(v[:1], 3, axis=0)) for k, v in batch.items()}
    got, want = _flatten(CALLS[method](robot, mixed)), _flatten(CALLS[method](robot, repeated))
    assert set(got) == set(want)
    for key in want:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
def test_hover_thrusts_hold_any_level_state_still(robot_name: str) -> None:
    robot = ROBOTS[robot_name]
    q = _states(robot, 4, seed=2)["q"]
    q[:, 3:5] = 0.0  # level: φ = θ = 0; any position, yaw and joint angles
    thrusts = robot.hover_thrusts(q)
    assert thrusts.shape == (4, 4)
    joints = robot.gravity_vector(q)[:, 6:]  # the joints hold G_α themselves
    u = robot.generalized_force(q, thrusts, joints)
    qdd = robot.forward_dynamics(q, np.zeros_like(q), u)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
    # the default is the level robot with the arm hanging: its weight on four rotors
    level = robot.hover_thrusts()
    np.testing.assert_allclose(level, robot.hover_thrusts(np.zeros(robot.n_dof)), rtol=1e-15)
    np.testing.assert_allclose(level.sum(), robot.spec.total_mass * robot.spec.gravity)


def test_a_tilted_hover_state_gets_the_thrust_along_body_z() -> None:
    """Where the rotors cannot hold q, hover_thrusts is the allocation (70) of G(q)."""
    robot = ROBOTS["paper+component"]
    q = np.zeros(robot.n_dof)
    q[3] = 0.3
    thrusts, _ = robot.allocate(q, robot.gravity_vector(q))
    np.testing.assert_allclose(robot.hover_thrusts(q), thrusts, rtol=1e-15)
    weight = robot.spec.total_mass * robot.spec.gravity
    np.testing.assert_allclose(robot.hover_thrusts(q).sum(), weight * np.cos(0.3), rtol=1e-12)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda r: r.mass_matrix(np.zeros(7)), r"^q: expected shape \(8,\) .* got \(7,\)$"),
        (lambda r: r.hover_thrusts(np.zeros((2, 9))), r"^q: expected shape \(8,\)"),
        (
            lambda r: r.coriolis_matrix(np.zeros((3, 8)), np.zeros((2, 8))),
            r"^q, qd: batches of different sizes",
        ),
        (
            lambda r: r.generalized_force(np.zeros(8), np.zeros(3), np.zeros(2)),
            r"^rotor_thrusts: expected shape \(4,\)",
        ),
        (lambda r: r.allocate(np.zeros(8), np.zeros(6)), r"^u: expected shape \(8,\)"),
        (
            lambda r: r.forward_dynamics(np.zeros((3, 8)), np.zeros(8), np.zeros((2, 8))),
            r"^q, u: batches of different sizes",
        ),
        (lambda r: r.blocks(np.zeros(8)), r"^matrix: expected shape \(8, 8\)"),
    ],
)
def test_a_wrong_shape_is_one_line_naming_the_argument(call: Any, message: str) -> None:
    with pytest.raises(QuadmanipInputError, match=message) as info:
        call(ROBOTS["paper+component"])
    assert "\n" not in str(info.value)
