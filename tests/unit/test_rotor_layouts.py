"""Rotor layouts and the allocation (70) for any of them (issue 15, item 2)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from quadmanip.errors import ModelError, PhysicalConsistencyWarning
from quadmanip.model import AerialManipulator, presets
from quadmanip.model.actuation import RotorLimits, allocate, allocate_bounded, mixer_matrix
from quadmanip.model.rotors import LAYOUTS, cross_layout, hex_layout, rotor_mixer
from quadmanip.model.spec import Rotor


@pytest.fixture(autouse=True)
def _no_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")  # new specs: the VM, not minutes of cc


def test_the_plus_layout_is_eq_35_bit_for_bit() -> None:
    d, c = 0.4, 0.05
    eq35 = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0, 1.0],
            [0.0, d, 0.0, -d],
            [-d, 0.0, d, 0.0],
            [c, -c, c, -c],
        ]
    )
    assert mixer_matrix(d, c).tobytes() == eq35.tobytes()  # no −0.0 either


def test_the_cross_layout_is_the_plus_turned_45_degrees() -> None:
    d, c = 0.3, 0.02
    mix = rotor_mixer(cross_layout(d, c))
    s = d / np.sqrt(2.0)
    np.testing.assert_allclose(mix[3], [s, s, -s, -s], atol=1e-15)  # roll: y of each hub
    np.testing.assert_allclose(mix[4], [-s, s, s, -s], atol=1e-15)  # pitch: −x
    np.testing.assert_allclose(mix[5], [c, -c, c, -c])


def _robot(rotors: tuple[Rotor, ...], **limits: float) -> AerialManipulator:
    spec = presets.physical_spec()
    quad = dataclasses.replace(spec.quadrotor, rotors=rotors, **limits)
    return AerialManipulator(dataclasses.replace(spec, quadrotor=quad))


def test_a_hexarotor_allocates_the_least_norm_thrusts_that_give_the_wrench() -> None:
    robot = _robot(hex_layout(0.4, 0.05))
    assert robot.n_rotors == 6 and robot.mixer.shape == (6, 6)
    assert np.linalg.matrix_rank(robot.mixer) == 4  # parallel axes: no lateral force
    q = np.array([0.0, 0.0, 1.0, 0.2, -0.1, 0.4, 0.3, 0.5])
    u = robot.gravity_vector(q) + np.r_[0.0, 0.0, 0.0, 0.1, -0.2, 0.05, 0.0, 0.0]
    thrusts, _ = robot.allocate(q, u)
    # the body z force and the torques are met exactly; the thrusts are the least-norm
    # ones that do (orthogonal to Ω's null space)
    wrench = robot.mixer @ thrusts
    u_back = robot.generalized_force(q, thrusts, np.zeros(2))
    np.testing.assert_allclose(u_back[3:6], u[3:6], atol=1e-12)
    null = np.linalg.svd(robot.mixer)[2][4:]
    np.testing.assert_allclose(null @ thrusts, 0.0, atol=1e-12)
    assert wrench[0] == pytest.approx(0.0) and wrench[1] == pytest.approx(0.0)


def test_tilted_rotors_make_the_allocation_exact() -> None:
    robot = _robot(LAYOUTS["hex-tilted"](0.4, 0.05))
    assert np.linalg.matrix_rank(robot.mixer) == 6  # fully actuated: Ω⁺ = Ω⁻¹
    np.testing.assert_allclose(robot.mixer_pinv @ robot.mixer, np.eye(6), atol=1e-12)
    q = np.array([0.5, 0.0, 1.0, 0.1, 0.2, -0.3, 0.0, 0.4])
    u = np.r_[0.3, -0.2, 12.0, 0.1, 0.05, -0.02, 0.0, 0.0]
    thrusts, _ = robot.allocate(q, u)
    np.testing.assert_allclose(robot.generalized_force(q, thrusts, np.zeros(2))[:6], u[:6])


def test_the_bounded_allocation_keeps_the_limits_and_agrees_inside_them() -> None:
    robot = _robot(hex_layout(0.4, 0.05), thrust_min=0.0, thrust_max=4.0)
    q = np.zeros((2, 8))
    u = np.stack([robot.gravity_vector(q[0]), robot.gravity_vector(q[0])])
    u[1, 3] = 8.0  # a roll torque that needs a negative thrust unbounded
    free, _ = robot.allocate(q, u)
    bounded, _ = robot.allocate_bounded(q, u)
    np.testing.assert_allclose(bounded[0], free[0], atol=1e-9)  # inside: the same
    assert free[1].min() < 0.0
    assert bounded[1].min() >= -1e-12 and bounded[1].max() <= 4.0 + 1e-12
    # the bounded answer is no worse than clipping the free one
    w = robot.mixer @ free[1]
    clipped = np.clip(free[1], 0.0, 4.0)
    assert np.linalg.norm(robot.mixer @ bounded[1] - w) <= np.linalg.norm(robot.mixer @ clipped - w)


def test_the_paper_quadrotor_allocation_is_the_old_one() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        robot = AerialManipulator.paper()
    q = np.array([0.0, 0.0, 1.0, 0.1, -0.2, 0.3, 0.2, 0.4])
    u = robot.gravity_vector(q) + 0.1
    thrusts, _ = robot.allocate(q, u)
    np.testing.assert_array_equal(
        thrusts, allocate(q, u, np.linalg.pinv(mixer_matrix(0.4, 0.05)))[0]
    )
    bounded, _ = allocate_bounded(q, u, robot.mixer, RotorLimits())
    np.testing.assert_allclose(bounded, thrusts, atol=1e-9)  # square, invertible: exact


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"position": (0.1, 0.0, 0.0), "axis": (0.0, 0.0, 0.0)}, "rotor.axis"),
        ({"position": (0.1, 0.0, 0.0), "spin": 0}, "rotor.spin"),
        ({"position": (0.1, 0.0, 0.0), "drag": -1.0}, "rotor.drag"),
        ({"position": (np.nan, 0.0, 0.0)}, "rotor.position"),
    ],
)
def test_a_bad_rotor_names_its_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ModelError, match=field):
        Rotor(**kwargs)


@pytest.mark.parametrize("layout", ["x", "hex", "hex-tilted"])
def test_the_kernels_allocate_as_the_model_does(layout: str) -> None:
    """The closed loop's allocation (sim/fast) is the model's Ω⁺ w, clipped, any layout."""
    from quadmanip.sim.fast.symbolic import parameter_vector, sampled_functions

    spec = presets.physical_spec()
    quad = dataclasses.replace(spec.quadrotor, rotors=LAYOUTS[layout](0.3, 0.04))
    spec = dataclasses.replace(spec, quadrotor=quad)
    robot = AerialManipulator(spec)
    control = sampled_functions(spec)[0]
    par = parameter_vector(
        2,
        k_p=[2.0, 2.0, 2.0],
        k_phi=[1.0, 1.0, 1.0],
        lambda_phi=[5.0, 5.0, 5.0],
        k_alpha1=[1.0, 1.0],
        lambda_alpha=[5.0, 5.0],
        feedforward=0.0,
        rate_on=0.0,
        memory_time=0.1,
        period=0.001,
        thrust_low=0.0,
        thrust_high=6.0,
        torque_limit=5.0,
    )
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 2)]
        qd = rng.uniform(-0.5, 0.5, 8)
        w = rng.uniform(-2.0, 2.0, 5)
        out = control(q, qd, w, np.zeros(3), np.zeros(4), par)
        thrust, raw, u = (np.array(out[k]).ravel() for k in (0, 1, 5))
        assert raw.shape == (robot.n_rotors,)
        np.testing.assert_allclose(raw, robot.allocate(q, u)[0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(thrust, np.clip(raw, 0.0, 6.0), rtol=0, atol=1e-12)
