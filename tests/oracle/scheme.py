"""The distributed scheme of Sec. 4: position (45)/(76), attitude (64)/(77), arm (72)/(78).

:class:`DistributedController` is built once from its gains and graphs and then called
like a function on the batched state of all agents. Each agent's law uses only what that
agent may know: its own state and model, its graph neighbours' messages (Laplacian and
adjacency products) and the positions of agents inside R (the avoidance callable).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oracle.attitude import attitude_torque, desired_attitude, sliding_reference
from oracle.manipulator import arm_torque
from oracle.position import (
    consensus_force,
    position_force,
    velocity_consensus_force,
)
from quadmanip.control.data import ControlOutput, Gains
from quadmanip.control.references import JointReference, SoftStart


@dataclass
class DistributedController:
    """The composed laws for n agents: ``law`` "simplified" (76)-(78) or "full" (45)/(64)/(72)."""

    gains: Gains
    position_laplacian: np.ndarray  # L_A
    velocity_laplacian: np.ndarray  # L_B
    arm_adjacency: np.ndarray  # 0/1 neighbours for the K²_α coupling
    offsets: np.ndarray  # δ, (n, 3)
    avoidance: Callable[[np.ndarray], np.ndarray] | None  # positions -> Σ_j ∂V_ij/∂p_i
    joint_reference: JointReference
    soft_start: SoftStart
    law: str = "simplified"
    attitude_feedforward: bool = False

    def desired_force(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        terms: tuple[np.ndarray, ...],
        acc: np.ndarray | None = None,
    ) -> np.ndarray:
        """u_f of (76), or of (45) when ``acc`` (estimated q̈) is given for the full law."""
        mass, cor, grav = terms
        p_ = slice(0, 3)
        coupling = np.einsum("nij,nj->ni", cor[:, p_, 3:], qd[:, 3:])
        if acc is not None:
            coupling = coupling + np.einsum("nij,nj->ni", mass[:, p_, 3:], acc[:, 3:])
        positions, velocities = q[:, p_], qd[:, p_]
        grad = self.avoidance(positions) if self.avoidance is not None else np.zeros_like(positions)
        scale = self.soft_start(t)
        return position_force(
            coupling=coupling,
            gravity=grav[:, p_],
            avoidance_gradient=grad,
            consensus=scale * consensus_force(self.position_laplacian, positions, self.offsets),
            velocity_consensus=velocity_consensus_force(self.velocity_laplacian, velocities),
            velocities=velocities,
            k_p=self.gains.k_p,
        )

    def __call__(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        terms: tuple[np.ndarray, ...],
        euler_memory: np.ndarray | None,
        memory_time: float,
        acc: np.ndarray | None = None,
    ) -> ControlOutput:
        """Evaluate every law for all agents.

        ``terms`` = (M, C, G) at (q, q̇). (64) needs φ̇_d, which nothing can measure
        (errata 9): it is taken as (φ_d − z)/τ, where z is a first-order low-pass filter
        state of φ_d with time constant τ (a "dirty derivative"; continuous runs integrate
        it, sampled runs discretise it exactly); ``euler_memory`` None means φ̇_d = 0.
        A plain backward difference of φ_d between samples is not used: φ_d depends on
        φ̇ through C12 φ̇, and differencing it at 2 kHz flips Example 2 within 0.6 s.
        ``acc`` is the estimated q̈ for the full law.
        """
        mass, cor, grav = terms
        full = self.law == "full" and acc is not None
        acc_ = acc if acc is not None else np.zeros_like(qd)
        g = self.gains
        u_f = self.desired_force(t, q, qd, terms, acc if full else None)
        euler, euler_rate = q[:, 3:6], qd[:, 3:6]
        euler_d = desired_attitude(u_f, euler[:, 2])
        if euler_memory is None:
            euler_desired_rate = np.zeros_like(euler_d)
        else:
            euler_desired_rate = (euler_d - euler_memory) / memory_time

        # attitude, (63)-(64)/(77)
        ref_rate, ref_acc, s_phi = sliding_reference(
            euler - euler_d,
            euler_rate,
            euler_desired_rate,
            g.lambda_phi,
            self.attitude_feedforward,
        )
        coupling_phi = np.einsum("nij,nj->ni", cor[:, 3:6, 0:3], qd[:, 0:3])
        coupling_phi += np.einsum("nij,nj->ni", cor[:, 3:6, 6:], qd[:, 6:])
        if full:
            coupling_phi += np.einsum("nij,nj->ni", mass[:, 3:6, 0:3], acc_[:, 0:3])
            coupling_phi += np.einsum("nij,nj->ni", mass[:, 3:6, 6:], acc_[:, 6:])
        u_tau = attitude_torque(
            coupling=coupling_phi,
            gravity=grav[:, 3:6],
            inertia=mass[:, 3:6, 3:6],
            coriolis=cor[:, 3:6, 3:6],
            ref_rate=ref_rate,
            ref_acc=ref_acc,
            sliding=s_phi,
            k_phi=g.k_phi,
        )

        # manipulators, (71)-(72)/(78)
        alpha_d, alpha_d_rate = self.joint_reference(t)
        alpha, alpha_rate = q[:, 6:], qd[:, 6:]
        a_ref_rate, a_ref_acc, s_alpha = sliding_reference(
            alpha - alpha_d, alpha_rate, alpha_d_rate, g.lambda_alpha, True
        )
        coupling_a = np.einsum("nij,nj->ni", cor[:, 6:, 0:6], qd[:, 0:6])
        if full:
            coupling_a += np.einsum("nij,nj->ni", mass[:, 6:, 0:6], acc_[:, 0:6])
        u_alpha = arm_torque(
            coupling=coupling_a,
            gravity=grav[:, 6:],
            inertia=mass[:, 6:, 6:],
            coriolis=cor[:, 6:, 6:],
            ref_rate=a_ref_rate,
            ref_acc=a_ref_acc,
            sliding=s_alpha,
            neighbours=self.arm_adjacency,
            k1=g.k_alpha1,
            k2=g.k_alpha2,
        )
        return ControlOutput(
            u=np.concatenate([u_f, u_tau, u_alpha], axis=1),
            euler_desired=euler_d,
            joint_targets=np.broadcast_to(alpha_d, alpha.shape).copy(),
        )
