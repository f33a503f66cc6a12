"""The scenario's transport sections: ``[reference]`` and ``[[shape_changes]]`` (issue 14).

``[reference]`` gives the formation's centre a virtual leader (control/trajectory.py):
hold a point (``kind = "hover"``) or follow waypoints with a minimum-jerk time law at most
``speed`` m/s (``kind = "waypoints"``); only the ``pinned`` agents know it, the others
learn it through graph A (docs/transport.md). ``[[shape_changes]]`` blend the offsets δ
into a new shape from ``time`` over ``duration`` seconds.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from quadmanip.scenario.bounds import (
    GAIN_MAX,
    LENGTH_MAX,
    SPEED_MAX,
    TIME_MAX,
    Duration,
    GainOrZero,
    PositionVec,
    Time,
    span,
)

__all__ = ["ReferenceConfig", "ShapeChangeConfig"]

#: an agent's index; the loader checks it against the team size (scenario/checks_transport.py)
AgentIndex = Annotated[int, Field(ge=0, le=10**9)]
_L = span(-LENGTH_MAX, LENGTH_MAX, "m")
_T = span(0, TIME_MAX, "s")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class ReferenceConfig(_Section):
    """A virtual leader for the formation's centre c = mean_i(p_i − δ_i) (none by default)."""

    kind: Literal["none", "hover", "waypoints"] = "none"
    point: PositionVec | None = Field(default=None, description=f"kind = 'hover': [x, y, z], {_L}")
    waypoints: list[PositionVec] | None = Field(
        default=None, description=f"kind = 'waypoints': [[x, y, z], …] in order, each in {_L}"
    )
    speed: float = Field(
        default=1.0,
        gt=0,
        le=SPEED_MAX,
        allow_inf_nan=False,
        description=f"peak speed of each segment, {span(0, SPEED_MAX, 'm/s', open_lo=True)}",
    )
    start_time: Time = Field(default=0.0, description=f"when the leader starts moving, {_T}")
    dwell: Time = Field(default=0.0, description=f"held at each waypoint reached, {_T}")
    closed: bool = False  # return to the first waypoint and repeat
    pinned: list[AgentIndex] = Field(
        default=[0],
        min_length=1,
        description="the agents that know the reference, each in [0, n - 1] (0-based)",
    )
    gain: GainOrZero | None = Field(
        default=None,
        description=f"position pinning gain, {span(0, GAIN_MAX)}; default graph.weight",
    )
    ramp: Time = Field(
        default=0.0,
        description=f"the pinning gains rise smoothly from 0 over this time, {_T}; 0: a step",
    )
    velocity_gain: GainOrZero | None = Field(
        default=None,
        description=f"velocity pinning gain, {span(0, GAIN_MAX)}; default graph B's weight",
    )

    @property
    def active(self) -> bool:
        return self.kind != "none"

    @model_validator(mode="after")
    def _points_given(self) -> ReferenceConfig:
        if self.kind == "hover" and self.point is None:
            raise ValueError("kind = 'hover' needs point = [x, y, z]")
        if self.kind == "waypoints" and not self.waypoints:
            raise ValueError("kind = 'waypoints' needs waypoints = [[x, y, z], …]")
        return self


class ShapeChangeConfig(_Section):
    """From ``time``, blend the offsets into ``offsets`` (one per agent) over ``duration``."""

    time: Time = Field(description=f"when the change starts, {_T}")
    duration: Duration = Field(description=f"how long the blend takes, {_T}")
    offsets: list[PositionVec] = Field(description=f"the new δ_i, one per agent, each in {_L}")
