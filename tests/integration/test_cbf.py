"""The distributed CBF safety filter ("cbf") in closed loop and at the CLI (issue 13)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadmanip.analysis.metrics import summarize
from quadmanip.cli import main
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate

BASE = "example2-smooth"
ARM = [0.0, 0.0]
FAST = {"control.consensus_soft_start": 0.0, "joint_reference.switch_time": 100.0}
# Two agents swap sides, 0.3 m off a head-on line (r = 0.5 m, R = 1.5 m).
CROSS = {
    **FAST,
    "graph.weight": 2.0,
    "velocity_graph.weight": 2.0,
    "agents": [
        {"position": [-3.0, 0.15, 5.0], "offset": [1.5, 0.0, 0.0], "joint_target": ARM},
        {"position": [3.0, -0.15, 5.0], "offset": [-1.5, 0.0, 0.0], "joint_target": ARM},
    ],
}


def run(duration: float, base: dict | None = None, **overrides: object):
    scenario = load_scenario(BASE, overrides={**(base or {}), "duration": duration, **overrides})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario)


def closest(result) -> float:
    d = result.pair_distances()
    n = d.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


@pytest.mark.parametrize(
    "extra",
    [{}, {"solver.method": "BDF"}, {"control.rate": 500.0}, {"faults.sensing.range": 1.4}],
    ids=str,
)
def test_cbf_keeps_pairs_apart_where_no_avoidance_collides(extra: dict) -> None:
    bare = run(4.0, CROSS, **{"avoidance.enabled": False, **extra})
    assert bare.status == "collision" or closest(bare) < 0.5
    safe = run(4.0, CROSS, **{"avoidance.kind": "cbf", **extra})
    assert safe.status == "completed", safe.events
    assert closest(safe) >= 0.5
    counts = summarize(safe)["safety_filter"]
    assert counts["active_evaluations"] > 0 and counts["infeasible_evaluations"] == 0
    assert counts["max_correction"] > 0.0


def test_cbf_inactive_when_safe_leaves_the_formation_exact() -> None:
    # Example 2's pairs stay far beyond r: the filter never acts, the run is the
    # avoidance-free one to the bit (where the potential pushes the square open)
    cbf = run(12.0, **{"avoidance.kind": "cbf"})
    free = run(12.0, **{"avoidance.enabled": False})
    assert summarize(cbf)["safety_filter"]["active_evaluations"] == 0
    assert np.array_equal(cbf.q, free.q)
    apf = run(12.0)
    assert np.abs(apf.q - free.q).max() > 1e-3


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("avoidance.kind=cbd", "avoidance.kind"),
        ("avoidance.options.alpha1=0", "avoidance.options.alpha1"),
        ("avoidance.options.alpha2=-2", "avoidance.options.alpha2"),
        ("avoidance.options.max_force=0", "avoidance.options.max_force"),
        ("avoidance.safe_distance=8", "avoidance.safe_distance"),
        ("faults.sensing.range=0.4", "faults.sensing.range"),
    ],
)
def test_cli_refuses_bad_cbf_input_in_one_line(setting: str, field: str, capsys, tmp_path) -> None:
    argv = ["run", BASE, "--set", "avoidance.kind=cbf", "--set", setting]
    assert main([*argv, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(lines) == 1 and field in lines[0], lines
    assert "Traceback" not in lines[0] and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_example2_smooth_with_cbf_closes_the_assembly() -> None:
    """Issue 13's target: completed, no collision, formation ≤ 5 mm, thrusts in (0, 10) N
    and the plates' gap within [−1, 5] mm."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(load_scenario(BASE, overrides={"avoidance.kind": "cbf"}))
    s = summarize(result)
    assert s["status"] == "completed" and s["collisions"] == 0
    assert s["formation_error_final"] <= 5e-3
    assert 0.0 < s["rotor_thrust_min"] and s["rotor_thrust_max"] < 10.0
    if "assembly_gap" in s:  # analysis/clearance.py's metric
        assert s.get("body_collisions", 0) == 0
        assert -1e-3 <= s["assembly_gap"] <= 5e-3


@pytest.mark.slow
def test_example1_with_cbf_forms_within_5_cm_by_45_s() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(load_scenario("example1", overrides={"avoidance.kind": "cbf"}))
    s = summarize(result)
    assert s["status"] == "completed" and s["collisions"] == 0
    assert s["min_pair_distance"] >= 2.0
    assert s["formation_time"] is not None and s["formation_time"] <= 45.0
    assert s["safety_filter"]["active_evaluations"] > 0
