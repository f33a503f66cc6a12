"""Collision avoidance by an artificial potential: eqs. (40)-(44) of the paper.

With d = ‖p_i − p_j‖, safe distance r and detection radius R (R > r > 0, eqs. 40-41):

* V_ij = (min{0, (d² − R²)/(d² − r²)})²                                     (42)
* ∂V_ij/∂p_i = 4 (R² − r²)(d² − R²)/(d² − r²)³ (p_i − p_j)  for r < d < R,   (43)
  0 for d ≥ R, and 0 for d < r; "not defined" at d = r, where we also return 0.
* ∂V_ij/∂p_i = −∂V_ij/∂p_j (44), so the avoidance terms sum to zero over the team.

The control law (45) subtracts Σ_{j≠i} ∂V_ij/∂p_i (the sum excludes j = i, errata 13); every
agent within R is sensed, whether or not it is a graph neighbour.

Warning (errata 8): eq. (42) taken literally gives V = 0 and no repulsion at all once d < r,
and (43) is undefined at d = r. An agent pushed inside r by sampling, saturation or other
forces is therefore *not* pushed back. Collisions must be detected and reported by the
simulator (see :func:`sensed_pairs`), never trusted to the potential.

Two neighbour searches give the same pairs: an all-pairs vectorised one for small teams and
a k-d tree (``scipy.spatial.cKDTree.query_pairs``), O(n) for bounded density, used by
``method="auto"`` from :data:`KDTREE_MIN_AGENTS` agents on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from quadmanip.errors import QuadmanipInputError

Method = Literal["auto", "all_pairs", "kdtree"]
KDTREE_MIN_AGENTS = 64
_METHODS = ("auto", "all_pairs", "kdtree")


def check_radii(R: float, r: float) -> tuple[float, float]:
    """Validate R > r > 0 (eqs. 40-41)."""
    try:
        r_f = float(r)
    except (TypeError, ValueError):
        r_f = float("nan")
    if not np.isfinite(r_f) or r_f <= 0.0:
        raise QuadmanipInputError(
            f"avoidance.safe_distance: must be a finite number > 0 (r of eq. 40), got {r!r}"
        )
    try:
        R_f = float(R)
    except (TypeError, ValueError):
        R_f = float("nan")
    if not np.isfinite(R_f) or R_f <= r_f:
        raise QuadmanipInputError(
            f"avoidance.detection_radius: must be a finite number > avoidance.safe_distance "
            f"(R > r = {r_f:g}, eq. 41), got {R!r}"
        )
    return R_f, r_f


def _check_R(R: float) -> float:
    try:
        R_f = float(R)
    except (TypeError, ValueError):
        R_f = float("nan")
    if not np.isfinite(R_f) or R_f <= 0.0:
        raise QuadmanipInputError(
            f"avoidance.detection_radius: must be a finite number > 0 (R of eq. 41), got {R!r}"
        )
    return R_f


def _check_positions(positions: object) -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or not np.all(np.isfinite(p)):
        raise QuadmanipInputError(
            f"avoidance.positions: must be a finite (n, 3) array, one row per agent, "
            f"got shape {p.shape}"
        )
    return p


def _use_kdtree(n: int, method: str) -> bool:
    if method not in _METHODS:
        raise QuadmanipInputError(
            f"avoidance.method: must be one of {', '.join(_METHODS)}, got {method!r}"
        )
    return method == "kdtree" or (method == "auto" and n >= KDTREE_MIN_AGENTS)


def potential(d2: np.ndarray | float, R: float, r: float) -> np.ndarray:
    """V_ij of eq. (42) from squared distances d², elementwise.

    Literal: 0 for d ≥ R, +inf at d = r (the limit from above), and 0 for d < r.
    """
    R, r = check_radii(R, r)
    d2 = np.asarray(d2, dtype=float)
    R2, r2 = R * R, r * r
    inside = (d2 > r2) & (d2 < R2)
    safe = np.where(inside, d2, 0.5 * (R2 + r2))  # avoid 0/0 outside the band
    ratio = (safe - R2) / (safe - r2)
    return np.where(inside, ratio * ratio, np.where(d2 == r2, np.inf, 0.0))


def pair_gradient_coefficient(d2: np.ndarray | float, R: float, r: float) -> np.ndarray:
    """c(d²) with ∂V_ij/∂p_i = c (p_i − p_j), eq. (43), elementwise.

    c = 4 (R² − r²)(d² − R²)/(d² − r²)³ for r < d < R (negative: −∂V pushes apart), else 0;
    0 also at d = r where (43) is "not defined" (errata 8: check collisions separately).
    """
    R, r = check_radii(R, r)
    return coefficient_and_slope(np.asarray(d2, dtype=float), R * R, r * r)[0]


def coefficient_and_slope(
    d2: Any, R2: Any, r2: Any, slope: bool = False, ops: Any = np
) -> tuple[Any, Any]:
    """(c, dc/d(d²)) of eq. (43) from squared distances, for R² > r² > 0 already checked.

    The one implementation of the potential's pair terms: :func:`pair_gradient_coefficient`,
    the numpy test oracle (tests/oracle), the simulator's built-in safety filter "apf"
    (:mod:`quadmanip.control.safety.apf`, its Hessian blocks c I + 2 c' d dᵀ included) and
    the small-team sampled kernel (:mod:`quadmanip.sim.fast.teamloop`, as CasADi
    expressions) all call it. ``ops``: the array namespace, numpy by default, or any with
    ``where`` and ``logical_and`` (CasADi's ``if_else`` and ``logic_and`` for SX).
    ``slope`` False: the second entry is None. No checks: an inner loop.
    """
    inside = ops.logical_and(d2 > r2, d2 < R2)
    safe = ops.where(inside, d2, 0.5 * (R2 + r2))  # avoid 0/0 outside the band
    den = safe - r2
    den3 = den * den * den
    c = ops.where(inside, 4.0 * (R2 - r2) * (safe - R2) / den3, 0.0)
    if not slope:
        return c, None
    dc = ops.where(inside, 4.0 * (R2 - r2) * (3.0 * R2 - 2.0 * safe - r2) / (den3 * den), 0.0)
    return c, dc


def _pairs_all(p: np.ndarray, R2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i, j = np.triu_indices(p.shape[0], k=1)
    diff = p[i] - p[j]
    d2 = np.sum(diff * diff, axis=-1)
    keep = d2 <= R2
    return i[keep], j[keep], d2[keep]


def _pairs_kdtree(p: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from scipy.spatial import cKDTree  # here: scipy.spatial costs ~0.1 s to import

    R2 = R * R
    # Search slightly wider, then apply the same d² <= R² test as the all-pairs path.
    pairs = cKDTree(p).query_pairs(R * (1.0 + 1e-9), output_type="ndarray")
    pairs = np.sort(pairs.reshape(-1, 2), axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    i, j = pairs[order, 0].astype(np.intp), pairs[order, 1].astype(np.intp)
    diff = p[i] - p[j]
    d2 = np.sum(diff * diff, axis=-1)
    keep = d2 <= R2
    return i[keep], j[keep], d2[keep]


def sensed_pairs(
    positions: np.ndarray, R: float, method: Method = "auto"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs inside the detection region Ψ_ij (eq. 41): (i, j, d) with i < j and d ≤ R.

    Sorted by (i, j). For logging and collision checks (d ≤ r) in the simulator.
    """
    R = _check_R(R)
    p = _check_positions(positions)
    if _use_kdtree(p.shape[0], method):
        i, j, d2 = _pairs_kdtree(p, R)
    else:
        i, j, d2 = _pairs_all(p, R * R)
    return i, j, np.sqrt(d2)


def avoidance_gradient(
    positions: np.ndarray, R: float, r: float, method: Method = "auto"
) -> np.ndarray:
    """∇_i = Σ_{j≠i} ∂V_ij/∂p_i (eqs. 43, 45) for all agents; (n, 3) from (n, 3)."""
    R, r = check_radii(R, r)
    p = _check_positions(positions)
    n = p.shape[0]
    if not _use_kdtree(n, method):
        diff = p[:, None, :] - p[None, :, :]
        d2 = np.sum(diff * diff, axis=-1)
        c = pair_gradient_coefficient(d2, R, r)  # diagonal: d² = 0 < r², so c = 0
        return np.einsum("ij,ijk->ik", c, diff)
    i, j, d2 = _pairs_kdtree(p, R)
    force = pair_gradient_coefficient(d2, R, r)[:, None] * (p[i] - p[j])
    grad = np.zeros_like(p)
    np.add.at(grad, i, force)
    np.add.at(grad, j, -force)  # eq. (44)
    return grad


def total_potential(positions: np.ndarray, R: float, r: float, method: Method = "auto") -> float:
    """Σ_{i<j} V_ij of eq. (42); +inf if some pair sits exactly at d = r."""
    R, r = check_radii(R, r)
    p = _check_positions(positions)
    if _use_kdtree(p.shape[0], method):
        _, _, d2 = _pairs_kdtree(p, R)
    else:
        _, _, d2 = _pairs_all(p, R * R)
    return float(np.sum(potential(d2, R, r)))


def make_apf(R: float, r: float, method: Method = "auto") -> Callable[[np.ndarray], np.ndarray]:
    """Pure callable positions (n, 3) -> Σ_j ∂V_ij/∂p_i (n, 3), eq. (43); R, r checked once."""
    R, r = check_radii(R, r)
    _use_kdtree(0, method)

    def apf_gradient(positions: np.ndarray) -> np.ndarray:
        """Avoidance gradient of eq. (43) summed over sensed agents; subtract it in (45)."""
        return avoidance_gradient(positions, R, r, method)

    return apf_gradient
