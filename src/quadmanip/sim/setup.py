"""From a validated Scenario to the arrays a team is built from.

The robot spec, the initial state, the offsets, targets and gains, and the sampled-rate
check: the closed loop (:mod:`quadmanip.sim.fast.build`) and the numpy test oracle
(tests/oracle/build.py) build their teams from these.
``scenario`` is a :class:`quadmanip.scenario.schema.Scenario`, read by attribute (the sim
layer does not import the scenario layer, pyproject.toml's import contracts).
"""

from __future__ import annotations

import dataclasses
import warnings
from functools import lru_cache
from typing import Any

import numpy as np

from quadmanip.control.data import Gains
from quadmanip.errors import PhysicalConsistencyWarning
from quadmanip.model import AerialManipulator, AerialManipulatorSpec, presets

__all__ = [
    "PRESETS",
    "SampledRateWarning",
    "initial_conditions",
    "loop_rate",
    "per_joint",
    "robot_for",
    "robot_spec",
    "team_parameters",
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


def robot_spec(scenario: Any) -> AerialManipulatorSpec:
    """The spec every agent flies, with the scenario's rotor limits applied."""
    cfg = scenario.robot
    with warnings.catch_warnings():  # the scenario's validation has warned already
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        if cfg.preset == "paper":
            spec = presets.paper_spec(component=cfg.component, strict=cfg.strict)
        else:
            spec = PRESETS[cfg.preset](component=cfg.component)
        quad = spec.quadrotor
        if cfg.thrust_min is not None or cfg.thrust_max is not None:
            quad = dataclasses.replace(
                quad,
                thrust_min=cfg.thrust_min if cfg.thrust_min is not None else quad.thrust_min,
                thrust_max=cfg.thrust_max if cfg.thrust_max is not None else quad.thrust_max,
            )
            spec = dataclasses.replace(spec, quadrotor=quad)
    return spec


def initial_conditions(scenario: Any, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(q0, q̇0), each (n, 6 + p)."""
    q0, qd0 = [], []
    for agent in scenario.agents:
        joints = agent.joints if agent.joints is not None else [0.0] * n_joints
        q0.append([*agent.position, *agent.euler, *joints])
        qd0.append([*agent.velocity, 0.0, 0.0, 0.0, *([0.0] * n_joints)])
    return np.array(q0, dtype=float), np.array(qd0, dtype=float)


def per_joint(values: list[float], n_joints: int, default: float) -> np.ndarray:
    if len(values) == n_joints:
        return np.array(values, dtype=float)
    return np.full(n_joints, default)


def team_parameters(scenario: Any, n_joints: int) -> tuple[np.ndarray, np.ndarray, Gains]:
    """Offsets δ (n, 3), final joint targets α_d (n, p) and the gains, as arrays."""
    p = n_joints
    offsets = np.array([a.offset for a in scenario.agents], dtype=float)
    targets = np.array(
        [a.joint_target if a.joint_target is not None else [0.0] * p for a in scenario.agents],
        dtype=float,
    ).reshape(len(scenario.agents), p)
    g = scenario.gains
    gains = Gains(
        k_p=np.array(g.k_p),
        k_phi=np.array(g.k_phi),
        lambda_phi=np.array(g.lambda_phi),
        k_alpha1=per_joint(g.k_alpha1, p, 5.0),
        k_alpha2=per_joint(g.k_alpha2, p, 2.0),
        lambda_alpha=per_joint(g.lambda_alpha, p, 10.0),
    )
    return offsets, targets, gains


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
