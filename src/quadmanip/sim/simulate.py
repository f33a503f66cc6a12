"""`simulate(scenario) -> Result`: one closed-loop run of n aerial manipulators."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from quadmanip.registry import load_plugin
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.build import build_team, check_control_rate
from quadmanip.sim.integrate import Progress, run_continuous, run_sampled
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.result import Result


def simulate(scenario: Scenario, progress: Progress | None = None, sink: Any = None) -> Result:
    """Run ``scenario`` in closed loop and return its log; events stop it cleanly.

    ``progress`` is called with the simulated time after each step (for a progress bar).
    ``solver.backend`` picks the compiled fast path (:mod:`quadmanip.sim.fast`) or this
    reference path; "auto" takes the fast one wherever it supports the scenario.
    ``sink`` (a :class:`quadmanip.io.stream.TrajectoryStream`) receives the logged samples
    chunk by chunk on the fast path, so a long run's memory stays bounded; the reference
    path keeps its log in memory and leaves the sink unused.
    """
    from quadmanip.sim.fast import try_simulate_fast

    for path in scenario.plugins:  # a scenario loaded elsewhere (a pickle): its parts' files
        load_plugin(path)
    fast = try_simulate_fast(scenario, progress, sink=sink)
    if fast is not None:
        return fast
    start = time.perf_counter()
    team, x0, offsets, graph_a = build_team(scenario)
    monitor = Monitor(scenario.avoidance.safe_distance, team.n_dof)
    if team.faults is not None:
        monitor = team.faults.monitor(monitor)  # a fallen agent may tumble: no flip check
    ctl, solver = scenario.control, scenario.solver
    if ctl.rate is None:
        log = run_continuous(
            team,
            x0,
            scenario.duration,
            scenario.output.sample_dt,
            monitor,
            method=solver.method,
            rtol=solver.rtol,
            atol=solver.atol,
            max_step=solver.max_step,
            fixed_dt=solver.dt,
            progress=progress,
        )
    else:
        check_control_rate(team, ctl.rate)
        log = run_sampled(
            team,
            x0,
            scenario.duration,
            ctl.rate,
            scenario.output.sample_dt,
            monitor,
            plant_dt=solver.dt,
            use_desired_rate=ctl.desired_rate == "filtered",
            progress=progress,
        )
    k = team.n_dof
    states = np.array(log.state)
    result = Result(
        time=np.array(log.time),
        q=states[:, :, :k],
        qd=states[:, :, k : 2 * k],
        euler_desired=np.array(log.euler_desired),
        rotor_thrusts=np.array(log.rotor_thrusts),
        joint_torques=np.array(log.joint_torques),
        joint_targets=np.array(log.joint_targets),
        saturated=np.array(log.saturated),
        status=log.status,
        events=log.events,
        wall_time=time.perf_counter() - start,
        steps=log.steps,
        rhs_evaluations=log.rhs_evaluations,
        scenario=scenario,
        offsets=offsets,
        position_adjacency=np.asarray(graph_a.adjacency),
        detection_radius=scenario.avoidance.detection_radius,
        safe_distance=scenario.avoidance.safe_distance,
        extra={"min_step_distance": log.min_step_distance},
        joint_saturated=np.array(log.joint_saturated, dtype=bool),
    )
    result.extra["backend"] = "reference"
    if team.faults is not None:
        result.extra["faults"] = team.faults.report(result)
    return result
