"""Attitude loop of Sec. 4.2: desired roll/pitch from u_f, then the sliding law (63)-(64), (77).

The paper's (61)-(62) swap roll and pitch for its own R_b = Rz Rx Ry (errata 7). With
b3 = u_f/‖u_f‖ = R_b e3, the correct inverse is

    θ_d = arcsin((u_x cos ψ + u_y sin ψ)/‖u_f‖),   φ_d = atan2(u_x sin ψ − u_y cos ψ, u_z),

with ψ_d = 0 (Remark 4.1).
"""

from __future__ import annotations

import numpy as np


def desired_attitude(force: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """[φ_d, θ_d, ψ_d = 0] whose body z axis points along ``force`` at the current yaw."""
    ux, uy, uz = force[..., 0], force[..., 1], force[..., 2]
    norm = np.linalg.norm(force, axis=-1)
    cp, sp = np.cos(yaw), np.sin(yaw)
    safe = np.where(norm > 0.0, norm, 1.0)
    theta_d = np.arcsin(np.clip((ux * cp + uy * sp) / safe, -1.0, 1.0))
    phi_d = np.arctan2(ux * sp - uy * cp, uz)
    return np.stack([phi_d, theta_d, np.zeros_like(phi_d)], axis=-1)


def sliding_reference(
    error: np.ndarray,
    rate: np.ndarray,
    desired_rate: np.ndarray,
    gain: np.ndarray,
    feedforward: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ẋ_r, ẍ_r, s) of (63)/(71): ẋ_r = −Λ(x − x_d) [+ ẋ_d], ẍ_r = −Λ(ẋ − ẋ_d), s = ẋ − ẋ_r.

    ``error`` is x − x_d and ``rate`` is ẋ. With ``feedforward`` the reference velocity
    carries ẋ_d, which Theorem 4.3 needs for a moving x_d (errata 13).
    """
    ref_rate = -gain * error
    if feedforward:
        ref_rate = ref_rate + desired_rate
    ref_acc = -gain * (rate - desired_rate)
    return ref_rate, ref_acc, rate - ref_rate


def sliding_torque(
    *,
    coupling: np.ndarray,
    gravity: np.ndarray,
    inertia: np.ndarray,
    coriolis: np.ndarray,
    ref_rate: np.ndarray,
    ref_acc: np.ndarray,
    sliding: np.ndarray,
    gain: np.ndarray,
) -> np.ndarray:
    """coupling + G + M ẍ_r + C ẋ_r − K s: the sliding law shared by (64)/(77) and (72)/(78)."""
    return (
        coupling
        + gravity
        + np.einsum("nij,nj->ni", inertia, ref_acc)
        + np.einsum("nij,nj->ni", coriolis, ref_rate)
        - gain * sliding
    )


def attitude_torque(
    *,
    coupling: np.ndarray,
    gravity: np.ndarray,
    inertia: np.ndarray,
    coriolis: np.ndarray,
    ref_rate: np.ndarray,
    ref_acc: np.ndarray,
    sliding: np.ndarray,
    k_phi: np.ndarray,
) -> np.ndarray:
    """u_τ of (77) (or (64) with the inertial terms in ``coupling``), shape (n, 3).

    u_τ = coupling + G2 + M22 φ̈_r + C22 φ̇_r − K_φ s_φ, coupling = C21 ṗ + C23 α̇ [+ M21 p̈ + M23 α̈].
    """
    return sliding_torque(
        coupling=coupling,
        gravity=gravity,
        inertia=inertia,
        coriolis=coriolis,
        ref_rate=ref_rate,
        ref_acc=ref_acc,
        sliding=sliding,
        gain=k_phi,
    )
