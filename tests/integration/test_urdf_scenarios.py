"""``robot.urdf`` and ``robot.rotors`` in a scenario (issue 15): paths, bad files, a team.

A scenario's URDF is relative to its file; every bad URDF is one line naming the element
through ``quadmanip check`` and ``run``, exit 2; the built-in ``hexarotor-team`` (three
Hextilt hexarotors with 5-DOF arms, imported from URDF) completes with no collision.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from quadmanip.cli import main
from quadmanip.model.urdf import PAPER_URDF
from quadmanip.scenario.build import robot_spec, simulate
from quadmanip.scenario.loader import load_scenario
from unit.test_urdf_import import BAD

SCENARIO = """\
name = "urdf"
duration = 0.2
[robot]
urdf = "robots/robot.urdf"
arm_length = 0.4
{extra}
[[agents]]
position = [0.0, 0.0, 5.0]
[[agents]]
position = [5.0, 0.0, 5.0]
[avoidance]
detection_radius = 3.0
safe_distance = 1.0
[solver]
backend = "casadi-vm"
"""


def _scenario(tmp_path: Path, urdf_text: str, extra: str = "") -> Path:
    (tmp_path / "robots").mkdir(exist_ok=True)
    (tmp_path / "robots" / "robot.urdf").write_text(urdf_text)
    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO.format(extra=extra))
    return path


def test_the_urdf_is_relative_to_the_scenario_file(tmp_path: Path) -> None:
    path = _scenario(tmp_path, PAPER_URDF.read_text())
    scn = load_scenario(path)
    assert scn.robot.urdf == str((tmp_path / "robots" / "robot.urdf").resolve())
    spec = robot_spec(scn)
    assert spec.n_joints == 2 and spec.quadrotor.n_rotors == 4


def test_a_preset_with_another_rotor_layout(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        SCENARIO.replace('urdf = "robots/robot.urdf"\narm_length = 0.4\n', "").replace(
            "{extra}", 'preset = "physical"\nrotors = "hex"'
        )
    )
    scn = load_scenario(path)
    spec = robot_spec(scn)
    assert spec.quadrotor.n_rotors == 6
    assert spec.quadrotor.arm_length == 0.4  # the preset's


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_urdf_in_a_scenario_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, case: str
) -> None:
    text, needle = BAD[case]
    path = _scenario(tmp_path, text)
    argv = [command, str(path)]
    if command == "run":
        argv += ["--out", str(tmp_path / "out"), "--quiet", "--no-figures"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("quadmanip: error:") and "robot.urdf" in err and needle in err
    assert not (tmp_path / "out").exists()


def test_a_urdf_robot_needs_its_arm_length(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario(tmp_path, PAPER_URDF.read_text())
    path.write_text(path.read_text().replace("arm_length = 0.4\n", ""))
    assert main(["check", str(path)]) == 2
    assert "robot.arm_length" in capsys.readouterr().err


def test_a_missing_urdf_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _scenario(tmp_path, PAPER_URDF.read_text())
    shutil.rmtree(tmp_path / "robots")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "robot.urdf" in err and "cannot read" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_the_hexarotor_team_flies_without_collision() -> None:
    scn = load_scenario("hexarotor-team")
    assert robot_spec(scn).quadrotor.n_rotors == 6
    result = simulate(scn)
    assert result.status == "completed"
    assert result.rotor_thrusts.shape[-1] == 6
    p = result.q[:, :, 0:3]
    gaps = np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)
    gaps[:, np.arange(3), np.arange(3)] = np.inf
    assert gaps.min() > scn.avoidance.safe_distance
    assert np.degrees(np.abs(result.q[:, :, 3:5]).max()) < 20.0
    target = np.array([a.joint_target for a in scn.agents])
    assert np.abs(result.q[-1, :, 6:] - target).max() < 0.02
