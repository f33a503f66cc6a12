"""The physical side of the loop: actuators with limits, then the dynamics (22)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadmanip.model import AerialManipulator
from quadmanip.model.actuation import RotorLimits
from quadmanip.sim.signals import Actuation

__all__ = ["Actuation", "Actuators", "accelerations"]


@dataclass(frozen=True)
class Actuators:
    """Rotor allocation (70) with thrust limits, and joint torque limits."""

    robot: AerialManipulator
    rotor_limits: RotorLimits
    joint_torque_limit: float | None = None

    def __call__(self, q: np.ndarray, u: np.ndarray) -> Actuation:
        thrusts, torques = self.robot.allocate(q, u)
        thrusts, sat = self.rotor_limits.clip(thrusts)
        if self.joint_torque_limit is not None:
            lim = self.joint_torque_limit
            clipped = np.clip(torques, -lim, lim)
            joint_sat = clipped != torques
            torques = clipped
        else:
            joint_sat = np.zeros(torques.shape, dtype=bool)
        return Actuation(thrusts, torques, sat, joint_sat)

    def force(self, q: np.ndarray, act: Actuation) -> np.ndarray:
        """The generalised force the actuators really apply at q, eq. (34)."""
        return self.robot.generalized_force(q, act.rotor_thrusts, act.joint_torques)


def accelerations(
    terms: tuple[np.ndarray, ...],
    qd: np.ndarray,
    force: np.ndarray,
    external: np.ndarray | None = None,
) -> np.ndarray:
    """q̈ = M⁻¹ (u + u_ext − C q̇ − G) for all agents, eq. (22)."""
    mass, cor, grav = terms
    rhs = force - np.einsum("nij,nj->ni", cor, qd) - grav
    if external is not None:
        rhs = rhs + external
    return np.linalg.solve(mass, rhs[..., None])[..., 0]
