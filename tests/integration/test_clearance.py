"""Whole-body clearance and the assembly gap on real runs (issue 13, item 3)."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from quadmanip.analysis.clearance import body_clearance
from quadmanip.analysis.clearance_report import clearance_report, spec_of
from quadmanip.analysis.metrics import summarize
from quadmanip.cli import main
from quadmanip.model.kinematics import kinematics_for
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate

#: Two paper robots hovering 0.9 m apart, arms along x: their centres are outside
#: r = 0.5 m (and R = 0.6 m: no repulsion), but the airframes (rotor hub at 0.4 m,
#: rotor radius 0.12 m) overlap by 0.14 m.
CLOSE_PAIR = """
name = "close-pair"
duration = 0.4
[robot]
preset = "paper"
[[agents]]
position = [0.0, 0.0, 5.0]
offset = [0.0, 0.0, 0.0]
joint_target = [0.0, 0.0]
[[agents]]
position = [0.9, 0.0, 5.0]
offset = [0.9, 0.0, 0.0]
joint_target = [0.0, 0.0]
[graph]
topology = "complete"
weight = 0.5
[velocity_graph]
topology = "complete"
weight = 0.5
[avoidance]
detection_radius = 0.6
safe_distance = 0.5
[solver]
method = "LSODA"
rtol = 1e-6
atol = 1e-8
[output]
sample_dt = 0.02
"""


def test_overlapping_airframes_raise_one_body_collision_event(tmp_path, capsys) -> None:
    path = tmp_path / "close.toml"
    path.write_text(CLOSE_PAIR)
    out = tmp_path / "run"
    rc = main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0  # the centres never come within r
    assert summary["min_pair_distance"] > 0.5
    assert summary["min_body_clearance"] == pytest.approx(0.9 - 1.04, abs=2e-3)
    assert summary["min_body_clearance_agents"] == [0, 1]
    assert summary["min_body_clearance_bodies"] == ["airframe 1-3", "airframe 1-3"]
    assert summary["body_collisions"] == 1
    events = [e for e in summary["events"] if e["kind"] == "body_collision"]
    assert len(events) == 1
    event = events[0]
    assert event["agents"] == [0, 1] and event["time"] == 0.0
    assert event["end"] == pytest.approx(0.4)
    assert event["clearance"] == pytest.approx(summary["min_body_clearance"])
    assert summary["assembly_gap"] is None and summary["assembly_pairs"] == []
    stdout = capsys.readouterr().out
    lines = [line for line in stdout.splitlines() if line.startswith("event: body_collision")]
    assert lines == [
        "event: body_collision — agents 0, 1 at t = 0 s: airframe 1-3 of agent 0 and "
        f"airframe 1-3 of agent 1 overlap by {-event['clearance']:.4f} m (body clearance "
        f"{event['clearance']:.4f} m < 0) until t = 0.4 s"
    ]
    assert "min_body_clearance" in stdout


@pytest.mark.slow
def test_example2_smooth_plates_close_with_a_gap_and_no_body_collision() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(load_scenario("example2-smooth"))
    s = summarize(result)
    # the plates of ring neighbours meet along an edge, opposite ones at the centre
    assert s["assembly_pairs"] == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    assert s["body_collisions"] == 0
    assert 0.0 < s["min_body_clearance"] < 0.5
    assert s["min_body_clearance_time"] > 30.0  # while the arms swing the plates in
    assert "component" in s["min_body_clearance_bodies"]
    # errata 20: the square settles 0.105 m too large, so the seams stay open by cm
    assert 0.04 < s["assembly_gap"] < 0.12
    assert s["assembly_gap_agents"] in ([0, 1], [0, 2], [1, 3], [2, 3])
    report = clearance_report(result)
    assert report is not None
    # the assembled plates are the only bodies exempt: without the exemption the opposite
    # plates touch at the centre, well below the run's minimum
    robot = kinematics_for(spec_of(result.scenario))
    free = body_clearance(robot, np.asarray(result.q)[-1:])
    assert free.value[0] < s["min_body_clearance"]
    assert set(free.bodies[0]) == {robot.n_joints + 2}  # the plate
    assert math.isfinite(report.trace.value[-1])
