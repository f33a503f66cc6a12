"""A push on every carried component for a while: the disturbance "payload-push".

From ``start`` for ``duration`` s every agent's grasped component feels the world-frame
``force`` (N) at its centre of mass. A plugin file (docs/extending.md); payload_push.toml
uses it.
"""

from __future__ import annotations

import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register
from quadmanip.sim.faults.disturbance import Bodies, BodyForce


@register("disturbance", "payload-push")
class PayloadPush(BodyForce):
    """``force`` (N, world frame) on each component over [start, start + duration]."""

    def __init__(self, force: list[float], start: float = 0.0, duration: float = 1e9) -> None:
        self.push = np.asarray(force, dtype=float)
        if self.push.shape != (3,) or not (start >= 0.0 and duration > 0.0):
            raise QuadmanipInputError(
                "faults.disturbance.options: give force = [fx, fy, fz] (N), start >= 0 and "
                f"duration > 0 (s), got {force!r}, {start!r}, {duration!r}"
            )
        self.start, self.end = float(start), float(start) + float(duration)

    def breakpoints(self) -> list[float]:
        return [self.start, self.end]  # the force switches on and off: the solver restarts

    def force(self, t: float, bodies: Bodies) -> np.ndarray:
        if "component" not in bodies.names:
            raise QuadmanipInputError(
                "faults.disturbance.kind: 'payload-push' pushes the grasped component; set "
                "robot.component = true"
            )
        out = np.zeros((bodies.n, bodies.nb, 3))
        if self.start <= t < self.end:
            out[:, bodies.index("component")] = self.push
        return out
