"""The paper's potential plus velocity damping between close neighbours: a safety filter.

A plugin file for quadmanip (docs/extending.md walks through it). Loading it registers the
safety filter "damped-apf"; a scenario then picks it like the built-in "apf"::

    plugins = ["damped_apf.py"]     # relative to the scenario file

    [avoidance]
    kind = "damped-apf"
    detection_radius = 8.0          # R of the potential (42)-(43)
    safe_distance = 2.0             # r
    options = { gain = 5.0, reach = 8.0 }

Each pair (i, j) closer than ``reach`` adds f_ij = −b(d) (v_i − v_j) to agent i's command,
b(d) = gain (1 − d / reach)², on top of the potential's push: two robots closing on each
other are slowed down, more the closer they are, and robots moving together feel nothing.
The force is odd in (p_i − p_j, v_i − v_j), so agent j's share is −f_ij.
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

    def __init__(self, detection_radius: float, safe_distance: float, gain: float = 5.0,
                 reach: float | None = None) -> None:
        super().__init__(detection_radius, safe_distance)  # R, r checked; radius = R
        reach = detection_radius if reach is None else reach
        for name, value in (("gain", gain), ("reach", reach)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise QuadmanipInputError(
                    f"avoidance.options.{name}: must be a number > 0, got {value!r}")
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
