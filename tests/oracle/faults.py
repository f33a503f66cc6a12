"""The fault model of the reference (numpy) path: a controller under faults and its hooks.

A :class:`FaultModel` is built from a scenario's ``[faults]`` table by :func:`attach_faults`
and hung on the :class:`~quadmanip.sim.team.Team`; the team consults it in ``control``,
``derivative`` and ``plant_derivative``, and the integrators call :meth:`FaultModel.start`,
:meth:`FaultModel.advance` and :meth:`FaultModel.observe`. With no fault configured no
model is attached and the team runs the nominal loop unchanged. The compiled fast path
runs the same stages (:mod:`quadmanip.sim.fast.faults`), sharing the pieces of this package.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from oracle.position import position_force
from oracle.scheme import ControlOutput, DistributedController
from quadmanip.control.avoidance import pair_gradient_coefficient, sensed_pairs
from quadmanip.control.graph import Graph
from quadmanip.model import AerialManipulator
from quadmanip.model.actuation import RotorLimits
from quadmanip.scenario.build import actuator_limits, fault_seed
from quadmanip.sim.faults.common import EPS, MAX_STALE_SLOTS
from quadmanip.sim.faults.disturbance import Bodies, checked_force, make_disturbance
from quadmanip.sim.faults.exchange import Drops, History, drop_changes, exchange_for
from quadmanip.sim.faults.failures import FaultMonitor, Timeline, check_edge_losses, dead
from quadmanip.sim.faults.report import fault_report
from quadmanip.sim.faults.sensing import SensingNoise, range_fade, sense
from quadmanip.sim.faults.wind import Wind, body_kinematics, drag_coefficients, drag_force
from quadmanip.sim.monitor import Monitor


@dataclass
class _Phase:
    """The graphs and failed agents in force (they change only at advance)."""

    adjacency: np.ndarray  # effective A
    velocity_adjacency: np.ndarray  # effective B
    laplacian: np.ndarray
    velocity_laplacian: np.ndarray
    arm: np.ndarray  # 0/1 effective arm coupling
    hover: np.ndarray  # (n,) bool
    fall: np.ndarray  # (n,) bool
    hold: np.ndarray  # (n, 3) hold points of hovering agents
    hold_gain: np.ndarray  # (n,) k of the hold law


@dataclass
class _Context:
    """Per-evaluation inputs the faulty position law needs."""

    phase: _Phase
    received_positions: np.ndarray | None  # (n, n, 3) p̂_ij (None: current messages)
    received_velocities: np.ndarray | None  # (n, n, 3)


@dataclass
class FaultyController(DistributedController):
    """The distributed scheme with faulty messages, sensing range and failed agents."""

    fault: Any = None  # the FaultModel that sets ``context`` before each call
    context: _Context | None = None

    def desired_force(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        terms: tuple[np.ndarray, ...],
        acc: np.ndarray | None = None,
    ) -> np.ndarray:
        ctx = self.context
        if ctx is None:  # no fault context: the nominal law
            return super().desired_force(t, q, qd, terms, acc)
        mass, cor, grav = terms
        p_ = slice(0, 3)
        coupling = np.einsum("nij,nj->ni", cor[:, p_, 3:], qd[:, 3:])
        if acc is not None:
            coupling = coupling + np.einsum("nij,nj->ni", mass[:, p_, 3:], acc[:, 3:])
        positions, velocities = q[:, p_], qd[:, p_]
        ph = ctx.phase
        grad = (
            self.fault.avoidance(positions, ph)
            if self.avoidance is not None
            else np.zeros_like(positions)
        )
        scale = self.soft_start(t)
        rel = positions - self.offsets
        if ctx.received_positions is None:
            consensus = ph.laplacian @ rel
            vel_consensus = ph.velocity_laplacian @ velocities
        else:
            assert ctx.received_velocities is not None
            rel_hat = ctx.received_positions - self.offsets[None, :, :]  # (i, j, 3)
            consensus = np.einsum("ij,ijk->ik", ph.adjacency, rel[:, None, :] - rel_hat)
            vel_consensus = np.einsum(
                "ij,ijk->ik",
                ph.velocity_adjacency,
                velocities[:, None, :] - ctx.received_velocities,
            )
        consensus = scale * consensus
        if ph.hover.any():
            consensus[ph.hover] = ph.hold_gain[ph.hover, None] * (
                positions[ph.hover] - ph.hold[ph.hover]
            )
        return position_force(
            coupling=coupling,
            gravity=grav[:, p_],
            avoidance_gradient=grad,
            consensus=consensus,
            velocity_consensus=vel_consensus,
            velocities=velocities,
            k_p=self.gains.k_p,
        )


@dataclass
class FaultModel:
    """Everything a reference run's faults need, built once from the scenario."""

    config: Any  # FaultsConfig
    seed: int
    n: int
    n_dof: int
    sampled: bool
    message_rate: float  # Hz: control rate (sampled) or faults.message_rate (continuous)
    base: DistributedController
    graph_a: np.ndarray
    graph_b: np.ndarray
    detection_radius: float
    safe_distance: float
    robot: AerialManipulator
    noise: SensingNoise | None = None
    wind: Any = None  # the disturbance (sim.faults.disturbance): the built-in Wind, or another
    drag: np.ndarray | None = None
    timeline: Timeline = None  # type: ignore[assignment]
    _phase: _Phase | None = None
    _phases: dict[tuple, _Phase] = field(default_factory=dict)
    _controllers: dict[int, FaultyController] = field(default_factory=dict)
    _history: History | None = None
    _drops: Drops | None = None
    _exchange: Any = None  # the registered exchange model (sim.faults.exchange)

    def __post_init__(self) -> None:
        self.timeline = Timeline(self.config)
        if self.config.drop_probability > 0.0:
            self._drops = Drops(self.seed, self.config.drop_probability, self.n)
        self._exchange = exchange_for(
            (self.n, self.n), self.delay, self.message_rate, self.sampled, self._drops
        )

    @property
    def log(self) -> list[dict[str, Any]]:
        return self.timeline.log

    @property
    def messages_active(self) -> bool:
        return bool(self.config.messages_active)

    @property
    def delay(self) -> float:
        return float(self.config.message_delay)

    @property
    def sensing_range(self) -> float | None:
        return self.config.sensing.range

    @property
    def links(self) -> np.ndarray:
        """The directed links (i hears j) of the scenario's graphs."""
        return (self.graph_a + self.graph_b) > 0.0

    def breakpoints(self, t_end: float) -> list[float]:
        """Times in (0, t_end) where the closed loop changes (the solver restarts there)."""
        times = self.timeline.times()
        if self.wind is not None:
            times |= set(self.wind.breakpoints())
        if self._drops is not None and not self.sampled:
            times |= set(drop_changes(self._drops, self.links, t_end, self.message_rate))
        return sorted(t for t in times if EPS < t < t_end - EPS)

    def max_step(self, max_step: float) -> float:
        """The solver's step cap: at most τ, so delayed values come from accepted steps."""
        return min(max_step, self.delay) if self.delay > 0.0 else max_step

    # ------------------------------------------------------------- hooks for the integrators
    def start(self, t: float, x: np.ndarray) -> None:
        """Reset to the start of a run at state x (t = 0)."""
        self.timeline.reset()
        self._phase = None
        if self.messages_active:
            stale = MAX_STALE_SLOTS / self.message_rate if self._drops is not None else 0.0
            window = self.delay + stale + 1.0  # how far back a message can reach
            self._history = History(t, x, window)
        self.advance(t, x)

    def advance(self, t: float, x: np.ndarray) -> None:
        """Apply every fault due by t (edges lost, agents failed); sampled runs: record x."""
        if self._history is not None and self.sampled:
            self._history.add_point(t, x)
        changed = self.timeline.advance(t, x[:, 0:3])
        if changed or self._phase is None:
            self._phase = self._phase_for()

    def observe(self, t0: float, t1: float, interp: Any, x1: np.ndarray) -> None:
        """Continuous runs: an accepted step [t0, t1] and its dense output."""
        if self._history is not None and not self.sampled:
            self._history.add_segment(t0, t1, interp, x1)

    # ------------------------------------------------------------- graphs
    def _phase_for(self) -> _Phase:
        tl = self.timeline
        key = tl.key()
        hover, fall, hold = tl.masks(self.n)
        cached = self._phases.get(key)
        if cached is not None:
            return dataclasses.replace(cached, hover=hover, fall=fall, hold=hold)
        a = self._without(self.graph_a, "position")
        b = self._without(self.graph_b, "velocity")
        for i in tl.failed:  # a failed agent stops transmitting: its edges go
            a[i, :] = a[:, i] = 0.0
            b[i, :] = b[:, i] = 0.0
        ga, gb = Graph(a), Graph(b)
        phase = _Phase(
            adjacency=np.asarray(ga.adjacency),
            velocity_adjacency=np.asarray(gb.adjacency),
            laplacian=np.asarray(ga.laplacian),
            velocity_laplacian=np.asarray(gb.laplacian),
            arm=(np.asarray(ga.adjacency) > 0).astype(float),
            hover=hover,
            fall=fall,
            hold=hold,
            hold_gain=self.graph_a.sum(axis=1),
        )
        self._phases[key] = phase
        return phase

    def adjacency_at(self, t: float, graph: str = "position") -> np.ndarray:
        """The adjacency in force at time t (``graph`` "position" or "velocity"): the
        scenario's, less the edges lost and the links of the agents failed by then."""
        a = np.array(self.graph_a if graph == "position" else self.graph_b)
        for loss in self.config.edge_loss:
            if loss.time <= t + EPS and loss.graphs in ("both", graph):
                i, j = loss.edge
                a[i, j] = a[j, i] = 0.0
        for failure in self.config.agent_failure:
            if failure.time <= t + EPS:
                a[failure.agent, :] = a[:, failure.agent] = 0.0
        return a

    def _without(self, adjacency: np.ndarray, graph: str) -> np.ndarray:
        edges = [(i, j) for i, j in self.timeline.lost_edges(graph) if adjacency[i, j] > 0.0]
        return np.array(Graph(adjacency).without_edges(edges).adjacency)

    def _controller(self, phase: _Phase) -> FaultyController:
        ctl = self._controllers.get(id(phase.laplacian))
        if ctl is None:
            values = {f.name: getattr(self.base, f.name) for f in dataclasses.fields(self.base)}
            values.update(
                position_laplacian=phase.laplacian,
                velocity_laplacian=phase.velocity_laplacian,
                arm_adjacency=phase.arm,
                fault=self,
            )
            ctl = FaultyController(**values)
            self._controllers[id(phase.laplacian)] = ctl
        return ctl

    # ------------------------------------------------------------- sensing
    def sensed(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) as the agents' own estimates: the truth plus the sensing noise at t."""
        return sense(self.noise, t, q, qd)

    def avoidance(self, positions: np.ndarray, phase: _Phase) -> np.ndarray:
        """Σ_j ∂V_ij/∂p_i over agents sensed within min(R, range); none for hoverers."""
        if self.sensing_range is None and not phase.hover.any() and self.base.avoidance:
            return self.base.avoidance(positions)
        R, r = self.detection_radius, self.safe_distance
        reach = R if self.sensing_range is None else min(R, self.sensing_range)
        grad = np.zeros_like(positions)
        if positions.shape[0] > 1:
            i, j, d = sensed_pairs(positions, reach)
            if i.size:
                coef = pair_gradient_coefficient(d * d, R, r)
                if reach < R:  # detection fades in over the range's outer edge
                    coef = coef * range_fade(d, reach)[0]
                force = coef[:, None] * (positions[i] - positions[j])
                np.add.at(grad, i, force)
                np.add.at(grad, j, -force)
        grad[phase.hover] = 0.0
        return grad

    # ------------------------------------------------------------- messages
    def message_times(self, t: float) -> np.ndarray:
        """(n, n) times s_ij whose state of j agent i knows at t (delay and drops)."""
        return self._exchange.message_times(t)

    def received(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p̂, v̂, ŝ_α) of shape (n, n, ·): what each agent i holds from each j at t."""
        assert self._history is not None
        s = self.message_times(t)
        n, k = self.n, self.n_dof
        times, inverse = np.unique(s, return_inverse=True)
        inverse = inverse.reshape(n, n)
        jr = self.base.joint_reference
        lam = self.base.gains.lambda_alpha
        pos = np.empty((times.size, n, 3))
        vel = np.empty((times.size, n, 3))
        slide = np.empty((times.size, n, k - 6))
        for m, tm in enumerate(times):
            xm = self._history.at(float(tm), t, x)
            qm, qdm = self.sensed(float(tm), xm[:, :k], xm[:, k : 2 * k])
            pos[m], vel[m] = qm[:, 0:3], qdm[:, 0:3]
            alpha_d, alpha_d_rate = jr(max(float(tm), 0.0))
            slide[m] = (qdm[:, 6:] - alpha_d_rate) + lam * (qm[:, 6:] - alpha_d)
        cols = np.broadcast_to(np.arange(n), (n, n))
        return pos[inverse, cols], vel[inverse, cols], slide[inverse, cols]

    # ------------------------------------------------------------- the loop
    def control(
        self,
        team: Any,
        t: float,
        x: np.ndarray,
        terms: tuple[np.ndarray, ...],
        euler_memory: np.ndarray | None,
        memory_time: float,
        acc: np.ndarray | None,
    ) -> Any:
        """Team.control under faults: sensed state, faulty messages, failed agents."""
        from oracle.team import Signals

        if self._phase is None:
            self.start(0.0, x)
        phase = self._phase
        assert phase is not None
        k = self.n_dof
        q_true, qd_true = x[:, :k], x[:, k : 2 * k]
        q, qd = self.sensed(t, q_true, qd_true)
        if self.noise is not None:
            terms = team.robot.dynamics_terms(q, qd)  # the controller's own model
        ctl = self._controller(phase)
        p_hat = v_hat = s_hat = None
        if self.messages_active:
            p_hat, v_hat, s_hat = self.received(t, x)
        ctl.context = _Context(phase, p_hat, v_hat)
        try:
            out: ControlOutput = ctl(t, q, qd, terms, euler_memory, memory_time, acc)
        finally:
            ctl.context = None
        if s_hat is not None and k > 6:
            # the arm's K²_α Σ_j s_α,j with the received s_α,j instead of the current ones
            alpha_d, alpha_d_rate = self.base.joint_reference(t)
            lam = self.base.gains.lambda_alpha
            s_now = (qd[:, 6:] - alpha_d_rate) + lam * (q[:, 6:] - alpha_d)
            msg = np.einsum("ij,ijk->ik", phase.arm, s_hat)
            out.u[:, 6:] += self.base.gains.k_alpha2 * (msg - phase.arm @ s_now)
        act = team.actuators(q, out.u)  # allocation uses the agent's own attitude estimate
        if phase.fall.any():
            act = dead(act, phase.fall)
        return Signals(out, act)

    def external_force(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """Σ_b J_v,bᵀ k_b (w(t, c_b) − v_b) per agent (n, n_dof), or None without wind."""
        if self.wind is None or self.drag is None:
            return None
        coms, vels, jac = body_kinematics(self.robot)(q, qd)
        if isinstance(self.wind, Wind):
            return drag_force(self.wind, self.drag, t, coms, vels, jac)
        n = coms.shape[0]
        bodies = Bodies(tuple(self.robot.body_names), self.drag, n, lambda: coms, lambda: vels)
        force = checked_force(self.wind, t, bodies)
        return np.einsum("nkd,nk->nd", jac, force.reshape(n, -1))

    def monitor(self, monitor: Monitor) -> Monitor:
        return FaultMonitor(monitor.safe_distance, monitor.n_dof, monitor.flip_angle, self)

    @property
    def falling(self) -> np.ndarray:
        if self._phase is None:
            return np.zeros(self.n, dtype=bool)
        return self._phase.fall

    def report(self, result: Any) -> dict[str, Any]:
        """What the faults did in this run (stored in ``result.extra["faults"]``)."""
        return fault_report(
            result,
            self.seed,
            self.timeline,
            self._drops,
            self.links,
            self.message_rate,
            self.wind,
            self.external_force,
        )


def attach_faults(team: Any, scenario: Any, graph_a: Graph, graph_b: Graph) -> FaultModel | None:
    """Build the scenario's FaultModel and hang it on ``team`` (None when no fault is on)."""
    cfg = scenario.faults
    if not cfg.any_active:
        team.faults = None
        return None
    seed = fault_seed(cfg, scenario)
    n = team.n
    a = np.asarray(graph_a.adjacency)
    b = np.asarray(graph_b.adjacency)
    check_edge_losses(
        cfg,
        lambda i, j: bool(a[i, j] > 0.0),
        lambda i, j: bool(b[i, j] > 0.0),
        lambda: graph_a.edges,
    )
    sampled = scenario.control.rate is not None
    if cfg.actuators.active:
        lim = team.actuators.rotor_limits
        low, high, torque = actuator_limits(
            cfg, lim.low, lim.high, team.actuators.joint_torque_limit
        )
        team.actuators = dataclasses.replace(
            team.actuators, rotor_limits=RotorLimits(low, high), joint_torque_limit=torque
        )
    s = cfg.sensing
    noise = None
    if cfg.noise_active:
        noise = SensingNoise(
            seed, n, s.position_noise, s.attitude_noise, s.velocity_noise, s.noise_rate
        )
    wind = make_disturbance(cfg, seed)  # the wind, another registered disturbance, or None
    drag = drag_coefficients(team.robot.body_names, cfg.wind.drag) if wind is not None else None
    model = FaultModel(
        config=cfg,
        seed=seed,
        n=n,
        n_dof=team.n_dof,
        sampled=sampled,
        message_rate=float(scenario.control.rate) if sampled else float(cfg.message_rate),
        base=team.controller,
        graph_a=a,
        graph_b=b,
        detection_radius=float(scenario.avoidance.detection_radius),
        safe_distance=float(scenario.avoidance.safe_distance),
        robot=team.robot,
        noise=noise,
        wind=wind,
        drag=drag,
    )
    team.faults = model
    return model
