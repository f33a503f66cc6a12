"""Frame sampling, agent lists and the robot geometry that animations and figures share."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from quadmanip.analysis.animation import auto_robot_scale, frame_samples, parse_agents
from quadmanip.analysis.geometry import (
    nice_bounds,
    plate_half_diagonal,
    rotor_rings,
    skeleton,
)
from quadmanip.errors import QuadmanipInputError


def test_frame_samples_follow_speed_and_fps() -> None:
    time = np.round(np.arange(0, 501) * 0.02, 10)  # 0 … 10 s at 50 Hz
    t, idx = frame_samples(time, fps=30, speed=1.0)
    assert len(t) == 301 and t[-1] == pytest.approx(10.0)
    assert np.all(np.abs(time[idx] - t) <= 0.01 + 1e-12)  # nearest logged sample
    t2, _ = frame_samples(time, fps=30, speed=2.0)
    assert len(t2) == 151
    t3, idx3 = frame_samples(time, fps=30, speed=1.0, max_frames=50)
    assert len(t3) == 50 and idx3[0] == 0 and idx3[-1] == 500
    t4, idx4 = frame_samples(np.array([3.0]), fps=30, speed=1.0)
    assert list(idx4) == [0] and list(t4) == [3.0]


def test_parse_agents_is_one_based() -> None:
    assert list(parse_agents("1,3", 4)) == [0, 2]
    assert list(parse_agents("2-4, 1", 4)) == [0, 1, 2, 3]
    assert list(parse_agents([4, 4, 2], 4)) == [1, 3]
    assert list(parse_agents(None, 3)) == [0, 1, 2]
    for bad in ("0", "5", "1,x", "3-1", ","):
        with pytest.raises(QuadmanipInputError, match="--agents"):
            parse_agents(bad, 4)


def test_auto_robot_scale() -> None:
    assert auto_robot_scale(8.0, 1.3) == 1.0  # Example 2: true size
    assert auto_robot_scale(34.0, 0.8) == 3.0  # Example 1's 30 m rhombus
    assert auto_robot_scale(1000.0, 0.8) == 100.0
    assert auto_robot_scale(10.0, 0.0) == 1.0


def test_nice_bounds_never_collapses() -> None:
    lo, hi = nice_bounds(np.array([[0.0, 0.0, 5.0], [10.0, 0.0, 5.0]]))
    assert hi[0] - lo[0] == pytest.approx(10.8)
    assert hi[1] - lo[1] == pytest.approx(2 * 1.6) and hi[2] - lo[2] == pytest.approx(3.2)
    lo, hi = nice_bounds(np.full((3, 3), np.nan))
    assert np.all(hi > lo)


def test_skeleton_of_the_paper_robot() -> None:
    from quadmanip.model import AerialManipulator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = AerialManipulator.paper(component=True)
    q = np.zeros((2, 8))
    q[1, :3] = [1.0, 2.0, 3.0]
    q[1, 7] = math.pi / 2  # α2 = π/2: link 2 horizontal along body +x
    sk = skeleton(robot, q)
    d = robot.spec.quadrotor.arm_length
    np.testing.assert_allclose(
        sk.rotors[0], [[d, 0, 0], [0, d, 0], [-d, 0, 0], [0, -d, 0]], atol=1e-12
    )
    np.testing.assert_allclose(sk.links[0], [[0, 0, 0], [0, 0, -0.3], [0, 0, -0.8]], atol=1e-12)
    np.testing.assert_allclose(sk.links[1, -1], [1.0 + 0.5, 2.0, 3.0 - 0.3], atol=1e-12)
    h = plate_half_diagonal(robot.spec.component)
    assert h == pytest.approx(0.5)
    centre = sk.plate[1].mean(axis=0)
    np.testing.assert_allclose(centre, sk.links[1, -1], atol=1e-12)
    assert np.ptp(sk.plate[1][:, 2]) == pytest.approx(0.0, abs=1e-12)  # lies flat
    rings = rotor_rings(sk, 0.1, m=8)
    assert rings.shape == (2, 4, 9, 3)
    np.testing.assert_allclose(np.linalg.norm(rings - sk.rotors[..., None, :], axis=-1), 0.1)
    big = sk.scaled(3.0)
    np.testing.assert_allclose(
        big.links[1, -1] - sk.centre[1], 3 * (sk.links[1, -1] - sk.centre[1])
    )
