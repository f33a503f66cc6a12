"""The typed Scenario: everything one closed-loop run needs, validated field by field.

Scenarios are written in TOML (see ``builtin/*.toml``); :func:`quadmanip.scenario.load_scenario`
turns a file into a :class:`Scenario`. Unknown keys are errors, never ignored.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
PositiveVec3 = tuple[Positive, Positive, Positive]
Probability = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class RobotConfig(_Strict):
    """Which robot every agent flies: a preset, optionally carrying the Example 2 plate."""

    preset: Literal["paper", "physical", "three-joint"] = "paper"
    component: bool = False
    strict: bool = False  # the paper preset's impossible inertia becomes an error
    thrust_min: Finite | None = None  # per-rotor limits in N (override the preset's)
    thrust_max: Finite | None = None
    joint_torque_limit: Positive | None = None  # |u_α| bound in N·m


class AgentConfig(_Strict):
    """One agent's initial state, formation offset δ_i and joint target α_d,i."""

    position: Vec3
    offset: Vec3 = (0.0, 0.0, 0.0)
    euler: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    joints: list[Finite] | None = None  # initial α (default: all zero, arm hanging)
    joint_target: list[Finite] | None = None  # α_d after the switch-on time (default: zeros)


class GraphConfig(_Strict):
    """A communication graph: a named topology with one weight, or an explicit adjacency."""

    topology: Literal["ring", "complete", "path", "star", "k_nearest", "custom"] = "ring"
    weight: NonNegative = 0.5
    adjacency: list[list[Finite]] | None = None  # topology = "custom"
    k: int | None = Field(default=None, ge=1)  # topology = "k_nearest"


class AvoidanceConfig(_Strict):
    """The artificial potential of eq. (42): detection radius R and safe distance r."""

    detection_radius: Positive
    safe_distance: Positive
    enabled: bool = True


class GainsConfig(_Strict):
    """Gains of (76)-(78), as diagonals. Defaults are Sec. 5.1's (Λ_α for two joints)."""

    k_p: PositiveVec3 = (5.0, 5.0, 5.0)
    k_phi: PositiveVec3 = (10.0, 10.0, 10.0)
    lambda_phi: PositiveVec3 = (20.0, 20.0, 20.0)
    k_alpha1: list[Positive] = [5.0, 5.0]
    k_alpha2: list[NonNegative] = [2.0, 2.0]
    lambda_alpha: list[Positive] = [10.0, 10.0]


class ControlConfig(_Strict):
    """Which laws run and how they are sampled.

    ``rate`` None integrates the continuous closed loop; a number (Hz) samples the
    controller with a zero-order hold. ``desired_rate`` picks how φ̇_d of (64) is obtained.
    """

    law: Literal["simplified", "full"] = "simplified"
    rate: Positive | None = None
    desired_rate: Literal["filtered", "zero"] = "filtered"
    filter_time_constant: Positive = 0.05
    attitude_feedforward: bool = False  # add φ̇_d to φ̇_r (63) and φ̈_d to φ̈_r (errata 13)
    consensus_soft_start: NonNegative = 0.0  # s; 0 = the paper's step at t = 0


class JointReferenceConfig(_Strict):
    """When α_d switches from the initial joints to the targets, and how."""

    switch_time: NonNegative = 0.0
    shape: Literal["step", "ramp"] = "step"
    ramp_duration: Positive = 5.0


class SolverConfig(_Strict):
    """The integrator for the continuous closed loop (scipy.integrate.solve_ivp)."""

    method: Literal["LSODA", "BDF", "Radau", "RK45", "DOP853", "RK4"] = "LSODA"
    rtol: Positive = 1e-6
    atol: Positive = 1e-8
    max_step: Positive = 0.05
    dt: Positive = 1e-3  # fixed step of the plant between control samples (RK4 only)
    # "auto": the compiled fast path (quadmanip.sim.fast) when it supports the scenario
    # (simplified law, no faults, a C compiler), else the reference numpy path; "fast" or
    # "reference" forces one ("fast" is an error where it cannot run).
    backend: Literal["auto", "fast", "reference"] = "auto"


class OutputConfig(_Strict):
    """What is logged and written."""

    sample_dt: Positive = 0.02  # logging period in s
    figures: bool = True
    # Stream logged samples to trajectories.nc in chunks during the run instead of keeping
    # them in memory ("auto": when the log would exceed about 256 MB; fast path only).
    stream: bool | Literal["auto"] = "auto"


# ----------------------------------------------------------------- faults (issue 6)
class EdgeLossConfig(_Strict):
    """A communication link (i, j) (0-based agent indices) that goes down at ``time`` for good."""

    edge: tuple[int, int]
    time: NonNegative = 0.0
    graphs: Literal["both", "position", "velocity"] = "both"  # which graph(s) lose it


class AgentFailureConfig(_Strict):
    """Agent ``agent`` (0-based) fails at ``time``: it stops transmitting, then hovers or falls.

    "hover": it holds the position it had at ``time`` with its own controller (no
    consensus, no avoidance of its own); "fall": its rotor thrusts and joint torques go to
    zero. Either way the others still sense it within R and must avoid it.
    """

    agent: int = Field(ge=0)
    time: NonNegative
    mode: Literal["hover", "fall"] = "hover"


class SensingConfig(_Strict):
    """What the controllers see: seeded Gaussian noise, and the avoidance sensing range.

    Noise is drawn at knots ``noise_rate`` Hz apart and joined by a normalised cubic
    B-spline (N(0, σ²) at every instant, correlated over about one knot), so it is a
    smooth deterministic function of time (a continuous ODE solver can integrate it) and
    a seed reproduces a run bit for bit. Detection fades in over the outer 10 % of
    ``range``.
    """

    position_noise: NonNegative = 0.0  # σ on p, m
    velocity_noise: NonNegative = 0.0  # σ on ṗ, m/s
    attitude_noise: NonNegative = 0.0  # σ on φ, θ, ψ, rad
    noise_rate: Positive = 50.0  # Hz
    range: Positive | None = None  # m: avoidance senses only agents this close (default R)


class GustConfig(_Strict):
    """A "1 − cos" gust: w(t) = velocity · (1 − cos(2π (t − time)/duration))/2 on its window."""

    time: NonNegative
    duration: Positive
    velocity: Vec3  # peak gust velocity, m/s


class TurbulenceConfig(_Strict):
    """Dryden-spectrum turbulence as a seeded sum of sinusoids (frozen in space and time).

    Each axis has intensity σ (m/s); its temporal spectrum is first-order with correlation
    time T, and waves travel with speed L/T, so bodies L apart see decorrelated gusts.
    """

    intensity: NonNegative = 0.0  # σ, m/s per axis
    correlation_time: Positive = 2.0  # T, s
    correlation_length: Positive = 10.0  # L, m
    components: int = Field(default=48, ge=1, le=1000)  # sinusoids per axis


class DragConfig(_Strict):
    """Linear drag F_b = k_b (w − v_b) on each body's centre of mass, N·s/m (our choices)."""

    airframe: NonNegative = 0.3  # the quadrotor
    links: NonNegative = 0.05  # every link of the arm
    payload: NonNegative = 0.5  # the carried component, if any


class WindConfig(_Strict):
    """Wind acting on every body through its drag: constant + gusts + turbulence."""

    velocity: Vec3 = (0.0, 0.0, 0.0)  # constant wind, m/s
    gusts: list[GustConfig] = []
    turbulence: TurbulenceConfig = TurbulenceConfig()
    drag: DragConfig = DragConfig()

    @property
    def active(self) -> bool:
        return (
            any(v != 0.0 for v in self.velocity)
            or any(any(v != 0.0 for v in g.velocity) for g in self.gusts)
            or self.turbulence.intensity > 0.0
        )


class ActuatorFaultsConfig(_Strict):
    """Actuator limits imposed as a fault (override ``[robot]``'s when set)."""

    thrust_min: Finite | None = None  # per-rotor thrust bounds, N
    thrust_max: Finite | None = None
    joint_torque_limit: Positive | None = None  # |u_α| bound, N·m

    @property
    def active(self) -> bool:
        return any(
            v is not None for v in (self.thrust_min, self.thrust_max, self.joint_torque_limit)
        )


class FaultsConfig(_Strict):
    """Faults in flight (all off by default); see :mod:`quadmanip.sim.faults`.

    ``message_delay`` and ``drop_probability`` act on what neighbours exchange (p, ṗ and
    the arm's sliding variable s_α). A dropped message leaves the receiver with the last
    one it got. Messages go out once per control sample in sampled runs and
    ``message_rate`` times a second in continuous ones (drops only).
    """

    seed: int | None = None  # default: the scenario's seed
    edge_loss: list[EdgeLossConfig] = []
    message_delay: NonNegative = 0.0  # s
    drop_probability: Probability = 0.0  # per message, per directed edge
    message_rate: Positive = 50.0  # Hz, continuous runs
    agent_failure: list[AgentFailureConfig] = []
    sensing: SensingConfig = SensingConfig()
    wind: WindConfig = WindConfig()
    actuators: ActuatorFaultsConfig = ActuatorFaultsConfig()

    @property
    def noise_active(self) -> bool:
        s = self.sensing
        return s.position_noise > 0.0 or s.velocity_noise > 0.0 or s.attitude_noise > 0.0

    @property
    def messages_active(self) -> bool:
        """Whether messages are delayed or dropped (the consensus sees stale values)."""
        return self.message_delay > 0.0 or self.drop_probability > 0.0

    @property
    def any_active(self) -> bool:
        """Whether any fault is configured (the fast path then defers to the reference one)."""
        return bool(
            self.edge_loss
            or self.messages_active
            or self.agent_failure
            or self.noise_active
            or self.sensing.range is not None
            or self.wind.active
            or self.actuators.active
        )


class Scenario(_Strict):
    """A complete closed-loop run of n aerial manipulators."""

    name: str
    description: str = ""
    duration: Positive
    seed: int = 0
    robot: RobotConfig = RobotConfig()
    agents: list[AgentConfig] = Field(min_length=1)
    graph: GraphConfig = GraphConfig()
    velocity_graph: GraphConfig | None = None  # graph B of (45); default: the same as A
    avoidance: AvoidanceConfig
    gains: GainsConfig = GainsConfig()
    control: ControlConfig = ControlConfig()
    joint_reference: JointReferenceConfig = JointReferenceConfig()
    solver: SolverConfig = SolverConfig()
    output: OutputConfig = OutputConfig()
    faults: FaultsConfig = FaultsConfig()  # faults in flight, all off by default

    @field_validator("name")
    @classmethod
    def _name_not_empty(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("must not be empty")
        return value

    @model_validator(mode="after")
    def _fault_agents_exist(self) -> Scenario:
        n = len(self.agents)
        for k, loss in enumerate(self.faults.edge_loss):
            i, j = loss.edge
            if not (0 <= i < n and 0 <= j < n) or i == j:
                raise ValueError(
                    f"faults.edge_loss.{k}.edge: needs two different agent indices in "
                    f"[0, {n - 1}] (0-based), got [{i}, {j}]"
                )
        if self.faults.edge_loss:
            self._fault_edges_exist()
        for k, failure in enumerate(self.faults.agent_failure):
            if failure.agent >= n:
                raise ValueError(
                    f"faults.agent_failure.{k}.agent: no agent {failure.agent}; the scenario "
                    f"has agents 0 to {n - 1} (0-based)"
                )
        return self

    def _fault_edges_exist(self) -> None:
        """Each lost link must be an edge of the graph(s) it is lost from."""
        from quadmanip.control.graph import make_graph
        from quadmanip.errors import QuadmanipInputError

        positions = [a.position for a in self.agents]
        graphs = {}
        try:
            pairs = (("position", self.graph), ("velocity", self.velocity_graph_or_default))
            for label, cfg in pairs:
                graphs[label] = make_graph(
                    cfg.topology, len(self.agents), cfg.weight, adjacency=cfg.adjacency,
                    positions=positions, k=cfg.k,
                ).adjacency
        except QuadmanipInputError:
            return  # the graph itself is wrong: the loader's graph checks say so
        for k, loss in enumerate(self.faults.edge_loss):
            i, j = loss.edge
            names = ["position", "velocity"] if loss.graphs == "both" else [loss.graphs]
            if not any(graphs[g][i, j] > 0 for g in names):
                where = " or ".join(f"the {g} graph" for g in names)
                raise ValueError(
                    f"faults.edge_loss.{k}.edge: ({i}, {j}) is not an edge of {where} "
                    f"({self.graph.topology} of {len(self.agents)} agents)"
                )

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def velocity_graph_or_default(self) -> GraphConfig:
        return self.velocity_graph if self.velocity_graph is not None else self.graph
