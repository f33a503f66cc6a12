"""From a Scenario to the simulator's plain parts: the one place that reads a Scenario.

:func:`run_spec` translates a validated Scenario into a :class:`~quadmanip.sim.spec.RunSpec`
(robot spec, gains, graphs, offsets, references, limits, the fault stages' settings, the
solver and the log's rate) and :func:`simulate` runs it (``quadmanip.simulate``).
:func:`controller_for` builds the :class:`~quadmanip.sim.controller.TeamController` that
``simulate()`` runs for a sampled scenario, :func:`plant_for` the built-in compiled plant
with the scenario's sub-step, and :func:`initial_state_for` the agents' start as a
:class:`~quadmanip.sim.interface.TeamState`. The simulator's parts take plain values.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.backends import fast_path_obstacle, resolve_backend
from quadmanip.control.data import Gains
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.safety import make_filter
from quadmanip.errors import PhysicalConsistencyWarning, QuadmanipInputError
from quadmanip.model import AerialManipulatorSpec, presets
from quadmanip.model.mjcf import TeamMJCF
from quadmanip.registry import load_plugin
from quadmanip.scenario.build_transport import tracking_settings
from quadmanip.scenario.law_options import law_parameter_values
from quadmanip.scenario.robot_file import robot_from_config
from quadmanip.scenario.runnable import fault_thrust_limits
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.controller import CompiledPlant, TeamController
from quadmanip.sim.fast.graphs import sparse_adjacency
from quadmanip.sim.faults.failures import check_edge_losses
from quadmanip.sim.interface import Plant, TeamState
from quadmanip.sim.result import Result
from quadmanip.sim.setup import PRESETS
from quadmanip.sim.spec import FaultSettings, FaultTable, RunSpec, SolverSettings
from quadmanip.sim.stepping import Progress

__all__ = [
    "actuator_limits",
    "build_fast_team",
    "controller_for",
    "fault_seed",
    "initial_conditions",
    "initial_state_for",
    "mujoco_plant_for",
    "per_joint",
    "plant_for",
    "robot_spec",
    "run_spec",
    "scenario_mjcf",
    "simulate",
    "team_parameters",
    "wants_stream",
]


def robot_spec(scenario: Any) -> AerialManipulatorSpec:
    """The spec every agent flies, with the scenario's rotor limits applied."""
    cfg = scenario.robot
    with warnings.catch_warnings():  # the scenario's validation has warned already
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        if cfg.urdf is not None:  # issue 15: a robot from URDF
            spec = robot_from_config(cfg, None, cfg.strict)
        elif cfg.preset == "paper":
            spec = presets.paper_spec(component=cfg.component, strict=cfg.strict)
        else:
            spec = PRESETS[cfg.preset](component=cfg.component)
        if cfg.rotors is not None and cfg.urdf is None:
            spec = robot_from_config(cfg, spec, cfg.strict)
        quad = spec.quadrotor
        if cfg.thrust_min is not None or cfg.thrust_max is not None:
            quad = dataclasses.replace(
                quad,
                thrust_min=cfg.thrust_min if cfg.thrust_min is not None else quad.thrust_min,
                thrust_max=cfg.thrust_max if cfg.thrust_max is not None else quad.thrust_max,
            )
            spec = dataclasses.replace(spec, quadrotor=quad)
    return spec


def initial_conditions(scenario: Any, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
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


def team_parameters(scenario: Any, n_joints: int) -> tuple[np.ndarray, np.ndarray, Gains]:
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


def fault_seed(cfg: Any, scenario: Any) -> int:
    """The fault stages' seed: ``faults.seed``, by default the scenario's."""
    return int(cfg.seed if cfg.seed is not None else scenario.seed)


def actuator_limits(
    cfg: Any, low: float | None, high: float | None, torque: float | None
) -> tuple[float | None, float | None, float | None]:
    """(thrust_min, thrust_max, joint torque limit) with ``faults.actuators`` applied over
    the robot's; thrust_min above thrust_max is an input error (the loader's own check)."""
    act = cfg.actuators
    low, high = fault_thrust_limits(act, low, high)
    limit = act.joint_torque_limit if act.joint_torque_limit is not None else torque
    return low, high, limit


def _edges(adjacency: sp.csr_matrix) -> list[tuple[int, int]]:
    """The undirected edges (i < j) of a sparse adjacency, as Graph.edges lists them."""
    coo = sp.triu(adjacency, k=1).tocoo()
    return sorted(zip(coo.row.tolist(), coo.col.tolist(), strict=True))


def run_spec(scenario: Scenario) -> RunSpec:
    """The run's plain parts (:class:`~quadmanip.sim.spec.RunSpec`) from ``scenario``.

    Refused (:class:`~quadmanip.errors.QuadmanipInputError`): an edge loss that is no edge
    of its graph, actuator limits with thrust_min above thrust_max.
    """
    spec = robot_spec(scenario)
    p = spec.n_joints
    q0, qd0 = initial_conditions(scenario, p)
    positions = q0[:, 0:3]
    adj_a = sparse_adjacency(scenario.graph, positions)
    adj_b = sparse_adjacency(scenario.velocity_graph_or_default, positions)
    offsets, targets, gains = team_parameters(scenario, p)
    av, ctl, jr, faults, solver = (
        scenario.avoidance,
        scenario.control,
        scenario.joint_reference,
        scenario.faults,
        scenario.solver,
    )
    thrust_limits = (spec.quadrotor.thrust_min, spec.quadrotor.thrust_max)
    torque_limit = scenario.robot.joint_torque_limit
    fault_settings = None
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
        kernel = "nominal"
        if faults.noise_active:
            kernel = "faulty-sensed"
        elif faults.disturbance_active or any(f.mode == "fall" for f in faults.agent_failure):
            kernel = "faulty"
        table = FaultTable.of(faults)  # plain data: sim holds no pydantic object
        fault_settings = FaultSettings(table, fault_seed(faults, scenario), kernel)
    return RunSpec(
        spec=spec,
        q0=q0,
        qd0=qd0,
        adjacency_a=adj_a,
        adjacency_b=adj_b,
        offsets=offsets,
        gains=gains,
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
        # the safety filter by name (control.safety): the potential by default
        safety_filter=(
            make_filter(av.kind, av.detection_radius, av.safe_distance, av.options, offsets)
            if av.enabled
            else None
        ),
        detection_radius=av.detection_radius,
        safe_distance=av.safe_distance,
        rate=ctl.rate,
        filtered_rate=ctl.desired_rate == "filtered",
        tau=ctl.filter_time_constant,
        attitude_feedforward=ctl.attitude_feedforward,
        law=ctl.law,
        duration=scenario.duration,
        sample_dt=scenario.output.sample_dt,
        solver=SolverSettings(
            method=solver.method,
            rtol=solver.rtol,
            atol=solver.atol,
            max_step=solver.max_step,
            dt=solver.dt,
            backend=solver.backend,
        ),
        faults=fault_settings,
        tracking=tracking_settings(scenario, offsets, adj_a),
        law_parameters=law_parameter_values(ctl.law, dict(ctl.law_parameters), int(spec.n_joints)),
        source=scenario,
    )


def build_fast_team(scenario: Scenario) -> tuple[Any, np.ndarray, np.ndarray, sp.csr_matrix]:
    """:func:`quadmanip.sim.fast.build.build_fast_team` of the scenario's parts: the
    FastTeam, its initial state, the offsets δ and the graph A (sparse)."""
    from quadmanip.sim.fast.build import build_fast_team as build

    return build(run_spec(scenario))


def simulate(scenario: Scenario, progress: Progress | None = None, sink: Any = None) -> Result:
    """Run ``scenario`` in closed loop and return its log; events stop it cleanly.

    ``progress`` is called with the simulated time after each step (for a progress bar).
    ``solver.backend`` picks how the kernels run (:mod:`quadmanip.backends`): "compiled"
    (C, :mod:`quadmanip.sim.fast.native`), "casadi-vm" (CasADi's virtual machine,
    :mod:`quadmanip.sim.fast.vm`) or "auto" (compiled where a C compiler is found); the
    loops are the same (:mod:`quadmanip.sim.fast.run`). ``sink`` (a
    :class:`quadmanip.io.stream.TrajectoryStream`) receives the logged samples chunk by
    chunk, so a long run's memory stays bounded.
    """
    from quadmanip.sim.simulate import simulate_run

    for path in scenario.plugins:  # a scenario loaded elsewhere (a pickle): its parts' files
        load_plugin(path)
    backend = scenario.solver.backend
    reason = fast_path_obstacle(scenario.control.law, backend)
    if reason is not None:  # the words of the loader's check (scenario.runnable)
        if not reason.startswith(f"'{backend}'"):
            reason = f"'{backend}' cannot run this scenario: {reason}"
        raise QuadmanipInputError(f"solver.backend: {reason}")
    run = run_spec(scenario)
    plant = mujoco_plant_for(scenario, run.q0) if scenario.plant.mujoco else None
    return simulate_run(run, progress, sink=sink, plant=plant)


def scenario_mjcf(scenario: Scenario) -> TeamMJCF:
    """The scenario's team as MJCF (``quadmanip export-mjcf``): at the agents' start, with
    ``solver.dt`` as MuJoCo's step and ``[plant] contacts``."""
    from quadmanip.model.mjcf import team_mjcf

    spec = robot_spec(scenario)
    q0, qd0 = initial_conditions(scenario, spec.n_joints)
    return team_mjcf(
        spec, q0, qd0, scenario.solver.dt, contacts=scenario.plant.contacts, name=scenario.name
    )


def mujoco_plant_for(scenario: Scenario, q0: np.ndarray | None = None) -> Any:
    """The scenario's team in MuJoCo (``[plant] engine = "mujoco"``, docs/mujoco.md): a
    :class:`~quadmanip.sim.mujoco_plant.MujocoPlant` at ``solver.dt``, its bodies at q0
    (default the agents' start)."""
    from quadmanip.sim.mujoco_plant import MujocoPlant

    spec = robot_spec(scenario)
    if q0 is None:
        q0 = initial_conditions(scenario, spec.n_joints)[0]
    return MujocoPlant(spec, len(q0), scenario.solver.dt, q0=q0, contacts=scenario.plant.contacts)


def log_capacity(scenario: Any) -> int:
    """How many samples the run logs (its logging grid), before any early stop."""
    from quadmanip.sim.fast.simulate import log_capacity as capacity

    return capacity(scenario.duration, scenario.control.rate, scenario.output.sample_dt)


def wants_stream(scenario: Any) -> bool:
    """output.stream: True, False, or "auto" (when the log would exceed 256 MB)."""
    from quadmanip.sim.fast.simulate import AUTO_STREAM_BYTES, estimated_log_bytes

    stream = scenario.output.stream
    if stream == "auto":
        nbytes = estimated_log_bytes(
            scenario.n_agents,
            scenario.duration,
            scenario.control.rate,
            scenario.output.sample_dt,
            scenario.control.law,
        )
        return nbytes > AUTO_STREAM_BYTES
    return bool(stream)


def _sampled(scenario: Scenario, rate: float | None) -> Scenario:
    """The scenario with its control sampled at ``rate`` Hz (default: its own rate)."""
    if rate is None:
        if scenario.control.rate is None:
            raise QuadmanipInputError(
                "controller_for: the scenario's control is continuous (control.rate unset); "
                "give rate=HZ or set control.rate"
            )
        return scenario
    if isinstance(rate, bool) or not (
        isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0.0
    ):
        raise QuadmanipInputError(f"controller_for: rate must be a number > 0 (Hz), got {rate!r}")
    control = scenario.control.model_copy(update={"rate": float(rate)})
    return scenario.model_copy(update={"control": control})


def controller_for(scenario: Scenario, rate: float | None = None) -> TeamController:
    """The team's sampled controller for ``scenario``, at ``rate`` Hz (default its
    ``control.rate``): the same kernels, graphs and memory as ``simulate()``'s sampled run.

    Refused (:class:`~quadmanip.errors.QuadmanipInputError`): a continuous scenario without
    ``rate``, a scenario with faults (they are stages of ``simulate()``'s loop), a law
    the closed loop cannot run, or ``solver.backend = "compiled"`` without a C compiler.
    Warns as ``simulate()`` does (``SampledRateWarning``) when the rate is too slow for
    the gains.
    """
    from quadmanip.sim.fast.build import check_control_rate_fast
    from quadmanip.sim.fast.native import NativeUnavailable

    scenario = _sampled(scenario, rate)
    if scenario.faults.any_active:
        raise QuadmanipInputError(
            "controller_for: the scenario has faults, which are stages of simulate()'s "
            "loop; the public controller is the fault-free one (turn [faults] off)"
        )
    reason = fast_path_obstacle(scenario.control.law, scenario.solver.backend)
    if reason is not None:
        raise QuadmanipInputError(f"controller_for: {reason}")
    from quadmanip.sim.fast.vm import use_vm

    try:
        with use_vm(resolve_backend(scenario.solver.backend) == "casadi-vm"):
            team = build_fast_team(scenario)[0]
    except NativeUnavailable as exc:
        raise QuadmanipInputError(f"controller_for: {exc}") from None
    assert scenario.control.rate is not None
    check_control_rate_fast(team, scenario.control.rate)
    return TeamController(team, filtered_rate=scenario.control.desired_rate == "filtered")


def plant_for(scenario: Scenario) -> Plant:
    """The plant of ``scenario``'s robot, RK4 sub-steps of at most ``solver.dt`` (as
    ``simulate()``'s sampled loop): the compiled :class:`CompiledPlant`, or MuJoCo's
    (:func:`mujoco_plant_for`) with ``[plant] engine = "mujoco"``."""
    from quadmanip.sim.fast.native import NativeUnavailable

    if scenario.plant.mujoco:
        return mujoco_plant_for(scenario)
    try:
        return CompiledPlant(robot_spec(scenario), scenario.solver.dt, law=scenario.control.law)
    except NativeUnavailable as exc:
        raise QuadmanipInputError(f"plant_for: {exc}") from None


def initial_state_for(scenario: Scenario) -> TeamState:
    """The agents' initial q and q̇ (from ``[[agents]]``), (n, 6 + p) each."""
    q0, qd0 = initial_conditions(scenario, robot_spec(scenario).n_joints)
    return TeamState(q0, qd0)
