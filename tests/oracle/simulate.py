"""``simulate_reference(scenario) -> Result``: the scenario on the numpy oracle."""

from __future__ import annotations

import time

import numpy as np

from oracle.build import build_team, check_control_rate
from oracle.integrate import Progress, run_continuous, run_sampled
from quadmanip.registry import load_plugin
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.result import Result


def simulate_reference(scenario: Scenario, progress: Progress | None = None) -> Result:
    """Run ``scenario`` on the numpy oracle (``solver.backend`` is ignored): the same
    Result as :func:`quadmanip.simulate`, ``extra["backend"] = "reference"``."""
    for path in scenario.plugins:
        load_plugin(path)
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
