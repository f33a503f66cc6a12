"""``[control.law_parameters]``: a law's own parameters set from the scenario file.

The pd-gravity plugin (examples/plugins/pd_gravity.py) declares k_att and d_att; the
scenario sets them by name, the run changes, and a name or length the law does not take
is one line naming the field, exit 2, from check and run alike.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import quadmanip
from quadmanip.cli import main
from quadmanip.scenario.messages import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
TOML = str(ROOT / "examples" / "plugins" / "pd_gravity.toml")


def _run(out: Path, *extra: str) -> dict:
    assert main(["run", TOML, "--out", str(out), "--no-figures", "--quiet", *extra]) == 0
    return json.loads((out / "summary.json").read_text())


def test_law_parameters_reach_the_compiled_law(tmp_path) -> None:
    default = _run(tmp_path / "a", "--duration", "3")
    soft = _run(
        tmp_path / "b",
        "--duration",
        "3",
        "--set",
        "control.law_parameters.k_att=[60, 60, 60]",
        "--set",
        "control.law_parameters.d_att=12",
    )
    assert default["status"] == soft["status"] == "completed"
    assert abs(default["max_tilt_deg"] - soft["max_tilt_deg"]) > 0.1


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_law_parameters_are_in_the_run_spec() -> None:
    from quadmanip.scenario.build import run_spec

    scn = quadmanip.load_scenario(TOML, overrides={"control.law_parameters.d_att": 7.0})
    spec = run_spec(scn)
    assert spec.law_parameters == {"d_att": (7.0, 7.0, 7.0)}
    controller = quadmanip.controller_for(scn, rate=200.0)
    par = controller.team.sampled_parameters(0.05, rate_on=True)
    assert 7.0 in par and controller.team.law_name == "pd-gravity"


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        (
            "control.law_parameters.k_d=3",
            "control.law_parameters.k_d (override): not a parameter of the law 'pd-gravity'",
        ),
        ("control.law_parameters.k_att=[1, 2]", "needs 3 value(s) (or one number for all), got 2"),
        ("control.law_parameters.k_att=nan", "is not a finite number within"),
        ("control.law_parameters.d_att='x'", "must be a number or a list of numbers"),
    ],
)
def test_bad_law_parameters_are_one_line_exit_2(setting, words, tmp_path, capsys) -> None:
    for command in (["check", TOML], ["run", TOML, "--out", str(tmp_path / "o")]):
        assert main([*command, "--set", setting]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
        assert "Traceback" not in err[0]
    assert not (tmp_path / "o").exists()


def test_the_paper_law_takes_none() -> None:
    with pytest.raises(ScenarioError, match="its parameters: none"):
        quadmanip.load_scenario("example1", overrides={"control.law_parameters.k": 1.0})
