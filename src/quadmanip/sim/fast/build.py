"""From a Scenario to a FastTeam (sparse graphs, no n × n arrays), and whether it applies."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from quadmanip.backends import fast_path_obstacle
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.safety import make_filter
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.fast.faults import FastFaults
from quadmanip.sim.fast.graphs import sparse_adjacency
from quadmanip.sim.fast.team import FastTeam
from quadmanip.sim.faults.failures import actuator_limits, check_edge_losses
from quadmanip.sim.setup import (
    initial_conditions,
    loop_rate,
    robot_spec,
    team_parameters,
    warn_if_rate_too_slow,
)


def unsupported(scenario: Scenario) -> str | None:
    """Why the fast path cannot run ``scenario`` (None: it can).

    The loader asks the same (:func:`quadmanip.scenario.runnable.check_backend`), so
    ``quadmanip check`` refuses ``solver.backend = "fast"`` wherever ``run`` would: both
    call :func:`quadmanip.backends.fast_path_obstacle`. Every registered law runs here, and
    faults are stages of the fast path (quadmanip.sim.fast.faults): none is refused.
    """
    return fast_path_obstacle(scenario.control.law)


def build_fast_team(scenario: Scenario) -> tuple[FastTeam, np.ndarray, np.ndarray, sp.csr_matrix]:
    """The fast team, its initial state (n, width), the offsets δ and the graph A (sparse)."""
    spec = robot_spec(scenario)
    p = spec.n_joints
    q0, qd0 = initial_conditions(scenario, p)
    positions = q0[:, 0:3]
    adj_a = sparse_adjacency(scenario.graph, positions)
    adj_b = sparse_adjacency(scenario.velocity_graph_or_default, positions)
    offsets, targets, gains = team_parameters(scenario, p)
    av = scenario.avoidance
    ctl = scenario.control
    jr = scenario.joint_reference
    continuous = ctl.rate is None
    faults = scenario.faults
    thrust_limits = (spec.quadrotor.thrust_min, spec.quadrotor.thrust_max)
    torque_limit = scenario.robot.joint_torque_limit
    kernel = "nominal"
    if faults.any_active:
        check_edge_losses(
            faults,
            lambda i, j: bool(adj_a[i, j] > 0.0),
            lambda i, j: bool(adj_b[i, j] > 0.0),
            lambda: _edges(adj_a),
        )
        if faults.actuators.active:
            *limits, torque_limit = actuator_limits(faults, *thrust_limits, torque_limit)
            thrust_limits = (limits[0], limits[1])
        if faults.noise_active:
            kernel = "faulty-sensed"
        elif faults.disturbance_active or any(f.mode == "fall" for f in faults.agent_failure):
            kernel = "faulty"
    team = FastTeam(
        spec=spec,
        n=len(scenario.agents),
        mode="continuous" if continuous else "sampled",
        gains=gains,
        adjacency_a=adj_a,
        adjacency_b=adj_b,
        offsets=offsets,
        avoidance=(av.detection_radius, av.safe_distance) if av.enabled else None,
        safe_distance=av.safe_distance,
        joint_reference=JointReference(
            initial=q0[:, 6:].copy(),
            target=targets,
            switch_time=jr.switch_time,
            shape=jr.shape,
            ramp_duration=jr.ramp_duration,
        ),
        soft_start=SoftStart(ctl.consensus_soft_start),
        thrust_limits=thrust_limits,
        torque_limit=torque_limit,
        filtered_rate=continuous and ctl.desired_rate == "filtered",
        tau=ctl.filter_time_constant,
        attitude_feedforward=ctl.attitude_feedforward,
        kernel=kernel,
        law=ctl.law,
        period=None if ctl.rate is None else 1.0 / ctl.rate,
    )
    if av.enabled:  # the safety filter by name (control.safety): the potential by default
        team.use_filter(make_filter(av.kind, av.detection_radius, av.safe_distance, av.options))
    # The initial state is the nominal loop's (as the reference path's, built before its
    # fault model); the faults act from the run's start on.
    x0 = team.initial_state(q0, qd0) if continuous else np.concatenate([q0, qd0], axis=1)
    if faults.any_active:
        team.attach_faults(FastFaults(scenario, team))
    return team, x0, offsets, adj_a


def _edges(adjacency: sp.csr_matrix) -> list[tuple[int, int]]:
    """The undirected edges (i < j) of a sparse adjacency, as Graph.edges lists them."""
    coo = sp.triu(adjacency, k=1).tocoo()
    return sorted(zip(coo.row.tolist(), coo.col.tolist(), strict=True))


def fastest_loop_rate_fast(team: FastTeam) -> float:
    """The fastest closed-loop rate of a FastTeam's gains (sim.setup.loop_rate, M at hover)."""
    return loop_rate(team.mass_matrix(np.zeros(team.n_dof)), team.gains)


def check_control_rate_fast(team: FastTeam, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for the gains."""
    warn_if_rate_too_slow(fastest_loop_rate_fast(team), rate)
