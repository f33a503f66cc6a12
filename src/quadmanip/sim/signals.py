"""What one evaluation of the closed loop logs besides the state, for all agents.

Plain data shared by the compiled fast path and the reference path, so that neither
imports the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadmanip.control.data import ControlOutput

__all__ = ["Actuation", "Signals"]


@dataclass
class Actuation:
    """What the actuators deliver for one desired generalised force, for all agents."""

    rotor_thrusts: np.ndarray  # (n, 4) after limits
    joint_torques: np.ndarray  # (n, p) after limits
    saturated: np.ndarray  # (n, 4) rotor at a limit
    joint_saturated: np.ndarray  # (n, p)


@dataclass
class Signals:
    """Everything logged besides the state, at one instant."""

    control: ControlOutput
    actuation: Actuation
