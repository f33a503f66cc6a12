"""A formation-aware potential, "apf_formation": eq. (42) with a radius per pair.

The paper's potential (42) pushes every pair closer than R apart, so a formation with a
desired neighbour distance d*_ij = ‖δ_i − δ_j‖ < R can never be reached: at the goal
−∂V_ij/∂p_i ≠ 0 and the consensus term settles against it (errata 20, docs/safety.md).
Here each pair's detection radius is R_ij = min(R, d*_ij):

    V_ij = (min{0, (d² − R_ij²)/(d² − r²)})²,

the paper's (42)-(43) with R → R_ij, computed by the same
:func:`quadmanip.control.avoidance.coefficient_and_slope`. R_ij = R_ji keeps (44) (the
force is odd), V_ij ≥ 0 and it is zero at and beyond d*_ij, so the formation is a
minimum of the total V of the paper's analysis (Sec. 4) with V = 0 there: the plates can
meet. Needs d*_ij > r for every pair (a formation closer than r collides by design).
Options: ``detection_radius`` R, ``safe_distance`` r and the offsets δ (n, 3), which
the scenario's agents give.
"""

from __future__ import annotations

import numpy as np

from quadmanip.control.avoidance import check_radii, coefficient_and_slope
from quadmanip.control.safety.protocol import PairFilter, PairView
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register

__all__ = ["FormationPotential"]


@register("safety", "apf_formation")
class FormationPotential(PairFilter):
    """−Σ_j ∂V_ij/∂p_i of (42)-(43) with R_ij = min(R, ‖δ_i − δ_j‖): zero at the formation."""

    def __init__(self, detection_radius: float, safe_distance: float, offsets: object) -> None:
        R, r = check_radii(detection_radius, safe_distance)
        delta = np.asarray(offsets, dtype=float)
        if delta.ndim != 2 or delta.shape[1] != 3 or not np.all(np.isfinite(delta)):
            raise QuadmanipInputError(
                f"agents.offset: the formation potential needs one finite 3-vector per "
                f"agent, got shape {delta.shape}"
            )
        self.radius = R
        self.safe_distance = r
        self.offsets = delta
        self._R2, self._r2 = R * R, r * r
        self._check_formation()

    def _check_formation(self) -> None:
        """Every pair's desired distance must exceed r (checked among neighbours < R)."""
        from scipy.spatial import cKDTree

        pairs = cKDTree(self.offsets).query_pairs(self.safe_distance, output_type="ndarray")
        if pairs.size:
            i, j = (int(v) for v in np.sort(pairs[0]))
            d = float(np.linalg.norm(self.offsets[i] - self.offsets[j]))
            raise QuadmanipInputError(
                f"agents.offset: agents {i} and {j} are {d:g} m apart in the formation, not "
                f"more than avoidance.safe_distance r = {self.safe_distance:g} m, so the "
                "formation itself collides; spread the offsets or lower safe_distance"
            )

    def __repr__(self) -> str:
        return (
            f"FormationPotential(detection_radius={self.radius!r}, "
            f"safe_distance={self.safe_distance!r}, offsets=<{self.offsets.shape[0]} agents>)"
        )

    def _pair_radius2(self, pairs: PairView) -> np.ndarray:
        """R_ij² per pair."""
        gap = self.offsets[pairs.i] - self.offsets[pairs.j]
        return np.minimum(self._R2, np.einsum("pk,pk->p", gap, gap))

    def pair_force(self, pairs: PairView) -> np.ndarray:
        c, _ = coefficient_and_slope(pairs.d2, self._pair_radius2(pairs), self._r2)  # type: ignore[arg-type]
        return -c[:, None] * pairs.diff

    def pair_jacobian(self, pairs: PairView) -> tuple[np.ndarray, None]:
        c, dc = coefficient_and_slope(
            pairs.d2,
            self._pair_radius2(pairs),  # type: ignore[arg-type]
            self._r2,
            slope=True,
        )
        assert dc is not None
        d = pairs.diff
        blocks = (2.0 * dc)[:, None, None] * d[:, :, None] * d[:, None, :]
        blocks[:, [0, 1, 2], [0, 1, 2]] += c[:, None]
        return -blocks, None
