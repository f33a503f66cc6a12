"""The potential plus velocity damping between close neighbours: safety filter "damped-apf".

Each pair closer than ``reach`` adds f_ij = −gain (1 − d/reach)² (v_i − v_j) to agent i's
command on top of the potential's push: robots closing on each other are slowed, more the
closer they are. A plugin file (docs/extending.md); damped_apf.toml uses it.
"""

from __future__ import annotations

import numpy as np

from quadmanip.control.safety import ArtificialPotential, PairView
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register


@register("safety", "damped-apf")
class DampedPotential(ArtificialPotential):
    """−∂V_ij/∂p_i of eq. (43) − gain (1 − d/reach)² (v_i − v_j) for d < reach."""

    reads_velocity = True  # pairs.dv = v_i − v_j is given

    def __init__(
        self,
        detection_radius: float,
        safe_distance: float,
        gain: float = 5.0,
        reach: float | None = None,
    ) -> None:
        super().__init__(detection_radius, safe_distance)  # R, r checked; radius = R
        reach = detection_radius if reach is None else reach
        for name, value in (("gain", gain), ("reach", reach)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise QuadmanipInputError(
                    f"avoidance.options.{name}: must be a number > 0, got {value!r}"
                )
        self.gain, self.reach = float(gain), float(reach)
        self.radius = max(self.radius, self.reach)  # sense every agent either term needs

    def _damping(self, pairs: PairView) -> tuple[np.ndarray, np.ndarray]:
        """b(d) and db/dd per pair (zero beyond reach)."""
        d = pairs.distance
        gap = np.clip(1.0 - d / self.reach, 0.0, None)
        return self.gain * gap * gap, -2.0 * self.gain * gap / self.reach

    def pair_force(self, pairs: PairView) -> np.ndarray:
        assert pairs.dv is not None
        b, _ = self._damping(pairs)
        return super().pair_force(pairs) - b[:, None] * pairs.dv

    def pair_jacobian(self, pairs: PairView) -> tuple[np.ndarray, np.ndarray]:
        """(∂f/∂p_i, ∂f/∂v_i); leave this out and the simulator differences pair_force."""
        assert pairs.dv is not None
        dp, _ = super().pair_jacobian(pairs)
        b, slope = self._damping(pairs)
        unit = pairs.diff / np.maximum(pairs.distance, 1e-12)[:, None]
        dp = dp - slope[:, None, None] * pairs.dv[:, :, None] * unit[:, None, :]
        dv = -b[:, None, None] * np.eye(3)
        return dp, dv
