"""The paper's two examples in closed loop, and the simulator's events (issue 3)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from quadmanip.analysis.metrics import summarize
from quadmanip.cli import main
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate
from quadmanip.sim.setup import SampledRateWarning


@pytest.fixture(scope="module")
def example1():
    return simulate(load_scenario("example1"))


@pytest.fixture(scope="module")
def example2():
    return simulate(load_scenario("example2"))


@pytest.fixture(scope="module")
def example2_smooth():
    return simulate(load_scenario("example2-smooth"))


@pytest.mark.slow
def test_example1_forms_the_square_without_collision(example1) -> None:
    s = summarize(example1)
    assert s["status"] == "completed"
    assert s["min_pair_distance"] > 2.0  # r
    assert s["formation_time"] is not None and s["formation_time"] <= 45.0
    assert s["formation_error_final"] < 0.05
    assert s["joint_error_final"] < 0.01  # manipulators back at α_d = 0
    # errata 19: the paper's "all thrusts greater than zero" does not hold
    assert s["rotor_thrust_min"] < -100.0


@pytest.mark.slow
def test_example2_assembles_with_the_predicted_residual(example2) -> None:
    s = summarize(example2)
    assert s["status"] == "completed"
    assert s["min_pair_distance"] > 0.5
    assert s["joint_error_final"] < 0.01
    # errata 20: √2 < R keeps the potential pushing at the goal, so the ring error stays
    # near 0.1 m at a_ij = 0.5 instead of converging to zero
    assert 0.05 < s["formation_error_final"] < 0.2
    # errata 21: the step in α_d asks for joint torques above 100 N·m
    assert np.abs(example2.joint_torques).max() > 100.0


@pytest.mark.slow
def test_example2_smooth_keeps_every_rotor_thrust_positive(example2_smooth) -> None:
    s = summarize(example2_smooth)
    assert s["status"] == "completed"
    assert s["rotor_thrust_min"] > 0.0
    assert s["rotor_thrust_max"] < 10.0
    assert s["max_tilt_deg"] < 2.0
    assert s["joint_error_final"] < 0.01


@pytest.mark.slow
def test_unit_weights_flip_a_quadrotor_within_three_seconds() -> None:
    """Errata 12: a_ij = b_ij = 1 asks for steep tilts and flips into the roll singularity."""
    scn = load_scenario(
        "example1",
        overrides={"graph.weight": 1.0, "velocity_graph.weight": 1.0, "duration": 4.0},
    )
    result = simulate(scn)
    assert result.status == "flipped"
    assert result.events[-1].time < 3.0
    assert result.time[-1] == pytest.approx(result.events[-1].time)


def test_a_collision_stops_the_run_cleanly() -> None:
    overrides = {
        "duration": 10.0,
        "avoidance.enabled": False,
        "agents.0.offset": [0.0, 0.0, 0.0],
        "agents.1.offset": [0.0, 0.0, 0.0],
        "agents.2.offset": [0.0, 0.0, 0.0],
        "agents.3.offset": [0.0, 0.0, 0.0],
    }
    result = simulate(load_scenario("example2-smooth", overrides=overrides))
    assert result.status == "collision"
    event = result.events[-1]
    i, j = event.agents
    d = np.linalg.norm(result.positions[-1, i] - result.positions[-1, j])
    assert d == pytest.approx(0.5, abs=1e-6)  # located on the boundary d = r
    assert summarize(result)["collisions"] >= 1


def test_runs_are_reproducible_bit_for_bit() -> None:
    scn = load_scenario("example1", overrides={"duration": 0.5})
    a, b = simulate(scn), simulate(scn)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.rotor_thrusts, b.rotor_thrusts)


def test_sampled_control_warns_when_the_rate_is_too_slow_for_the_gains() -> None:
    scn = load_scenario("example1", overrides={"duration": 0.05, "control.rate": 1000.0})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate(scn)
    assert any(issubclass(w.category, SampledRateWarning) for w in caught)


def test_sampled_and_continuous_agree_at_a_fast_rate() -> None:
    """A fast zero-order hold approaches the continuous closed loop (soft gains)."""
    soft = {
        "duration": 1.0,
        "gains.k_alpha1": [0.05, 0.05],
        "gains.k_alpha2": [0.02, 0.02],
    }
    cont = simulate(load_scenario("example2-smooth", overrides=soft))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        samp = simulate(
            load_scenario("example2-smooth", overrides={**soft, "control.rate": 2000.0})
        )
    assert samp.status == cont.status == "completed"
    np.testing.assert_allclose(samp.positions[-1], cont.positions[-1], atol=2e-3)


def test_cli_run_writes_summary_trajectories_and_figures(tmp_path, capsys) -> None:
    out = tmp_path / "ex1"
    rc = main(["run", "example1", "--duration", "1", "--out", str(out), "--quiet"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in [
        "status",
        "sim_time",
        "wall_time",
        "steps",
        "min_pair_distance",
        "safe_distance",
        "detection_radius",
        "collisions",
        "formation_error_final",
        "formation_time",
        "max_tilt_deg",
        "rotor_thrust_min",
        "rotor_thrust_max",
        "saturated_fraction",
        "joint_error_final",
        "joint_time",
    ]:
        assert key in summary
    assert summary["sim_time"] == pytest.approx(1.0)
    assert (out / "trajectories.nc").stat().st_size > 10_000
    assert len(list((out / "figures").glob("*.png"))) >= 7
    # an earlier run is never overwritten without --overwrite
    rc = main(["run", "example1", "--duration", "1", "--out", str(out), "--quiet"])
    assert rc == 2
    assert "--overwrite" in capsys.readouterr().err


def test_full_law_runs_and_differs_from_the_simplified_law() -> None:
    """(45)/(64)/(72) with q̈ estimated by a filter of q̇: stable, and not the same as (76)-(78)."""
    base = {"duration": 3.0}
    simple = simulate(load_scenario("example2-smooth", overrides=base))
    full = simulate(load_scenario("example2-smooth", overrides={**base, "control.law": "full"}))
    assert full.status == simple.status == "completed"
    diff = np.abs(full.positions[-1] - simple.positions[-1]).max()
    assert 1e-6 < diff < 0.05
