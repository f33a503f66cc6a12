"""The oracle's team from a validated Scenario: robots, graphs, controller, actuators, start.

The numpy transcription of the laws (tests/oracle/) implements the paper's two laws and
the potential field only; a scenario with anything else is refused in one line.
"""

from __future__ import annotations

import numpy as np

from oracle.plant import Actuators
from oracle.scheme import DistributedController
from oracle.team import Team
from quadmanip.control.avoidance import make_apf
from quadmanip.control.graph import Graph, make_graph
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.safety import reference_path_obstacle as filter_obstacle
from quadmanip.errors import QuadmanipInputError
from quadmanip.model.actuation import RotorLimits
from quadmanip.scenario.build import initial_conditions, per_joint, robot_spec, team_parameters
from quadmanip.scenario.schema import GraphConfig, Scenario
from quadmanip.sim.setup import (
    PRESETS,
    SampledRateWarning,
    loop_rate,
    robot_for,
    warn_if_rate_too_slow,
)

__all__ = [
    "PRESETS",
    "SampledRateWarning",
    "build_team",
    "check_control_rate",
    "fastest_loop_rate",
    "graph_from",
    "initial_conditions",
    "loop_rate",
    "per_joint",
    "robot_for",
    "robot_spec",
    "team_parameters",
    "warn_if_rate_too_slow",
]


#: The control laws the numpy oracle implements (tests/oracle/scheme.py).
REFERENCE_LAWS = ("simplified", "full")


def reference_path_obstacle(law: str) -> str | None:
    """Why the numpy oracle cannot run control law ``law`` (None: it can)."""
    if law not in REFERENCE_LAWS:
        return (
            f"control.law = '{law}' (the reference path implements only "
            f"{' and '.join(repr(name) for name in REFERENCE_LAWS)})"
        )
    return None


def graph_from(cfg: GraphConfig, positions: np.ndarray) -> Graph:
    return make_graph(
        cfg.topology,
        positions.shape[0],
        cfg.weight,
        adjacency=cfg.adjacency,
        positions=positions,
        k=cfg.k,
        options=cfg.options,
    )


def build_team(scenario: Scenario) -> tuple[Team, np.ndarray, np.ndarray, Graph]:
    """The team, its initial state (n, width), the offsets δ and the position graph A."""
    reason = reference_path_obstacle(scenario.control.law) or (
        filter_obstacle(scenario.avoidance.kind) if scenario.avoidance.enabled else None
    )
    if reason is not None:  # a part only the fast path implements, where that cannot run
        raise QuadmanipInputError(
            f"solver.backend: the reference path cannot run this scenario: {reason}"
        )
    spec = robot_spec(scenario)
    robot = robot_for(spec)
    p = spec.n_joints
    q0, qd0 = initial_conditions(scenario, p)
    positions = q0[:, 0:3]
    graph_a = graph_from(scenario.graph, positions)
    graph_b = graph_from(scenario.velocity_graph_or_default, positions)
    offsets, targets, gains = team_parameters(scenario, p)
    av = scenario.avoidance
    avoidance = make_apf(av.detection_radius, av.safe_distance) if av.enabled else None
    jr = scenario.joint_reference
    ctl = scenario.control
    controller = DistributedController(
        gains=gains,
        position_laplacian=np.asarray(graph_a.laplacian),
        velocity_laplacian=np.asarray(graph_b.laplacian),
        arm_adjacency=(np.asarray(graph_a.adjacency) > 0).astype(float),
        offsets=offsets,
        avoidance=avoidance,
        joint_reference=JointReference(
            initial=q0[:, 6:].copy(),
            target=targets,
            switch_time=jr.switch_time,
            shape=jr.shape,
            ramp_duration=jr.ramp_duration,
        ),
        soft_start=SoftStart(ctl.consensus_soft_start),
        law=ctl.law,
        attitude_feedforward=ctl.attitude_feedforward,
    )
    actuators = Actuators(
        robot,
        RotorLimits(spec.quadrotor.thrust_min, spec.quadrotor.thrust_max),
        scenario.robot.joint_torque_limit,
    )
    continuous = ctl.rate is None
    team = Team(
        robot=robot,
        controller=controller,
        actuators=actuators,
        n=len(scenario.agents),
        filtered_rate=continuous and ctl.desired_rate == "filtered",
        estimate_acc=continuous and ctl.law == "full",
        tau=ctl.filter_time_constant,
    )
    x0 = team.initial_state(q0, qd0)
    if scenario.faults.any_active:  # faults in flight (issue 6); none: the nominal loop
        from oracle.faults import attach_faults

        attach_faults(team, scenario, graph_a, graph_b)
    return team, x0, offsets, graph_a


def fastest_loop_rate(team: Team) -> float:
    """:func:`loop_rate` of a team's robot and gains."""
    return loop_rate(team.robot.mass_matrix(np.zeros(team.n_dof)), team.controller.gains)


def check_control_rate(team: Team, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for the gains."""
    warn_if_rate_too_slow(fastest_loop_rate(team), rate)
