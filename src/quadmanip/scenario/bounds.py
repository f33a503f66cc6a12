"""The physically and numerically meaningful range of every number a scenario holds.

The schema (:mod:`quadmanip.scenario.schema`) types each numeric field with one of the
bounded types below, so 1e308, nan and inf are refused field by field, with the bound in
the message, before anything is built: a run never starts from a number that makes it
diverge at t = 0 or overflow its time grid. The bounds are generous (a scenario of
any real team is far inside them) and each is stated in the field's description.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field

LENGTH_MAX = 1e4  # m: positions, offsets, radii, sensing range, correlation length
SPEED_MAX = 1e3  # m/s: initial velocities, wind, gusts, turbulence
ANGLE_MAX = 4.0 * math.pi  # rad: Euler angles and joint angles (two turns either way)
NOISE_ANGLE_MAX = math.pi  # rad: σ of attitude noise
TIME_MAX = 1e6  # s: durations, switch and fault times, time constants, delays
STEP_MIN = 1e-6  # s: the shortest solver step, plant step or logging period
RATE_MAX = 1e6  # Hz: control rate (a period of 1 µs)
EVENT_RATE_MAX = 1e5  # Hz: message and noise rates
GAIN_MAX = 1e6  # the controller's gains, graph weights and adjacency entries
FORCE_MAX = 1e5  # N per rotor; also the joint torque bound, N·m
DRAG_MAX = 1e4  # N·s/m
RTOL_MAX = 0.1
ATOL_MAX = 1.0
SEED_MIN, SEED_MAX = -(2**63), 2**64 - 1


Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-LENGTH_MAX, le=LENGTH_MAX, allow_inf_nan=False)]
Length = Annotated[float, Field(gt=0, le=LENGTH_MAX, allow_inf_nan=False)]
LengthOrZero = Annotated[float, Field(ge=0, le=LENGTH_MAX, allow_inf_nan=False)]
Speed = Annotated[float, Field(ge=-SPEED_MAX, le=SPEED_MAX, allow_inf_nan=False)]
SpeedOrZero = Annotated[float, Field(ge=0, le=SPEED_MAX, allow_inf_nan=False)]
Angle = Annotated[float, Field(ge=-ANGLE_MAX, le=ANGLE_MAX, allow_inf_nan=False)]
NoiseAngle = Annotated[float, Field(ge=0, le=NOISE_ANGLE_MAX, allow_inf_nan=False)]
Duration = Annotated[float, Field(gt=0, le=TIME_MAX, allow_inf_nan=False)]
Time = Annotated[float, Field(ge=0, le=TIME_MAX, allow_inf_nan=False)]
Step = Annotated[float, Field(ge=STEP_MIN, le=TIME_MAX, allow_inf_nan=False)]
Rate = Annotated[float, Field(gt=0, le=RATE_MAX, allow_inf_nan=False)]
EventRate = Annotated[float, Field(gt=0, le=EVENT_RATE_MAX, allow_inf_nan=False)]
Gain = Annotated[float, Field(gt=0, le=GAIN_MAX, allow_inf_nan=False)]
GainOrZero = Annotated[float, Field(ge=0, le=GAIN_MAX, allow_inf_nan=False)]
# adjacency entries: no lower bound here, the graph refuses < 0 with its own message
Weight = Annotated[float, Field(le=GAIN_MAX, allow_inf_nan=False)]
Thrust = Annotated[float, Field(ge=-FORCE_MAX, le=FORCE_MAX, allow_inf_nan=False)]
Torque = Annotated[float, Field(gt=0, le=FORCE_MAX, allow_inf_nan=False)]
Drag = Annotated[float, Field(ge=0, le=DRAG_MAX, allow_inf_nan=False)]
Probability = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
RelTol = Annotated[float, Field(gt=0, le=RTOL_MAX, allow_inf_nan=False)]
AbsTol = Annotated[float, Field(gt=0, le=ATOL_MAX, allow_inf_nan=False)]
Seed = Annotated[int, Field(ge=SEED_MIN, le=SEED_MAX)]

PositionVec = tuple[Coordinate, Coordinate, Coordinate]
SpeedVec = tuple[Speed, Speed, Speed]
AngleVec = tuple[Angle, Angle, Angle]
GainVec = tuple[Gain, Gain, Gain]


def span(lo: float, hi: float, unit: str = "", *, open_lo: bool = False) -> str:
    """The range as it reads in a description: "(0, 1e+06] s"."""
    text = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
    return f"{text} {unit}".rstrip()
