"""Every rotor drawn where its layout puts it (issue 15 follow-up): skeleton, rings, frame,
the thrust plot's colours, the viewer's layout and `quadmanip check`'s robot name."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from quadmanip.analysis import figures
from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    robot_for_scenario,
    robot_reach,
    rotor_drawing,
    rotor_rings,
    skeleton,
)
from quadmanip.analysis.viewer import rotor_basis
from quadmanip.errors import PhysicalConsistencyWarning
from quadmanip.model import presets
from quadmanip.model.rotations import rotation_body
from quadmanip.model.rotors import LAYOUTS
from quadmanip.model.spec import Rotor
from quadmanip.sim.setup import robot_for


@pytest.fixture(autouse=True)
def _no_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")  # new specs: the VM, not minutes of cc


def paper_with(layout: str | tuple[Rotor, ...], component: bool = False) -> Any:
    """The paper's robot on another rotor layout (d = 0.4, c = 0.05)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        spec = presets.paper_spec(component=component)
    quad = spec.quadrotor
    rotors = (
        LAYOUTS[layout](quad.arm_length, quad.drag_factor) if isinstance(layout, str) else layout
    )
    return robot_for(dataclasses.replace(spec, quadrotor=dataclasses.replace(quad, rotors=rotors)))


def random_q(n: int, n_dof: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    bound = np.r_[[3.0] * 3, 0.8, 0.8, [np.pi] * (n_dof - 5)]
    return rng.uniform(-bound, bound, (n, n_dof))


def test_the_plus_skeleton_is_the_old_one_bit_for_bit() -> None:
    """The '+' of eq. (35) is drawn exactly as before: hubs at centre ± d·e_x, ± d·e_y,
    rings in the body x-y plane, the frame from rotor 1 to 3 and 2 to 4."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        robot = robot_for(presets.paper_spec(component=True))
    q = random_q(5, robot.n_dof)
    sk = skeleton(robot, q)
    d = float(robot.spec.quadrotor.arm_length)
    c, ex, ey = sk.centre, sk.ex, sk.ey
    old = np.stack([c + d * ex, c + d * ey, c - d * ex, c - d * ey], 1)
    assert sk.rotors.tobytes() == old.tobytes()
    assert sk.discs is None and sk.arms == ((0, 2), (1, 3))
    frame = np.stack([old[:, [0, 2]], old[:, [1, 3]]], axis=1)
    assert sk.frame().tobytes() == frame.tobytes()
    theta = np.linspace(0.0, 2.0 * np.pi, 17)
    ring = old[..., None, :] + 0.1 * (
        np.cos(theta)[:, None] * ex[:, None, None, :]
        + np.sin(theta)[:, None] * ey[:, None, None, :]
    )
    assert rotor_rings(sk, 0.1).tobytes() == ring.tobytes()
    arm = sum(link.length for link in robot.spec.links) + 0.5  # the plate's half diagonal
    assert robot_reach(robot.spec) == max(d * (1.0 + ROTOR_RADIUS_FRACTION), arm)


@pytest.mark.parametrize("layout", ["x", "hex", "hex-tilted"])
def test_hubs_and_rings_follow_the_layout(layout: str) -> None:
    robot = paper_with(layout)
    rotors = LAYOUTS[layout](0.4, 0.05)
    q = random_q(4, robot.n_dof, seed=1)
    sk = skeleton(robot, q)
    rot = rotation_body(q[:, 3:6])  # R_b = Rz(ψ)Rx(φ)Ry(θ)
    hubs = np.array([r.position for r in rotors])
    axes = np.array([r.axis for r in rotors])
    want = q[:, None, 0:3] + np.einsum("aij,kj->aki", rot, hubs)
    np.testing.assert_allclose(sk.rotors, want, atol=1e-12)
    n = len(rotors)
    assert sk.arms == tuple((k, k + n // 2) for k in range(n // 2))  # opposite: diameters
    rings = rotor_rings(sk, 0.12, m=9)
    assert rings.shape == (4, n, 10, 3)
    offset = rings - sk.rotors[..., None, :]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=-1), 0.12, atol=1e-12)
    normal = np.einsum("aij,kj->aki", rot, axes)  # each ring lies across its thrust axis
    np.testing.assert_allclose(np.einsum("akmi,aki->akm", offset, normal), 0.0, atol=1e-12)
    assert (sk.discs is None) == (layout != "hex-tilted")


def test_a_layout_without_opposite_rotors_draws_arms_from_the_centre() -> None:
    tri = tuple(
        Rotor((0.3 * np.cos(a), 0.3 * np.sin(a), 0.05), spin=1 if k % 2 == 0 else -1)
        for k, a in enumerate(np.linspace(0.0, 2.0 * np.pi, 3, endpoint=False))
    )
    robot = paper_with(tri)
    sk = skeleton(robot, random_q(2, robot.n_dof, seed=2))
    assert sk.arms == ((-1, 0), (-1, 1), (-1, 2))
    frame = sk.frame()
    assert frame.shape == (2, 3, 2, 3)
    np.testing.assert_array_equal(frame[:, :, 0], np.repeat(sk.centre[:, None], 3, axis=1))
    np.testing.assert_array_equal(frame[:, :, 1], sk.rotors)
    one = sk.take(1)
    np.testing.assert_array_equal(one.rotors, sk.rotors[1])
    assert one.arms == sk.arms


def test_a_urdf_scenario_read_back_draws_its_own_robot() -> None:
    """A run's scenario (as the dict a run folder stores) names a URDF robot on a hexarotor:
    the figures draw that robot, 11 coordinates and six rotors, not the paper's."""
    from quadmanip.scenario.loader import load_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("hexarotor-team")
    stored = json.loads(scenario.model_dump_json())
    robot = robot_for_scenario(stored)
    assert robot.n_dof == 11 and robot.spec.name == "hextilt_flying_arm_5"
    assert len(rotor_drawing(robot.spec).hubs) == 6
    assert skeleton(robot, np.zeros((2, 11))).rotors.shape == (2, 6, 3)


def test_the_thrust_plot_colours_every_rotor_apart(monkeypatch: pytest.MonkeyPatch) -> None:
    assert figures.rotor_colors(4) == ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    assert len(set(figures.rotor_colors(6))) == 6
    assert len({tuple(c) for c in figures.rotor_colors(12)}) == 12
    drawn: dict[str, list] = {}

    def capture(fig, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        legend = fig.legends[0]
        drawn["labels"] = [t.get_text() for t in legend.get_texts()]
        drawn["lines"] = [tuple(line.get_color()) for line in fig.axes[0].get_lines()]
        return path

    monkeypatch.setattr(figures, "_save", capture)
    t = np.linspace(0.0, 1.0, 11)
    thrusts = 3.0 + 0.1 * np.arange(6) + 0.01 * np.sin(t)[:, None, None] * np.ones((11, 2, 6))
    figures._fig_thrusts(SimpleNamespace(time=t, rotor_thrusts=thrusts), Path("t.png"), "T")
    assert drawn["labels"] == [f"F{k}" for k in range(1, 7)]
    assert len(set(drawn["lines"])) == 6


@pytest.mark.parametrize("layout", ["+", "hex", "hex-tilted"])
def test_the_viewer_basis_turns_rings_as_the_body_does(layout: str) -> None:
    """The page's ring vectors, [e_i, e_j, e_i × e_j] · m from two drawn hubs, are R_b's
    turn of each rotor's disc (what viewer.js computes, here in numpy)."""
    robot = paper_with(layout) if layout != "+" else paper_with(())
    drawing = rotor_drawing(robot.spec)
    basis = rotor_basis(drawing)
    assert basis is not None
    q = random_q(3, robot.n_dof, seed=3)
    sk = skeleton(robot, q)
    e1 = sk.rotors[:, basis["i"]] - sk.centre
    e2 = sk.rotors[:, basis["j"]] - sk.centre
    frame = np.stack([e1, e2, np.cross(e1, e2)], axis=-1)  # (agents, 3, 3)
    m = np.array(basis["m"])  # (N, 6): body coordinates of u and v
    u = np.einsum("aij,kj->aki", frame, m[:, :3])
    v = np.einsum("aij,kj->aki", frame, m[:, 3:])
    theta = np.linspace(0.0, 2.0 * np.pi, 17)
    rings = sk.rotors[..., None, :] + 0.1 * (
        np.cos(theta)[:, None] * u[:, :, None] + np.sin(theta)[:, None] * v[:, :, None]
    )
    np.testing.assert_allclose(rings, rotor_rings(sk, 0.1), atol=1e-8)


def test_check_prints_the_urdf_robots_name(capsys: pytest.CaptureFixture[str]) -> None:
    from quadmanip.cli import main

    assert main(["check", "hexarotor-team"]) == 0
    out = capsys.readouterr().out
    assert "robot hextilt_flying_arm_5 from hextilt_flying_arm_5.urdf, rotors hex" in out
    assert "robot paper" not in out
