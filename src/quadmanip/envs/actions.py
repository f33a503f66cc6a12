"""From an agent's action in [−1, 1] to its rotor thrusts and joint torques (docs/rl.md).

Three modes (``action_mode``), each an action of fixed length per agent:

* "residual" (6 + p): Δu = [Δu_f; Δu_τ; Δu_α] on the paper's law's generalised force u
  (eq. 34's coordinates). Δu_f and Δu_α enter where the law takes its neighbours' input
  w = [w_f; w_α] (u_f = … + w_f, eq. 45/76, before the desired attitude φ_d is computed
  from u_f, so the airframe tilts to realise a horizontal Δu_f; u_α = … + w_α, eq. 72/78);
  Δu_τ is added to u_τ before the allocation (70). u is then allocated and limited as the
  law's own, so a zero action is the paper's law;
* "force" (6 + p): the desired generalised force itself, u = G(q) + Δu (G of eq. 32:
  zero action holds the robot's weight), then (70) and the limits;
* "actuators" (R + p): rotor thrusts F = F_hover + ΔF and joint torques τ, then limits.

Δ = scale × action × the robot's unit: W/4 (N) on x, y, z and each rotor, (W/4)·d (N·m)
on φ, θ, ψ and each joint, W the robot's weight (its hover thrusts' sum), d its arm length.
The limits are the scenario's (rotor thrust_min/max, joint_torque_limit), as the kernels
apply them; the allocation is the model's (:meth:`AerialManipulator.allocate`, eq. 70).
"""

from __future__ import annotations

import numpy as np

from quadmanip.model import AerialManipulator
from quadmanip.model.actuation import RotorLimits
from quadmanip.sim.signals import Actuation, Signals
from quadmanip.sim.spec import RunSpec

__all__ = ["Actuator"]


class Actuator:
    """Actions → :class:`~quadmanip.sim.signals.Actuation` for every agent of every world."""

    def __init__(self, run: RunSpec, mode: str, scale: float) -> None:
        self.mode = mode
        self.robot = robot = AerialManipulator(run.spec)
        self.n_dof = k = robot.n_dof
        self.p = p = robot.n_joints
        self.rotors = robot.n_rotors
        self.hover = np.asarray(robot.hover_thrusts(), dtype=float)
        unit = float(self.hover.sum()) / 4.0
        arm = unit * run.spec.quadrotor.arm_length
        if mode == "actuators":
            self.size = self.rotors + p
            self.unit = np.concatenate([np.full(self.rotors, unit), np.full(p, arm)])
        else:
            self.size = k
            self.unit = np.concatenate([np.full(3, unit), np.full(3 + p, arm)])
        self.unit = scale * self.unit
        self.limits = RotorLimits(*run.thrust_limits)
        self.torque_limit = np.inf if run.torque_limit is None else float(run.torque_limit)

    def messages(self, actions: np.ndarray) -> np.ndarray:
        """The residual's part that joins the law's input w: [Δu_f; Δu_α], (N, 3 + p)."""
        delta = actions * self.unit
        return np.concatenate([delta[:, 0:3], delta[:, 6:]], axis=1)

    def __call__(self, x: np.ndarray, signals: Signals | None, actions: np.ndarray) -> Actuation:
        """The held command for the period from the state x (N, 2k), the law's signals at x
        (residual mode) and the actions (N, size)."""
        k, q = self.n_dof, x[:, : self.n_dof]
        delta = actions * self.unit
        with np.errstate(all="ignore"):
            if self.mode == "actuators":
                raw, torque = self.hover + delta[:, : self.rotors], delta[:, self.rotors :]
            else:
                if self.mode == "residual":  # Δu_f, Δu_α are in u already (messages)
                    assert signals is not None
                    u = np.array(signals.control.u, dtype=float)
                    u[:, 3:6] += delta[:, 3:6]
                else:
                    u = self.robot.gravity_vector(q) + delta
                raw, torque = self.robot.allocate(q, u[:, :k])
        thrusts, saturated = self.limits.clip(raw)
        torques = np.clip(torque, -self.torque_limit, self.torque_limit)
        return Actuation(
            np.ascontiguousarray(thrusts),
            np.ascontiguousarray(torques),
            saturated,
            torques != torque,
        )
