"""The small-team sampled loop in C (issue 12, item 1) against the per-period Python loop.

``run_sampled_fast`` runs a small fault-free team's periods between two logged samples in
one C call (quadmanip.sim.fast.teamloop); the Python loop it replaces is still there for
everything else. Here both run the same scenarios (the C loop switched off by making its
``obstacle`` answer) and must agree to round-off: the same steps, samples, events (at the
same sample), saturation flags and closest approach.
"""

from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np
import pytest

from quadmanip.control.avoidance import coefficient_and_slope
from quadmanip.control.references import SoftStart
from quadmanip.model import compiled
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import build_fast_team, simulate
from quadmanip.sim.fast import run as run_module
from quadmanip.sim.fast import teamloop
from quadmanip.sim.fast.loopkernel import CASADI_OPS
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.result import Result

needs_cc = pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")

#: Example 1 sampled at 1 kHz with a soft arm (the paper's joint loop needs ~50 µs).
SAMPLED = {
    "control.rate": 1000.0,
    "solver.dt": 1e-3,
    "gains.k_alpha1": [0.01, 0.01],
    "gains.k_alpha2": [0.0, 0.0],
}
THREE_JOINT = {
    "robot.preset": "three-joint",
    "control.rate": 1000.0,
    "solver.dt": 1e-3,
    "gains.k_alpha1": [0.01] * 3,
    "gains.k_alpha2": [0.0] * 3,
    "gains.lambda_alpha": [10.0] * 3,
    **{f"agents.{i}.joint_target": [0.1, -0.2, 0.3] for i in range(4)},
}


def both_loops(monkeypatch, scenario) -> tuple[Result, Result]:
    """(C loop, Python loop) runs of ``scenario``; the first really ran the C loop."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team, _, _, _ = build_fast_team(scenario)
        assert (
            teamloop.obstacle(team, Monitor(scenario.avoidance.safe_distance, team.n_dof)) is None
        )
        fast = simulate(scenario)
        with monkeypatch.context() as m:
            m.setattr(run_module, "team_loop_obstacle", lambda team, monitor: "off")
            slow = simulate(scenario)
    return fast, slow


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max())) if a.size else 0.0


def assert_same(fast: Result, slow: Result, tol: float = 1e-11) -> None:
    assert fast.status == slow.status
    assert fast.steps == slow.steps and fast.rhs_evaluations == slow.rhs_evaluations
    np.testing.assert_array_equal(fast.time, slow.time)
    for a, b in [
        (fast.q, slow.q),
        (fast.qd, slow.qd),
        (fast.rotor_thrusts, slow.rotor_thrusts),
        (fast.joint_torques, slow.joint_torques),
        (fast.euler_desired, slow.euler_desired),
        (fast.joint_targets, slow.joint_targets),
    ]:
        assert relative(a, b) <= tol
    np.testing.assert_array_equal(fast.saturated, slow.saturated)
    np.testing.assert_array_equal(fast.joint_saturated, slow.joint_saturated)
    assert [(e.kind, e.time, e.agents) for e in fast.events] == [
        (e.kind, e.time, e.agents) for e in slow.events
    ]
    a, b = fast.extra["min_step_distance"], slow.extra["min_step_distance"]
    assert (math.isinf(a) and math.isinf(b)) or a == pytest.approx(b, rel=1e-12)


def example1(overrides: dict, agents: int = 4):
    scenario = load_scenario("example1", overrides=overrides)
    if agents < 4:
        scenario = scenario.model_copy(update={"agents": scenario.agents[:agents]})
    return scenario


@needs_cc
@pytest.mark.parametrize("law", ["simplified", "full"])
def test_example1_sampled_equals_the_python_loop(monkeypatch, law: str) -> None:
    over = {**SAMPLED, "control.law": law, "duration": 0.5}
    if law == "full":  # its q̈ estimate flips Example 1 without a soft start (test_laws.py)
        over["control.consensus_soft_start"] = 10.0
    fast, slow = both_loops(monkeypatch, example1(over))
    assert fast.status == "completed" and len(fast.time) == 26
    assert_same(fast, slow, 1e-11 if law == "simplified" else 1e-9)


@needs_cc
@pytest.mark.parametrize("agents", [1, 4])
def test_three_joint_team_equals_the_python_loop(monkeypatch, agents: int) -> None:
    over = {**THREE_JOINT, "duration": 0.3, "output.sample_dt": 0.007}
    fast, slow = both_loops(monkeypatch, example1(over, agents))
    assert fast.status == "completed" and fast.q.shape[1] == agents
    # the thrusts near their limits amplify round-off: measured 1.8e-10 (4 agents)
    assert_same(fast, slow, 1e-9)


@needs_cc
def test_three_joint_full_law_equals_the_python_loop(monkeypatch) -> None:
    """The full law on three joints diverges after ~17 samples on any path (test_laws.py):
    15 periods."""
    over = {**THREE_JOINT, "control.law": "full", "duration": 0.015, "output.sample_dt": 0.004}
    fast, slow = both_loops(monkeypatch, example1(over))
    assert_same(fast, slow, 1e-9)


@needs_cc
def test_ramps_soft_start_and_no_filter_equal_the_python_loop(monkeypatch) -> None:
    """Per-period references (a ramp, the step's switch inside a stretch), a soft start,
    φ̇_d = 0 (desired_rate "zero"), samples off the period grid's multiples."""
    for extra in (
        {
            "joint_reference.shape": "ramp",
            "joint_reference.switch_time": 0.05,
            "joint_reference.ramp_duration": 0.1,
            "control.consensus_soft_start": 0.2,
        },
        {"joint_reference.switch_time": 0.0333, "control.desired_rate": "zero"},
    ):
        over = {**SAMPLED, **extra, "duration": 0.3, "output.sample_dt": 0.025}
        over.update({f"agents.{i}.joint_target": [0.2, -0.1] for i in range(4)})
        fast, slow = both_loops(monkeypatch, example1(over))
        assert_same(fast, slow)


@needs_cc
def test_swarm_equals_the_python_loop(monkeypatch) -> None:
    scenario = load_scenario("swarm", agents=12, overrides={"duration": 0.4})
    fast, slow = both_loops(monkeypatch, scenario)
    assert_same(fast, slow, 1e-12)


@needs_cc
@pytest.mark.parametrize(
    "overrides,kind",
    [
        # no avoidance, every agent to the centre: agents 0 and 1 meet there
        (
            {
                "avoidance.enabled": False,
                "duration": 20.0,
                "output.sample_dt": 0.5,
                **{f"agents.{i}.offset": [0.0, 0.0, 0.0] for i in range(4)},
            },
            "collision",
        ),
        ({"graph.weight": 40.0, "duration": 5.0, "output.sample_dt": 0.3}, "flipped"),
    ],
)
def test_events_are_found_at_the_same_sample(monkeypatch, overrides: dict, kind: str) -> None:
    fast, slow = both_loops(monkeypatch, example1({**SAMPLED, **overrides}))
    assert fast.status == kind and fast.events[0].time < overrides["duration"]
    assert_same(fast, slow, 1e-9)


def test_obstacles_name_what_the_c_loop_does_not_run() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vm = load_scenario("swarm", agents=3, overrides={"solver.backend": "casadi-vm"})
        from quadmanip.sim.fast.vm import use_vm

        with use_vm():
            team, _, _, _ = build_fast_team(vm)
        big, _, _, _ = build_fast_team(load_scenario("swarm", agents=64))
    monitor = Monitor(1.0, team.n_dof)
    assert "VM" in str(teamloop.obstacle(team, monitor))
    assert "more than 63 agents" == teamloop.obstacle(big, monitor)


@pytest.mark.parametrize("duration", [0.0, 0.3, 10.0])
def test_soft_start_values_equal_the_soft_start(duration: float) -> None:
    soft = SoftStart(duration)
    times = np.arange(0, 700) * 1e-3
    np.testing.assert_array_equal(
        teamloop.soft_start_values(soft, times), [soft(float(t)) for t in times]
    )


def test_the_kernel_coefficient_is_the_potential_s() -> None:
    """cl_pair_coef is coefficient_and_slope on CasADi's if_else: the same numbers."""
    d2s = np.concatenate([np.linspace(0.0, 80.0, 401), [4.0, 64.0, 4.0 + 1e-12]])
    sym = ca.SX.sym("d2")
    fun = ca.Function("c", [sym], [coefficient_and_slope(sym, 64.0, 4.0, ops=CASADI_OPS)[0]])
    got = np.array([float(fun(d)) for d in d2s])
    want = coefficient_and_slope(d2s, 64.0, 4.0)[0]
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=0.0)
