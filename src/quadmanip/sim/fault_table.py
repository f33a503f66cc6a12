"""The ``[faults]`` table as plain frozen data: what the fault stages read (issue 11).

The simulator holds no pydantic object: :func:`quadmanip.scenario.build.run_spec` turns
the validated ``[faults]`` section into a :class:`FaultTable` once (:meth:`FaultTable.of`,
which reads any object with the section's attributes, field by field), and the stages
(:mod:`quadmanip.sim.faults`, :mod:`quadmanip.sim.fast.faults`) read it by attribute. Units
and meanings are the scenario schema's (docs/robustness.md); ``active`` and the
``*_active`` properties answer the same questions as the schema's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = [
    "disturbance_active",
    "messages_active",
    "noise_active",
    "wind_active",
    "AgentFailure",
    "DisturbanceChoice",
    "Drag",
    "EdgeLoss",
    "FaultTable",
    "Gust",
    "SensingTable",
    "Turbulence",
    "WindTable",
]

Vector = tuple[float, float, float]


def _vector(value: Any) -> Vector:
    x, y, z = (float(v) for v in value)
    return (x, y, z)


def wind_active(wind: Any) -> bool:
    """Whether a wind table (this one or the schema's ``[faults.wind]``) blows at all."""
    return (
        any(v != 0.0 for v in wind.velocity)
        or any(any(v != 0.0 for v in g.velocity) for g in wind.gusts)
        or wind.turbulence.intensity > 0.0
    )


def noise_active(faults: Any) -> bool:
    """Whether any sensing noise is set (a fault table or the schema's ``[faults]``)."""
    s = faults.sensing
    return s.position_noise > 0.0 or s.velocity_noise > 0.0 or s.attitude_noise > 0.0


def disturbance_active(faults: Any) -> bool:
    """Whether external forces act: the wind, or any other registered disturbance."""
    return faults.wind.active if faults.disturbance.kind == "wind" else True


def messages_active(faults: Any) -> bool:
    """Whether messages are delayed or dropped (the consensus sees stale values)."""
    return faults.message_delay > 0.0 or faults.drop_probability > 0.0


@dataclass(frozen=True)
class EdgeLoss:
    """Link (i, j) down from ``time`` (s) on ``graphs`` ("both", "position", "velocity")."""

    edge: tuple[int, int]
    time: float = 0.0
    graphs: str = "both"


@dataclass(frozen=True)
class AgentFailure:
    """Agent ``agent`` fails at ``time`` (s) and then ``mode`` = "hover" or "fall"."""

    agent: int
    time: float
    mode: str = "hover"


@dataclass(frozen=True)
class SensingTable:
    """Noise σ on p (m), ṗ (m/s), φ θ ψ (rad), knots per s, and the sensing range (m)."""

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    attitude_noise: float = 0.0
    noise_rate: float = 50.0
    range: float | None = None


@dataclass(frozen=True)
class Gust:
    """A "1 − cos" gust from ``time`` for ``duration`` (s), peak ``velocity`` (m/s)."""

    time: float
    duration: float
    velocity: Vector


@dataclass(frozen=True)
class Turbulence:
    """Dryden turbulence: σ per axis (m/s), correlation time (s) and length (m)."""

    intensity: float = 0.0
    correlation_time: float = 2.0
    correlation_length: float = 10.0
    components: int = 48


@dataclass(frozen=True)
class Drag:
    """Linear drag coefficients (N·s/m) of the airframe, each link and the payload."""

    airframe: float = 0.3
    links: float = 0.05
    payload: float = 0.5


@dataclass(frozen=True)
class WindTable:
    """``[faults.wind]``: constant wind (m/s), gusts, turbulence and the drag."""

    velocity: Vector = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    turbulence: Turbulence = field(default_factory=Turbulence)
    drag: Drag = field(default_factory=Drag)

    @property
    def active(self) -> bool:
        return wind_active(self)


@dataclass(frozen=True)
class DisturbanceChoice:
    """``[faults.disturbance]``: the registered disturbance's name and its options."""

    kind: str = "wind"
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class FaultTable:
    """The ``[faults]`` table the stages read (the seed and limits are resolved apart)."""

    edge_loss: tuple[EdgeLoss, ...] = ()
    message_delay: float = 0.0
    drop_probability: float = 0.0
    message_rate: float = 50.0
    agent_failure: tuple[AgentFailure, ...] = ()
    sensing: SensingTable = field(default_factory=SensingTable)
    wind: WindTable = field(default_factory=WindTable)
    disturbance: DisturbanceChoice = field(default_factory=DisturbanceChoice)

    @property
    def noise_active(self) -> bool:
        return noise_active(self)

    @property
    def disturbance_active(self) -> bool:
        return disturbance_active(self)

    @property
    def messages_active(self) -> bool:
        return messages_active(self)

    @classmethod
    def of(cls, section: Any) -> FaultTable:
        """The plain table of a validated ``[faults]`` section (read by attribute)."""
        s, w, d = section.sensing, section.wind, section.disturbance
        turb, drag = w.turbulence, w.drag
        return cls(
            edge_loss=tuple(
                EdgeLoss((int(e.edge[0]), int(e.edge[1])), float(e.time), str(e.graphs))
                for e in section.edge_loss
            ),
            message_delay=float(section.message_delay),
            drop_probability=float(section.drop_probability),
            message_rate=float(section.message_rate),
            agent_failure=tuple(
                AgentFailure(int(f.agent), float(f.time), str(f.mode))
                for f in section.agent_failure
            ),
            sensing=SensingTable(
                float(s.position_noise),
                float(s.velocity_noise),
                float(s.attitude_noise),
                float(s.noise_rate),
                None if s.range is None else float(s.range),
            ),
            wind=WindTable(
                _vector(w.velocity),
                tuple(Gust(float(g.time), float(g.duration), _vector(g.velocity)) for g in w.gusts),
                Turbulence(
                    float(turb.intensity),
                    float(turb.correlation_time),
                    float(turb.correlation_length),
                    int(turb.components),
                ),
                Drag(float(drag.airframe), float(drag.links), float(drag.payload)),
            ),
            disturbance=DisturbanceChoice(str(d.kind), MappingProxyType(dict(d.options))),
        )
