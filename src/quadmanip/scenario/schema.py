"""The typed Scenario: everything one closed-loop run needs, validated field by field.

Scenarios are written in TOML (see ``builtin/*.toml``); :func:`quadmanip.scenario.load_scenario`
turns a file into a :class:`Scenario`. Unknown keys are errors, never ignored. Every number
is bounded to what is physically or numerically meaningful (:mod:`quadmanip.scenario.bounds`;
each field's description states its range).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from quadmanip.control import laws  # noqa: F401 - registers the built-in laws (control.law)
from quadmanip.scenario.bounds import (
    ANGLE_MAX,
    ATOL_MAX,
    DRAG_MAX,
    EVENT_RATE_MAX,
    FORCE_MAX,
    GAIN_MAX,
    LENGTH_MAX,
    NOISE_ANGLE_MAX,
    RATE_MAX,
    RTOL_MAX,
    SPEED_MAX,
    STEP_MIN,
    TIME_MAX,
    AbsTol,
    Angle,
    AngleVec,
    Drag,
    Duration,
    EventRate,
    Gain,
    GainOrZero,
    GainVec,
    Length,
    LengthOrZero,
    NoiseAngle,
    PositionVec,
    Probability,
    Rate,
    RelTol,
    Seed,
    SpeedOrZero,
    SpeedVec,
    Step,
    Thrust,
    Time,
    Torque,
    span,
)
from quadmanip.scenario.choices import registered
from quadmanip.scenario.schema_graph import GraphConfig
from quadmanip.scenario.schema_plant import PlantConfig, PlantSection
from quadmanip.scenario.schema_robot import RobotSource
from quadmanip.scenario.schema_transport import ReferenceConfig, ShapeChangeConfig
from quadmanip.sim import fault_table  # the fault predicates, shared with the plain table

if TYPE_CHECKING:  # one alias a line: mypy takes no chained assignment for a type
    LawName = str
    SafetyName = str
    DisturbanceName = str
else:  # any registered law, safety filter, disturbance (built-ins and the plugins' ones)
    LawName = registered("law")
    SafetyName = registered("safety")
    DisturbanceName = registered("disturbance")

_L = span(-LENGTH_MAX, LENGTH_MAX, "m")
_V = span(-SPEED_MAX, SPEED_MAX, "m/s")
_A = span(-ANGLE_MAX, ANGLE_MAX, "rad")
_T = span(0, TIME_MAX, "s")
_T_POS = span(0, TIME_MAX, "s", open_lo=True)
_STEP = span(STEP_MIN, TIME_MAX, "s")
_F = span(-FORCE_MAX, FORCE_MAX, "N")
_GAIN = span(0, GAIN_MAX, open_lo=True)
_SPEED0 = span(0, SPEED_MAX, "m/s")
_DRAG = span(0, DRAG_MAX, "N·s/m")
_EVENTS = span(0, EVENT_RATE_MAX, "Hz", open_lo=True)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class RobotConfig(RobotSource, _Strict):
    """Which robot every agent flies: a preset (or a URDF: RobotSource), maybe with a plate."""

    preset: Literal["paper", "physical", "three-joint"] = "paper"
    component: bool = False
    strict: bool = False  # the paper preset's impossible inertia becomes an error
    thrust_min: Thrust | None = Field(
        default=None, description=f"per-rotor lower thrust limit (overrides the preset's), {_F}"
    )
    thrust_max: Thrust | None = Field(
        default=None, description=f"per-rotor upper thrust limit (overrides the preset's), {_F}"
    )
    joint_torque_limit: Torque | None = Field(
        default=None, description=f"|u_α| bound, {span(0, FORCE_MAX, 'N·m', open_lo=True)}"
    )


class AgentConfig(_Strict):
    """One agent's initial state, formation offset δ_i and joint target α_d,i."""

    position: PositionVec = Field(description=f"initial [x, y, z], each in {_L}")
    offset: PositionVec = Field(
        default=(0.0, 0.0, 0.0), description=f"formation offset δ_i, each in {_L}"
    )
    euler: AngleVec = Field(default=(0.0, 0.0, 0.0), description=f"initial [φ, θ, ψ], each in {_A}")
    velocity: SpeedVec = Field(default=(0.0, 0.0, 0.0), description=f"initial ṗ, each in {_V}")
    joints: list[Angle] | None = Field(
        default=None, description=f"initial α, one per joint, each in {_A} (default: zeros)"
    )
    joint_target: list[Angle] | None = Field(
        default=None, description=f"α_d after the switch-on time, each in {_A} (default: zeros)"
    )


class AvoidanceConfig(_Strict):
    """The safety filter: the artificial potential of eq. (42) with detection radius R and
    safe distance r by default (``kind = "apf"``), or a registered one with its options.
    r is also the collision distance of every run."""

    detection_radius: Length = Field(
        description=f"R, {span(0, LENGTH_MAX, 'm', open_lo=True)}, > safe_distance"
    )
    safe_distance: Length = Field(description=f"r, {span(0, LENGTH_MAX, 'm', open_lo=True)}")
    enabled: bool = True
    # a registered safety filter: "apf" (42)-(43), or a plugin's (quadmanip.control.safety)
    kind: SafetyName = "apf"
    options: dict[str, Any] = Field(
        default={}, description="the filter's other options, e.g. gain for a plugin's"
    )


class GainsConfig(_Strict):
    """Gains of (76)-(78), as diagonals. Defaults are Sec. 5.1's (Λ_α for two joints)."""

    k_p: GainVec = Field(default=(5.0, 5.0, 5.0), description=f"K_p, each in {_GAIN}")
    k_phi: GainVec = Field(default=(10.0, 10.0, 10.0), description=f"K_φ, each in {_GAIN}")
    lambda_phi: GainVec = Field(default=(20.0, 20.0, 20.0), description=f"Λ_φ, each in {_GAIN}")
    k_alpha1: list[Gain] = Field(default=[5.0, 5.0], description=f"K¹_α per joint, each in {_GAIN}")
    k_alpha2: list[GainOrZero] = Field(
        default=[2.0, 2.0], description=f"K²_α per joint, each in {span(0, GAIN_MAX)}"
    )
    lambda_alpha: list[Gain] = Field(
        default=[10.0, 10.0], description=f"Λ_α per joint, each in {_GAIN}"
    )


class ControlConfig(_Strict):
    """Which laws run and how they are sampled.

    ``rate`` None integrates the continuous closed loop; a number (Hz) samples the
    controller with a zero-order hold. ``desired_rate`` picks how φ̇_d of (64) is obtained.
    """

    # a registered law: "simplified" (76)-(78), "full" (45)/(64)/(72), or a plugin's
    law: LawName = "simplified"
    law_parameters: dict[str, Any] = Field(
        default={},
        description=(
            "the law's own parameters by name (a number, or one per entry), each finite and "
            "within ±1e6; scenario/law_options.py"
        ),
    )
    rate: Rate | None = Field(
        default=None, description=f"Hz, {span(0, RATE_MAX, open_lo=True)}; none: continuous"
    )
    desired_rate: Literal["filtered", "zero"] = "filtered"
    filter_time_constant: Duration = Field(default=0.05, description=f"τ of φ̇_d's filter, {_T_POS}")
    attitude_feedforward: bool = False  # add φ̇_d to φ̇_r (63) and φ̈_d to φ̈_r (errata 13)
    consensus_soft_start: Time = Field(
        default=0.0, description=f"soft-start time, {_T}; 0 = the paper's step at t = 0"
    )


class JointReferenceConfig(_Strict):
    """When α_d switches from the initial joints to the targets, and how."""

    switch_time: Time = Field(default=0.0, description=f"when α_d switches on, {_T}")
    shape: Literal["step", "ramp"] = "step"
    ramp_duration: Duration = Field(default=5.0, description=f"ramp length, {_T_POS}")


class SolverConfig(_Strict):
    """The integrator for the continuous closed loop (scipy.integrate.solve_ivp)."""

    method: Literal["LSODA", "BDF", "Radau", "RK45", "DOP853", "RK4"] = "LSODA"
    rtol: RelTol = Field(
        default=1e-6, description=f"relative tolerance, {span(0, RTOL_MAX, open_lo=True)}"
    )
    atol: AbsTol = Field(
        default=1e-8, description=f"absolute tolerance, {span(0, ATOL_MAX, open_lo=True)}"
    )
    max_step: Step = Field(default=0.05, description=f"largest solver step, {_STEP}")
    dt: Step = Field(default=1e-3, description=f"fixed plant step (sampled runs and RK4), {_STEP}")
    # "compiled": the C kernels (quadmanip.sim.fast.native); "casadi-vm": the same CasADi
    # functions in CasADi's virtual machine (no C compiler needed); "auto": compiled where
    # a C compiler is found, else casadi-vm (quadmanip.backends). "fast" is the old name
    # of "compiled"; "reference" is refused in one line (the numpy path is a test oracle).
    backend: Literal["auto", "compiled", "casadi-vm", "fast", "reference"] = "auto"


class OutputConfig(_Strict):
    """What is logged and written."""

    sample_dt: Step = Field(default=0.02, description=f"logging period, {_STEP}")
    figures: bool = True
    # Stream logged samples to trajectories.nc in chunks during the run instead of keeping
    # them in memory ("auto": when the log would exceed about 256 MB; fast path only).
    stream: bool | Literal["auto"] = "auto"


# ----------------------------------------------------------------- faults (issue 6)
class EdgeLossConfig(_Strict):
    """A communication link (i, j) (0-based agent indices) that goes down at ``time`` for good."""

    edge: tuple[int, int] = Field(description="two 0-based agent indices, each in [0, n - 1]")
    time: Time = Field(default=0.0, description=f"when the link goes down, {_T}")
    graphs: Literal["both", "position", "velocity"] = "both"  # which graph(s) lose it


class AgentFailureConfig(_Strict):
    """Agent ``agent`` (0-based) fails at ``time``: it stops transmitting, then hovers or falls.

    "hover": it holds the position it had at ``time`` with its own controller (no
    consensus, no avoidance of its own); "fall": its rotor thrusts and joint torques go to
    zero. Either way the others still sense it within R and must avoid it.
    """

    agent: int = Field(ge=0, description="0-based agent index, in [0, n - 1]")
    time: Time = Field(description=f"when it fails, {_T}")
    mode: Literal["hover", "fall"] = "hover"


class SensingConfig(_Strict):
    """What the controllers see: seeded Gaussian noise, and the avoidance sensing range.

    Noise is drawn at knots ``noise_rate`` Hz apart and joined by a normalised cubic
    B-spline (N(0, σ²) at every instant, correlated over about one knot), so it is a
    smooth deterministic function of time (a continuous ODE solver can integrate it) and
    a seed reproduces a run bit for bit. Detection fades in over the outer 10 % of
    ``range``.
    """

    position_noise: LengthOrZero = Field(
        default=0.0, description=f"σ on p, {span(0, LENGTH_MAX, 'm')}"
    )
    velocity_noise: SpeedOrZero = Field(default=0.0, description=f"σ on ṗ, {_SPEED0}")
    attitude_noise: NoiseAngle = Field(
        default=0.0, description=f"σ on φ, θ, ψ, {span(0, NOISE_ANGLE_MAX, 'rad')}"
    )
    noise_rate: EventRate = Field(default=50.0, description=f"noise knots per s, {_EVENTS}")
    range: Length | None = Field(
        default=None,
        description=(
            f"avoidance senses only agents this close, {span(0, LENGTH_MAX, 'm', open_lo=True)} "
            "(default R)"
        ),
    )


class GustConfig(_Strict):
    """A "1 − cos" gust: w(t) = velocity · (1 − cos(2π (t − time)/duration))/2 on its window."""

    time: Time = Field(description=f"start of the gust, {_T}")
    duration: Duration = Field(description=f"length of the gust, {_T_POS}")
    velocity: SpeedVec = Field(description=f"peak gust velocity, each in {_V}")


class TurbulenceConfig(_Strict):
    """Dryden-spectrum turbulence as a seeded sum of sinusoids (frozen in space and time).

    Each axis has intensity σ (m/s); its temporal spectrum is first-order with correlation
    time T, and waves travel with speed L/T, so bodies L apart see decorrelated gusts.
    """

    intensity: SpeedOrZero = Field(default=0.0, description=f"σ per axis, {_SPEED0}")
    correlation_time: Duration = Field(default=2.0, description=f"T, {_T_POS}")
    correlation_length: Length = Field(
        default=10.0, description=f"L, {span(0, LENGTH_MAX, 'm', open_lo=True)}"
    )
    components: int = Field(default=48, ge=1, le=1000, description="sinusoids per axis, [1, 1000]")


class DragConfig(_Strict):
    """Linear drag F_b = k_b (w − v_b) on each body's centre of mass, N·s/m (our choices)."""

    airframe: Drag = Field(default=0.3, description=f"the quadrotor, {_DRAG}")
    links: Drag = Field(default=0.05, description=f"every link of the arm, {_DRAG}")
    payload: Drag = Field(default=0.5, description=f"the component, {_DRAG}")


class WindConfig(_Strict):
    """Wind acting on every body through its drag: constant + gusts + turbulence."""

    velocity: SpeedVec = Field(default=(0.0, 0.0, 0.0), description=f"constant wind, each in {_V}")
    gusts: list[GustConfig] = []
    turbulence: TurbulenceConfig = TurbulenceConfig()
    drag: DragConfig = DragConfig()

    @property
    def active(self) -> bool:
        return fault_table.wind_active(self)


class DisturbanceConfig(_Strict):
    """Which external forces act on the bodies: the built-in ``"wind"`` of ``[faults.wind]``,
    or a registered disturbance with its options (quadmanip.sim.faults.disturbance)."""

    kind: DisturbanceName = "wind"
    options: dict[str, Any] = Field(
        default={}, description="the disturbance's options (not for kind = 'wind')"
    )


class ActuatorFaultsConfig(_Strict):
    """Actuator limits imposed as a fault (override ``[robot]``'s when set)."""

    thrust_min: Thrust | None = Field(default=None, description=f"per-rotor lower bound, {_F}")
    thrust_max: Thrust | None = Field(default=None, description=f"per-rotor upper bound, {_F}")
    joint_torque_limit: Torque | None = Field(
        default=None, description=f"|u_α| bound, {span(0, FORCE_MAX, 'N·m', open_lo=True)}"
    )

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

    seed: Seed | None = Field(
        default=None, description="an integer in [-2^63, 2^64 - 1]; default: the scenario's seed"
    )
    edge_loss: list[EdgeLossConfig] = []
    message_delay: Time = Field(default=0.0, description=f"{_T}")
    drop_probability: Probability = Field(
        default=0.0, description="per message, per directed edge, in [0, 1]"
    )
    message_rate: EventRate = Field(default=50.0, description=(f"continuous runs, {_EVENTS}"))
    agent_failure: list[AgentFailureConfig] = []
    sensing: SensingConfig = SensingConfig()
    wind: WindConfig = WindConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    actuators: ActuatorFaultsConfig = ActuatorFaultsConfig()

    @property
    def noise_active(self) -> bool:
        return fault_table.noise_active(self)

    @property
    def disturbance_active(self) -> bool:
        """Whether external forces act: the wind, or any other registered disturbance."""
        return fault_table.disturbance_active(self)

    @property
    def messages_active(self) -> bool:
        """Whether messages are delayed or dropped (the consensus sees stale values)."""
        return fault_table.messages_active(self)

    @property
    def any_active(self) -> bool:
        """Whether any fault is configured (the fast path then defers to the reference one)."""
        return bool(
            self.edge_loss
            or self.messages_active
            or self.agent_failure
            or self.noise_active
            or self.sensing.range is not None
            or self.disturbance_active
            or self.actuators.active
        )


class Scenario(_Strict):
    """A complete closed-loop run of n aerial manipulators."""

    name: str
    description: str = ""
    # Python files that register parts (docs/extending.md), loaded before validation;
    # absolute once loaded (the loader resolves them against the scenario file's folder).
    plugins: list[str] = []
    duration: Duration = Field(description=f"simulated time, {_T_POS}")
    seed: Seed = Field(default=0, description="an integer in [-2^63, 2^64 - 1]")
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
    reference: ReferenceConfig = ReferenceConfig()  # a virtual leader (schema_transport.py)
    shape_changes: list[ShapeChangeConfig] = []  # δ(t): new shapes blended in, in time order
    plant: PlantSection = PlantConfig()  # native or MuJoCo (schema_plant.py, docs/mujoco.md)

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
                    cfg.topology,
                    len(self.agents),
                    cfg.weight,
                    adjacency=cfg.adjacency,
                    positions=positions,
                    k=cfg.k,
                    options=cfg.options,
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
