"""A team: n identical robots, their controller and actuators, and the state layout.

The closed-loop state of agent i is ``[q, q̇, z_φ, z_v]``: z_φ (3) is the filter state of
φ_d that gives φ̇_d in continuous runs (``desired_rate = "filtered"``), z_v (n_dof) the
filter state of q̇ that estimates q̈ for the full law (45)/(64)/(72). Both are absent
when not needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from oracle.plant import Actuation, Actuators, accelerations
from oracle.scheme import DistributedController
from quadmanip.model import AerialManipulator
from quadmanip.sim.signals import Signals

__all__ = ["Signals", "Team"]


@dataclass
class Team:
    robot: AerialManipulator
    controller: DistributedController
    actuators: Actuators
    n: int
    filtered_rate: bool  # φ̇_d from a filter state (continuous) / previous sample (sampled)
    estimate_acc: bool  # full law: q̈ from a filter of q̇
    tau: float  # filter time constant, s
    faults: Any = None  # quadmanip.sim.faults.FaultModel, or None: the nominal loop

    @property
    def n_dof(self) -> int:
        return self.robot.n_dof

    @property
    def width(self) -> int:
        """Columns of the per-agent state."""
        return (
            2 * self.n_dof
            + (3 if self.filtered_rate else 0)
            + (self.n_dof if self.estimate_acc else 0)
        )

    def split(
        self, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(q, q̇, z_φ or None, z_v or None) views of an (n, width) state."""
        k = self.n_dof
        q, qd = x[:, :k], x[:, k : 2 * k]
        col = 2 * k
        z_phi = z_v = None
        if self.filtered_rate:
            z_phi = x[:, col : col + 3]
            col += 3
        if self.estimate_acc:
            z_v = x[:, col : col + k]
        return q, qd, z_phi, z_v

    def initial_state(self, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        """State at t = 0 with filters at rest on their inputs (no start-up kick)."""
        parts = [q0, qd0]
        if self.filtered_rate:
            terms = self.robot.dynamics_terms(q0, qd0)
            acc = None
            out = self.controller(0.0, q0, qd0, terms, None, self.tau, acc)
            parts.append(out.euler_desired)
        if self.estimate_acc:
            parts.append(qd0)
        return np.concatenate(parts, axis=1)

    def control(
        self,
        t: float,
        x: np.ndarray,
        terms: tuple[np.ndarray, ...],
        euler_memory: np.ndarray | None = None,
        memory_time: float | None = None,
        acc: np.ndarray | None = None,
    ) -> Signals:
        q, qd, z_phi, z_v = self.split(x)
        if euler_memory is None and z_phi is not None:
            euler_memory = z_phi
        if acc is None and z_v is not None:
            acc = (qd - z_v) / self.tau
        if self.faults is not None:
            return self.faults.control(
                self, t, x, terms, euler_memory, memory_time or self.tau, acc
            )
        out = self.controller(t, q, qd, terms, euler_memory, memory_time or self.tau, acc)
        return Signals(out, self.actuators(q, out.u))

    def derivative(self, t: float, x: np.ndarray) -> tuple[np.ndarray, Signals]:
        """ẋ of the continuous closed loop, and the signals at (t, x)."""
        q, qd, z_phi, z_v = self.split(x)
        terms = self.robot.dynamics_terms(q, qd)
        sig = self.control(t, x, terms)
        wind = self.faults.external_force(t, q, qd) if self.faults is not None else None
        qdd = accelerations(terms, qd, self.actuators.force(q, sig.actuation), wind)
        parts = [qd, qdd]
        if z_phi is not None:
            parts.append((sig.control.euler_desired - z_phi) / self.tau)
        if z_v is not None:
            parts.append((qd - z_v) / self.tau)
        return np.concatenate(parts, axis=1), sig

    def plant_derivative(self, x: np.ndarray, act: Actuation, t: float = 0.0) -> np.ndarray:
        """ẋ of the plant alone under held actuator commands (sampled-data control) at t."""
        q, qd, _, _ = self.split(x)
        terms = self.robot.dynamics_terms(q, qd)
        wind = self.faults.external_force(t, q, qd) if self.faults is not None else None
        qdd = accelerations(terms, qd, self.actuators.force(q, act), wind)
        out = np.zeros_like(x)
        out[:, : self.n_dof] = qd
        out[:, self.n_dof : 2 * self.n_dof] = qdd
        return out
