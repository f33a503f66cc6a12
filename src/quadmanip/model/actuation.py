"""Rotor thrusts ↔ generalised forces: eqs. (34)-(35) and their inverse (70).

Rotors in '+' layout: 1 at +x, 2 at +y, 3 at −x, 4 at −y, each at distance d, thrust
along body z. Body torque τ_b = [d(F2−F4), d(F3−F1), c(F1−F2+F3−F4)]; the generalised
force is u_p = R_b e3 ΣF and u_φ = Qᵀ τ_b (eq. 34 with Q mapping to the body frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadmanip.model.rotations import body_z_axis, euler_rate_matrix, rotation_body
from quadmanip.model.shapes import batched


def mixer_matrix(arm_length: float, drag_factor: float) -> np.ndarray:
    """Ω of eq. (35): body force (3) and torque (3) from the four rotor thrusts."""
    d, c = arm_length, drag_factor
    return np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0, 1.0],
            [0.0, d, 0.0, -d],
            [-d, 0.0, d, 0.0],
            [c, -c, c, -c],
        ]
    )


def generalized_force(
    q: np.ndarray, rotor_thrusts: np.ndarray, joint_torques: np.ndarray, mixer: np.ndarray
) -> np.ndarray:
    """u = [R_b Ω_f F; Qᵀ Ω_τ F; u_α] of eq. (34); broadcast over leading axes."""
    q, thrusts, torques = batched(
        [np.asarray(a, dtype=float) for a in (q, rotor_thrusts, joint_torques)],
        ["q", "rotor_thrusts", "joint_torques"],
    )
    wrench = thrusts @ mixer.T  # [..., 6] body force/torque
    euler = q[..., 3:6]
    u_p = np.einsum("...ij,...j->...i", rotation_body(euler), wrench[..., 0:3])
    u_phi = np.einsum("...ji,...j->...i", euler_rate_matrix(euler), wrench[..., 3:6])
    return np.concatenate([u_p, u_phi, torques], axis=-1)


def allocate(q: np.ndarray, u: np.ndarray, mixer_pinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (70): F = Ω⁺ [R_b⁻¹ u_f; Q⁻ᵀ u_τ]; the joint torques pass through.

    Ω's first two rows are zero, so Ω⁺ keeps only the body-z part of R_bᵀ u_f: the total
    thrust is u_f·(R_b e3), not ‖u_f‖ (errata 10).
    """
    q, u = batched([np.asarray(q, dtype=float), np.asarray(u, dtype=float)], ["q", "u"])
    euler = q[..., 3:6]
    force_body = np.einsum("...ji,...j->...i", rotation_body(euler), u[..., 0:3])
    torque_body = np.linalg.solve(np.swapaxes(euler_rate_matrix(euler), -1, -2), u[..., 3:6, None])[
        ..., 0
    ]
    wrench = np.concatenate([force_body, torque_body], axis=-1)
    return wrench @ mixer_pinv.T, u[..., 6:].copy()  # never a view of the caller's u


def total_thrust(euler: np.ndarray, force: np.ndarray) -> np.ndarray:
    """The realisable part of a desired force: its projection on the body z axis."""
    return np.einsum("...i,...i->...", body_z_axis(euler), force)


@dataclass(frozen=True)
class RotorLimits:
    """Per-rotor thrust bounds in newtons (``None``: unbounded on that side)."""

    low: float | None = None
    high: float | None = None

    @property
    def active(self) -> bool:
        return self.low is not None or self.high is not None

    def clip(self, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clipped thrusts and a boolean mask of the rotors that saturated."""
        lo = -np.inf if self.low is None else self.low
        hi = np.inf if self.high is None else self.high
        clipped = np.clip(thrusts, lo, hi)
        return clipped, clipped != thrusts
