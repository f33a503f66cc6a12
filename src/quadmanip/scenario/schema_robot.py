"""The ``[robot]`` fields of issue 15: a robot from a URDF file and its rotor layout.

Mixed into :class:`quadmanip.scenario.schema.RobotConfig`; read by
:mod:`quadmanip.scenario.robot_file` (path resolution, the spec, the checks).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from quadmanip.scenario.bounds import GAIN_MAX, LENGTH_MAX, Gain, Length, span

__all__ = ["RobotSource"]


class RobotSource(BaseModel):
    """A URDF robot (instead of the preset) and any rotor layout (docs/model.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)

    urdf: str | None = Field(
        default=None, description="URDF file of the robot (relative to the scenario file)"
    )
    component_link: str | None = Field(
        default=None, description="the URDF's fixed link that is the grasped component"
    )
    rotors: Literal["+", "x", "hex", "hex-tilted"] | None = Field(
        default=None, description="rotor layout (default: the preset's, '+' for a URDF)"
    )
    arm_length: Length | None = Field(
        default=None,
        description=f"rotor arm length d (needed with urdf), {span(0, LENGTH_MAX, 'm')}",
    )
    drag_factor: Gain | None = Field(
        default=None,
        description=f"rotor drag torque c per newton of thrust, {span(0, GAIN_MAX, 'm')}",
    )
