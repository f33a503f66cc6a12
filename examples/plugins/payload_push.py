"""A steady push on every carried component for a while: a disturbance.

A plugin file for quadmanip (docs/extending.md walks through it). Loading it registers the
disturbance "payload-push"; a scenario then picks it in its faults::

    plugins = ["payload_push.py"]   # relative to the scenario file

    [faults.disturbance]
    kind = "payload-push"
    options = { force = [1.0, 0.0, 0.0], start = 10.0, duration = 5.0 }

From ``start`` for ``duration`` seconds every agent's grasped component (the body
"component") feels the same world-frame ``force`` (N) at its centre of mass, as if a
hand pushed every plate sideways; the airframes and links feel nothing.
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
        if self.push.shape != (3,) or not np.all(np.isfinite(self.push)):
            raise QuadmanipInputError(
                f"faults.disturbance.options.force: must be [fx, fy, fz] in N, got {force!r}")
        if not (start >= 0.0 and duration > 0.0):
            raise QuadmanipInputError(
                "faults.disturbance.options.duration: start must be >= 0 s and duration "
                f"> 0 s, got start = {start!r}, duration = {duration!r}")
        self.start, self.end = float(start), float(start) + float(duration)

    def breakpoints(self) -> list[float]:
        return [self.start, self.end]  # the force switches on and off: the solver restarts

    def force(self, t: float, bodies: Bodies) -> np.ndarray:
        if "component" not in bodies.names:
            raise QuadmanipInputError(
                "faults.disturbance.kind: 'payload-push' pushes the grasped component; set "
                "robot.component = true")
        out = np.zeros((bodies.n, bodies.nb, 3))
        if self.start <= t < self.end:
            out[:, bodies.index("component")] = self.push
        return out
