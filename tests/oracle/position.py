"""Position loop of Sec. 4.1: formation consensus with collision avoidance, eqs. (45), (76).

    u_f,i = [M12 φ̈ + M13 α̈]_full + C12 φ̇ + C13 α̇ + G1 − Σ_j ∂V_ij/∂p_i
            − Σ_j a_ij [(p_i − p_j) − (δ_i − δ_j)] − Σ_j b_ij (ṗ_i − ṗ_j) − K_p ṗ_i

The graph sums are Laplacian products, (L_A ⊗ I)(p − δ) and (L_B ⊗ I) ṗ: agent i uses
only its neighbours' messages; the avoidance gradient only agents inside R.
"""

from __future__ import annotations

import numpy as np


def consensus_force(
    laplacian: np.ndarray, positions: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """Σ_j a_ij [(p_i − p_j) − (δ_i − δ_j)] = (L_A (p − δ))_i, shape (n, 3)."""
    return laplacian @ (positions - offsets)


def velocity_consensus_force(laplacian: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Σ_j b_ij (ṗ_i − ṗ_j) = (L_B ṗ)_i, shape (n, 3)."""
    return laplacian @ velocities


def position_force(
    *,
    coupling: np.ndarray,
    gravity: np.ndarray,
    avoidance_gradient: np.ndarray,
    consensus: np.ndarray,
    velocity_consensus: np.ndarray,
    velocities: np.ndarray,
    k_p: np.ndarray,
) -> np.ndarray:
    """u_f of (76) (or (45) when ``coupling`` holds the inertial terms), shape (n, 3).

    ``coupling`` is C12 φ̇ + C13 α̇ (+ M12 φ̈ + M13 α̈ for the full law).
    """
    return (
        coupling + gravity - avoidance_gradient - consensus - velocity_consensus - k_p * velocities
    )
