"""``simulate`` on the fast path: build the FastTeam, run the loop, assemble the Result."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from quadmanip.control.laws import make_law
from quadmanip.sim.fast.build import build_fast_team, check_control_rate_fast
from quadmanip.sim.fast.record import AUTO_STREAM_BYTES as AUTO_STREAM_BYTES  # re-exported
from quadmanip.sim.fast.record import PairStats, Recorder, sample_bytes
from quadmanip.sim.fast.run import run_continuous_fast, run_sampled_fast, sampled_log_count
from quadmanip.sim.layout import layout_of
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.result import Result
from quadmanip.sim.spec import RunSpec
from quadmanip.sim.stepping import Progress, sample_times

#: Up to this many agents the Result carries the dense adjacency (as the reference path);
#: above, a scipy.sparse matrix (n × n dense would be 800 MB at n = 10,000).
DENSE_ADJACENCY_MAX = 2000


def log_capacity(duration: float, rate: float | None, sample_dt: float) -> int:
    """How many samples the run logs (its logging grid), before any early stop."""
    if rate is None:
        return len(sample_times(duration, sample_dt)) + 1
    return sampled_log_count(duration, rate, sample_dt)


def estimated_log_bytes(
    n_agents: int,
    duration: float,
    rate: float | None,
    sample_dt: float,
    law: str,
    n_dof: int = 8,
    n_joints: int = 2,
) -> int:
    """What the logged samples would take in memory (for output.stream = "auto")."""
    width = 2 * n_dof
    if rate is None:  # the φ_d filter and the law's memory are logged too
        width += 3 + make_law(law).memory_size(n_dof)
    return log_capacity(duration, rate, sample_dt) * sample_bytes(n_agents, width, n_joints)


def simulate_fast(
    run: RunSpec, progress: Progress | None = None, sink: Any = None, plant: Any = None
) -> Result:
    """As :func:`quadmanip.sim.simulate.simulate_run`, on compiled kernels (the same Result).

    ``plant``: a :class:`~quadmanip.sim.interface.Plant` for the sampled loop (None: the
    team's compiled one; a continuous run takes none).

    ``sink`` (e.g. :class:`quadmanip.io.stream.TrajectoryStream`) receives the logged
    samples chunk by chunk; the Result's series are then read back lazily from it.
    """
    start = time.perf_counter()
    team, x0, offsets, adjacency = build_fast_team(run)
    monitor = Monitor(run.safe_distance, team.n_dof)
    if team.faults is not None:
        monitor = team.faults.monitor(monitor)  # a fallen agent may tumble: no flip check
    solver = run.solver
    build_time = time.perf_counter() - start
    n = team.n
    position_adjacency = adjacency.toarray() if n <= DENSE_ADJACENCY_MAX else adjacency
    base = Result(
        time=np.zeros(0),
        q=np.zeros((0, n, team.n_dof)),
        qd=np.zeros((0, n, team.n_dof)),
        euler_desired=np.zeros((0, n, 3)),
        rotor_thrusts=np.zeros((0, n, team.spec.quadrotor.n_rotors)),
        joint_torques=np.zeros((0, n, team.p)),
        joint_targets=np.zeros((0, n, team.p)),
        saturated=np.zeros((0, n, team.spec.quadrotor.n_rotors), dtype=bool),
        status="running",
        events=[],
        wall_time=0.0,
        steps=0,
        rhs_evaluations=0,
        scenario=run.source,
        offsets=offsets,
        position_adjacency=position_adjacency,
        detection_radius=run.detection_radius,
        safe_distance=run.safe_distance,
    )

    def chunk_result(series: dict[str, np.ndarray], stats: PairStats) -> Result:
        q, qd = layout_of(team.n_dof).split(series["state"])
        return dataclasses.replace(
            base,
            time=series["time"],
            q=q,
            qd=qd,
            euler_desired=series["euler_desired"],
            rotor_thrusts=series["rotor_thrusts"],
            joint_torques=series["joint_torques"],
            joint_targets=series["joint_targets"],
            saturated=series["saturated"],
            joint_saturated=series["joint_saturated"],
            extra={"pair_stats": stats},
        )

    rec = Recorder(
        log_capacity(run.duration, run.rate, run.sample_dt),
        n,
        team.width,
        team.n_dof,
        team.p,
        run.safe_distance,
        sink=sink,
        chunk_result=chunk_result,
        rotors=team.spec.quadrotor.n_rotors,
    )
    if run.rate is None:
        if plant is not None:
            raise ValueError("a plant of its own needs a sampled run (a control rate)")
        run_continuous_fast(
            team,
            x0,
            run.duration,
            run.sample_dt,
            monitor,
            rec,
            method=solver.method,
            rtol=solver.rtol,
            atol=solver.atol,
            max_step=solver.max_step,
            fixed_dt=solver.dt,
            progress=progress,
        )
    else:
        check_control_rate_fast(team, run.rate)
        run_sampled_fast(
            team,
            x0,
            run.duration,
            run.rate,
            run.sample_dt,
            monitor,
            rec,
            plant_dt=solver.dt,
            use_desired_rate=run.filtered_rate,
            progress=progress,
            plant=plant,
        )
    series = rec.series()
    extra: dict[str, Any] = {
        "min_step_distance": _min_step_distance(rec),
        # C kernels (sim/fast/native.py) or CasADi's VM (sim/fast/vm.py); summary.json says
        "backend": "casadi-vm" if team.vm else "compiled",
        "jacobian_evaluations": rec.jacobian_evaluations,
        "build_time": build_time,
        # "native" (the compiled RK4), or the plant's own ``engine`` name ("mujoco")
        "plant": "native" if plant is None else str(getattr(plant, "engine", type(plant).__name__)),
        "pair_stats": rec.pair_stats,
    }
    if team.agent_filter is not None:  # a per-agent safety filter's counters (cbf)
        extra["safety_filter"] = team.safety_report()
    if sink is not None:
        extra["stream"] = sink
    result = dataclasses.replace(
        base,
        time=series["time"],
        q=series["q"],
        qd=series["qd"],
        euler_desired=series["euler_desired"],
        rotor_thrusts=series["rotor_thrusts"],
        joint_torques=series["joint_torques"],
        joint_targets=series["joint_targets"],
        saturated=series["saturated"],
        status=rec.status,
        events=rec.events,
        wall_time=time.perf_counter() - start,
        steps=rec.steps,
        rhs_evaluations=rec.rhs_evaluations,
        extra=extra,
        joint_saturated=series["joint_saturated"],
    )
    if team.faults is not None:
        extra["faults"] = team.faults.report(result)
    return result


def _min_step_distance(rec: Recorder) -> float:
    """Closest approach over the steps, or over the logged samples if no pair came near."""
    if math.isfinite(rec.min_step_distance):
        return rec.min_step_distance
    logged = rec.pair_stats.min_distance[: rec.count]
    finite = logged[np.isfinite(logged)]
    return float(finite.min()) if finite.size else math.inf
