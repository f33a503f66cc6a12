"""α_d(t) for all agents of a FastTeam, cached while it stays put (mixed into FastTeam)."""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmanip.control.references import JointReference

__all__ = ["JointReferenceTerms"]


class JointReferenceTerms:
    """The joint reference of a team (FastTeam sets the fields)."""

    n: int
    p: int
    joint_reference: JointReference
    _ref_cache: dict[Any, tuple[np.ndarray, np.ndarray, np.ndarray]]
    _ref_last: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(α_d, α̇_d, [α_d, α̇_d]) for all agents at t, each (n, ·), C-contiguous."""
        jr = self.joint_reference
        if self._ref_last is not None and self._ref_last[0] == t:
            return self._ref_last[1]
        key: Any = None
        if jr.shape == "step":
            key = t >= jr.switch_time
            hit = self._ref_cache.get(key)
            if hit is not None:
                return hit
        alpha_d, alpha_d_rate = jr(t)
        alpha_d = np.ascontiguousarray(np.broadcast_to(alpha_d, (self.n, self.p)), dtype=float)
        alpha_d_rate = np.ascontiguousarray(
            np.broadcast_to(alpha_d_rate, (self.n, self.p)), dtype=float
        )
        out = (alpha_d, alpha_d_rate, np.concatenate([alpha_d, alpha_d_rate], axis=1))
        if key is not None:
            for arr in out:
                arr.setflags(write=False)
            self._ref_cache[key] = out
        self._ref_last = (t, out)  # asked several times per evaluation
        return out
