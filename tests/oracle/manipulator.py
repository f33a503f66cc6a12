"""Cooperative manipulator loop of Sec. 4.3, eqs. (71)-(72), (78), over any graph.

    u_α,i = coupling + G3 + M33 α̈_r + C33 α̇_r − K¹_α s_α,i + K²_α Σ_{j ∈ N(i)} s_α,j

The paper sums over the ring neighbours i−1 and i+1; here over the neighbours of the
arm graph. The closed loop M33 ṡ + C33 s + (K¹ I − K² A) s = 0 is stable when
K¹ − λ_max(A) K² > 0, which for the ring (λ_max = 2) is Theorem 4.4's K¹ − 2K² > 0.
"""

from __future__ import annotations

import numpy as np

from oracle.attitude import sliding_torque


def arm_torque(
    *,
    coupling: np.ndarray,
    gravity: np.ndarray,
    inertia: np.ndarray,
    coriolis: np.ndarray,
    ref_rate: np.ndarray,
    ref_acc: np.ndarray,
    sliding: np.ndarray,
    neighbours: np.ndarray,
    k1: np.ndarray,
    k2: np.ndarray,
) -> np.ndarray:
    """u_α of (78) (or (72) with M31 p̈ + M32 φ̈ in ``coupling``), shape (n, p).

    ``neighbours`` is the 0/1 adjacency of the arm graph, so ``neighbours @ s`` is
    Σ_{j ∈ N(i)} s_α,j.
    """
    own = sliding_torque(
        coupling=coupling,
        gravity=gravity,
        inertia=inertia,
        coriolis=coriolis,
        ref_rate=ref_rate,
        ref_acc=ref_acc,
        sliding=sliding,
        gain=k1,
    )
    return own + k2 * (neighbours @ sliding)


def coupling_condition(k1: np.ndarray, k2: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """K¹ − λ_max(A) K² per joint: positive means Theorem 4.4's condition holds."""
    lam = float(np.max(np.linalg.eigvalsh(neighbours))) if neighbours.size else 0.0
    return np.asarray(k1) - lam * np.asarray(k2)
