"""Events that stop a run: collision, flip, divergence (checked, never trusted to the laws).

The potential's gradient is zero inside r (eq. 43), so a pair pushed inside r gets no
repulsion at all: collisions are detected here on the quadrotor centres (errata 8). A
flip is |φ| or |θ| past ``flip_angle`` (Q is singular at |φ| = π/2, eq. 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from quadmanip.control.avoidance import sensed_pairs
from quadmanip.sim.result import Event

DIVERGENCE_BOUND = 1e6


@dataclass(frozen=True)
class Monitor:
    safe_distance: float
    n_dof: int
    flip_angle: float = np.deg2rad(85.0)

    def check(self, t: float, x: np.ndarray) -> Event | None:
        """The first event that (t, x) shows, or None."""
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGENCE_BOUND:
            return Event("diverged", t, (), "state is not finite or beyond 1e6")
        tilt = np.abs(x[:, 3:5])
        flipped = np.nonzero(np.any(tilt >= self.flip_angle, axis=1))[0]
        if flipped.size:
            return Event(
                "flipped",
                t,
                tuple(int(i) for i in flipped),
                f"roll or pitch beyond {np.rad2deg(self.flip_angle):.0f} deg",
            )
        if x.shape[0] > 1:
            i, j, d = sensed_pairs(x[:, 0:3], self.safe_distance)
            if i.size:
                k = int(np.argmin(d))
                return Event(
                    "collision",
                    t,
                    (int(i[k]), int(j[k])),
                    f"agents {int(i[k])} and {int(j[k])} at {d[k]:.4f} m <= r = "
                    f"{self.safe_distance:g} m",
                )
        return None

    @staticmethod
    def min_distance(x: np.ndarray) -> float:
        """The smallest distance between two quadrotor centres (nearest neighbours, k-d tree)."""
        if x.shape[0] < 2:
            return float("inf")
        d, _ = cKDTree(x[:, 0:3]).query(x[:, 0:3], k=2)
        return float(d[:, 1].min())
