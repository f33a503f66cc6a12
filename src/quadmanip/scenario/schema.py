"""The typed Scenario: everything one closed-loop run needs, validated field by field.

Scenarios are written in TOML (see ``builtin/*.toml``); :func:`quadmanip.scenario.load_scenario`
turns a file into a :class:`Scenario`. Unknown keys are errors, never ignored.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
PositiveVec3 = tuple[Positive, Positive, Positive]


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


class OutputConfig(_Strict):
    """What is logged and written."""

    sample_dt: Positive = 0.02  # logging period in s
    figures: bool = True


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

    @field_validator("name")
    @classmethod
    def _name_not_empty(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("must not be empty")
        return value

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def velocity_graph_or_default(self) -> GraphConfig:
        return self.velocity_graph if self.velocity_graph is not None else self.graph
