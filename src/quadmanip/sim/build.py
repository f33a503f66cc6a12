"""From a validated Scenario to a Team: robots, graphs, controller, actuators, initial state."""

from __future__ import annotations

import dataclasses
import warnings
from functools import lru_cache

import numpy as np

from quadmanip.control.avoidance import make_apf
from quadmanip.control.graph import Graph, make_graph
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.scheme import DistributedController, Gains
from quadmanip.errors import PhysicalConsistencyWarning
from quadmanip.model import AerialManipulator, AerialManipulatorSpec, presets
from quadmanip.model.actuation import RotorLimits
from quadmanip.scenario.schema import GraphConfig, Scenario
from quadmanip.sim.plant import Actuators
from quadmanip.sim.team import Team

PRESETS = {
    "paper": presets.paper_spec,
    "physical": presets.physical_spec,
    "three-joint": presets.three_joint_spec,
}


class SampledRateWarning(UserWarning):
    """A control rate too slow for the gains: the sampled loop will be inaccurate or unstable."""


def robot_spec(scenario: Scenario) -> AerialManipulatorSpec:
    """The spec every agent flies, with the scenario's rotor limits applied."""
    cfg = scenario.robot
    with warnings.catch_warnings():  # the scenario's validation has warned already
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        if cfg.preset == "paper":
            spec = presets.paper_spec(component=cfg.component, strict=cfg.strict)
        else:
            spec = PRESETS[cfg.preset](component=cfg.component)
        quad = spec.quadrotor
        if cfg.thrust_min is not None or cfg.thrust_max is not None:
            quad = dataclasses.replace(
                quad,
                thrust_min=cfg.thrust_min if cfg.thrust_min is not None else quad.thrust_min,
                thrust_max=cfg.thrust_max if cfg.thrust_max is not None else quad.thrust_max,
            )
            spec = dataclasses.replace(spec, quadrotor=quad)
    return spec


@lru_cache(maxsize=16)
def robot_for(spec: AerialManipulatorSpec) -> AerialManipulator:
    """One AerialManipulator per spec per process (building one compiles its dynamics)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return AerialManipulator(spec)


def graph_from(cfg: GraphConfig, positions: np.ndarray) -> Graph:
    return make_graph(
        cfg.topology,
        positions.shape[0],
        cfg.weight,
        adjacency=cfg.adjacency,
        positions=positions,
        k=cfg.k,
    )


def initial_conditions(scenario: Scenario, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(q0, q̇0), each (n, 6 + p)."""
    q0, qd0 = [], []
    for agent in scenario.agents:
        joints = agent.joints if agent.joints is not None else [0.0] * n_joints
        q0.append([*agent.position, *agent.euler, *joints])
        qd0.append([*agent.velocity, 0.0, 0.0, 0.0, *([0.0] * n_joints)])
    return np.array(q0, dtype=float), np.array(qd0, dtype=float)


def per_joint(values: list[float], n_joints: int, default: float) -> np.ndarray:
    if len(values) == n_joints:
        return np.array(values, dtype=float)
    return np.full(n_joints, default)


def team_parameters(scenario: Scenario, n_joints: int) -> tuple[np.ndarray, np.ndarray, Gains]:
    """Offsets δ (n, 3), final joint targets α_d (n, p) and the gains, as arrays."""
    p = n_joints
    offsets = np.array([a.offset for a in scenario.agents], dtype=float)
    targets = np.array(
        [a.joint_target if a.joint_target is not None else [0.0] * p for a in scenario.agents],
        dtype=float,
    ).reshape(len(scenario.agents), p)
    g = scenario.gains
    gains = Gains(
        k_p=np.array(g.k_p),
        k_phi=np.array(g.k_phi),
        lambda_phi=np.array(g.lambda_phi),
        k_alpha1=per_joint(g.k_alpha1, p, 5.0),
        k_alpha2=per_joint(g.k_alpha2, p, 2.0),
        lambda_alpha=per_joint(g.lambda_alpha, p, 10.0),
    )
    return offsets, targets, gains


def build_team(scenario: Scenario) -> tuple[Team, np.ndarray, np.ndarray, Graph]:
    """The team, its initial state (n, width), the offsets δ and the position graph A."""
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
        from quadmanip.sim.faults import attach_faults

        attach_faults(team, scenario, graph_a, graph_b)
    return team, x0, offsets, graph_a


def loop_rate(mass: np.ndarray, gains: Gains) -> float:
    """The largest closed-loop rate (1/s) of the attitude and arm loops, M at hover.

    From the sliding dynamics M ṡ = −K s (Theorems 4.3-4.4) and the reference Λ: a
    zero-order hold at period T is unstable once T·rate > 2 and inaccurate well before.
    """
    rates = [float(np.max(gains.lambda_phi))]
    att = np.linalg.eigvals(np.linalg.solve(mass[3:6, 3:6], np.diag(gains.k_phi)))
    rates.append(float(np.max(att.real)))
    if mass.shape[0] > 6:
        arm = np.linalg.eigvals(np.linalg.solve(mass[6:, 6:], np.diag(gains.k_alpha1)))
        rates += [float(np.max(arm.real)), float(np.max(gains.lambda_alpha))]
    return max(rates)


def fastest_loop_rate(team: Team) -> float:
    """:func:`loop_rate` of a team's robot and gains."""
    return loop_rate(team.robot.mass_matrix(np.zeros(team.n_dof)), team.controller.gains)


def warn_if_rate_too_slow(fastest: float, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for a loop at ``fastest``."""
    if fastest / rate > 0.5:
        warnings.warn(
            f"control.rate = {rate:g} Hz is too slow for these gains: the fastest loop runs at "
            f"{fastest:.4g} 1/s, so T*rate = {fastest / rate:.3g} (a zero-order hold is "
            f"unstable above 2); use at least {4 * fastest:.4g} Hz or softer gains",
            SampledRateWarning,
            stacklevel=4,
        )


def check_control_rate(team: Team, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for the gains."""
    warn_if_rate_too_slow(fastest_loop_rate(team), rate)
