"""From a run's plain parts (:class:`~quadmanip.sim.spec.RunSpec`) to a FastTeam (sparse
graphs, no n × n arrays); the Scenario is read in :mod:`quadmanip.scenario.build`."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from quadmanip.sim.fast.faults import FastFaults
from quadmanip.sim.fast.team import FastTeam
from quadmanip.sim.fast.tracking import TrackingStage
from quadmanip.sim.setup import loop_rate, warn_if_rate_too_slow
from quadmanip.sim.spec import RunSpec


def build_fast_team(run: RunSpec) -> tuple[FastTeam, np.ndarray, np.ndarray, sp.csr_matrix]:
    """The fast team, its initial state (n, width), the offsets δ and the graph A (sparse)."""
    continuous = run.rate is None
    av = run.safety_filter is not None
    team = FastTeam(
        spec=run.spec,
        n=run.n,
        mode="continuous" if continuous else "sampled",
        gains=run.gains,
        adjacency_a=run.adjacency_a,
        adjacency_b=run.adjacency_b,
        offsets=run.offsets,
        avoidance=(run.detection_radius, run.safe_distance) if av else None,
        safe_distance=run.safe_distance,
        joint_reference=run.joint_reference,
        soft_start=run.soft_start,
        thrust_limits=run.thrust_limits,
        torque_limit=run.torque_limit,
        filtered_rate=continuous and run.filtered_rate,
        tau=run.tau,
        attitude_feedforward=run.attitude_feedforward,
        kernel="nominal" if run.faults is None else run.faults.kernel,
        law=run.law,
        period=None if run.rate is None else 1.0 / run.rate,
        law_parameters=run.law_parameters,
    )
    if av:  # the safety filter by name (control.safety): the potential by default
        team.use_filter(run.safety_filter)
    # The initial state is the nominal loop's (as the reference path's, built before its
    # fault model); the faults act from the run's start on.
    q0, qd0 = run.q0, run.qd0
    x0 = team.initial_state(q0, qd0) if continuous else np.concatenate([q0, qd0], axis=1)
    if run.tracking is not None:  # a leader and/or a moving shape (issue 14)
        delay = float(run.faults.config.message_delay) if run.faults is not None else 0.0
        mass = float(team.mass_matrix(np.zeros(team.n_dof))[0, 0])  # M₁₁ = m I
        team.tracking = TrackingStage(run.tracking, team, mass, run.gains.k_p, delay)
    if run.faults is not None:
        team.attach_faults(FastFaults(run.faults, team, run.rate, run.detection_radius))
    return team, x0, run.offsets, run.adjacency_a


def fastest_loop_rate_fast(team: FastTeam) -> float:
    """The fastest closed-loop rate of a FastTeam's gains (sim.setup.loop_rate, M at hover)."""
    return loop_rate(team.mass_matrix(np.zeros(team.n_dof)), team.gains)


def check_control_rate_fast(team: FastTeam, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for the gains."""
    warn_if_rate_too_slow(fastest_loop_rate_fast(team), rate)
