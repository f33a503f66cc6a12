"""What every team shares: the robot presets, one compiled robot per spec, and the
sampled-rate check. The Scenario's arrays (robot spec, initial state, offsets, targets,
gains) are read in :mod:`quadmanip.scenario.build`."""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np

from quadmanip.control.data import Gains
from quadmanip.model import AerialManipulator, AerialManipulatorSpec, presets

__all__ = [
    "PRESETS",
    "SampledRateWarning",
    "loop_rate",
    "robot_for",
    "warn_if_rate_too_slow",
]

PRESETS = {
    "paper": presets.paper_spec,
    "physical": presets.physical_spec,
    "three-joint": presets.three_joint_spec,
}


class SampledRateWarning(UserWarning):
    """A control rate too slow for the gains: the sampled loop will be inaccurate or unstable."""


@lru_cache(maxsize=16)
def robot_for(spec: AerialManipulatorSpec) -> AerialManipulator:
    """One AerialManipulator per spec per process (building one compiles its dynamics)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return AerialManipulator(spec)


def loop_rate(mass: np.ndarray, gains: Gains) -> float:
    """The largest closed-loop rate (1/s) of the attitude and arm loops, M at hover.

    From the sliding dynamics M ṡ = −K s (Theorems 4.3-4.4) and the reference Λ: a
    zero-order hold at period T is unstable once T·rate > 2 and inaccurate well before.
    """
    rates = [float(np.max(gains.lambda_phi))]
    att = np.linalg.eigvals(np.linalg.solve(mass[3:6, 3:6], np.diag(gains.k_phi)))
    rates.append(float(np.max(att.real)))
    if mass.shape[0] > 6:
        arm = np.linalg.eigvals(np.linalg.solve(mass[6:, 6:], np.diag(gains.k_alpha1)))
        rates += [float(np.max(arm.real)), float(np.max(gains.lambda_alpha))]
    return max(rates)


def warn_if_rate_too_slow(fastest: float, rate: float) -> None:
    """Warn when a sampled controller at ``rate`` Hz is too slow for a loop at ``fastest``."""
    if fastest / rate > 0.5:
        warnings.warn(
            f"control.rate = {rate:g} Hz is too slow for these gains: the fastest loop runs at "
            f"{fastest:.4g} 1/s, so T*rate = {fastest / rate:.3g} (a zero-order hold is "
            f"unstable above 2); use at least {4 * fastest:.4g} Hz or softer gains",
            SampledRateWarning,
            stacklevel=4,
        )
