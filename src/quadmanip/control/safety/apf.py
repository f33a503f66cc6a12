"""The paper's artificial potential (42)-(43) as the built-in safety filter "apf".

f_ij = −∂V_ij/∂p_i = −c(d²) (p_i − p_j), with c of eq. (43) from
:func:`quadmanip.control.avoidance.coefficient_and_slope` (the one implementation, which
the numpy test oracle calls too), and its Jacobian ∂f_ij/∂p_i = −(c I + 2 c' d dᵀ), the
potential's Hessian block, for the stiff solvers' exact Jacobian. Options: the scenario's
``avoidance.detection_radius`` R and ``avoidance.safe_distance`` r.
"""

from __future__ import annotations

import numpy as np

from quadmanip.control.avoidance import check_radii, coefficient_and_slope
from quadmanip.control.safety.protocol import PairFilter, PairView
from quadmanip.registry import register

__all__ = ["ArtificialPotential"]


@register("safety", "apf")
class ArtificialPotential(PairFilter):
    """−Σ_j ∂V_ij/∂p_i of eqs. (42)-(43): repulsion between r < d < R, none beyond R."""

    def __init__(self, detection_radius: float, safe_distance: float) -> None:
        R, r = check_radii(detection_radius, safe_distance)
        self.radius = R
        self.safe_distance = r
        self._R2, self._r2 = R * R, r * r

    def __repr__(self) -> str:
        return (
            f"ArtificialPotential(detection_radius={self.radius!r}, "
            f"safe_distance={self.safe_distance!r})"
        )

    def pair_force(self, pairs: PairView) -> np.ndarray:
        c, _ = coefficient_and_slope(pairs.d2, self._R2, self._r2)
        return -c[:, None] * pairs.diff

    def pair_jacobian(self, pairs: PairView) -> tuple[np.ndarray, None]:
        c, dc = coefficient_and_slope(pairs.d2, self._R2, self._r2, slope=True)
        assert dc is not None
        d = pairs.diff
        blocks = (2.0 * dc)[:, None, None] * d[:, :, None] * d[:, None, :]
        blocks[:, [0, 1, 2], [0, 1, 2]] += c[:, None]
        return -blocks, None
