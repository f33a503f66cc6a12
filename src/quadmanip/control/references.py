"""Time-varying references: the joint targets α_d(t) and the consensus soft start.

The paper switches α_d on as a step at t = 30 s (Example 2) and applies the consensus
term in full from t = 0; both ask for huge transient torques and thrusts (errata 19, 21).
A smooth ramp (a C¹ "smoothstep") is offered beside the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def smoothstep(x: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """s(x) = 3x² − 2x³ on [0, 1] (clamped), and its derivative ds/dx."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return np.asarray(x * x * (3.0 - 2.0 * x)), np.asarray(6.0 * x * (1.0 - x))


@dataclass(frozen=True)
class JointReference:
    """α_d(t): ``initial`` before ``switch_time``, then ``target`` as a step or a ramp."""

    initial: np.ndarray  # (n, p)
    target: np.ndarray  # (n, p)
    switch_time: float = 0.0
    shape: str = "step"  # "step" | "ramp"
    ramp_duration: float = 5.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(α_d, α̇_d), each (n, p)."""
        if self.shape == "step":
            if t >= self.switch_time:
                return self.target, np.zeros_like(self.target)
            return self.initial, np.zeros_like(self.initial)
        s, ds = smoothstep((t - self.switch_time) / self.ramp_duration)
        delta = self.target - self.initial
        return self.initial + s * delta, (ds / self.ramp_duration) * delta


@dataclass(frozen=True)
class SoftStart:
    """A 0→1 factor on the consensus term over ``duration`` seconds (0: the paper's step)."""

    duration: float = 0.0

    def __call__(self, t: float) -> float:
        if self.duration <= 0.0:
            return 1.0
        return float(smoothstep(t / self.duration)[0])
