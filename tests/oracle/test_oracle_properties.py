"""The compiled kernels against the numpy oracle, property-tested (issue 11, item 4).

Hypothesis draws a preset (paper with and without its component, physical, three-joint),
the control law (simplified, full), the loop (continuous with the φ̇_d filter or without,
sampled) and the options (attitude feed-forward, joint ramp or step, rotor and joint
limits, consensus soft start), then random states near hover (bounded attitudes, joint
angles, velocities) and a time; the compiled team's φ_d, thrusts, joint torques and (for
continuous loops) the whole ẋ, q̈ included, equal the oracle's to 1e-9 relative.
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from oracle.build import build_team
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import build_fast_team

PRESETS = ["paper", "paper+component", "physical", "three-joint"]
LOOPS = ["filtered", "unfiltered", "sampled"]
RTOL = 1e-9


def _overrides(
    preset: str, law: str, loop: str, feedforward: bool, ramp: bool, limits: bool, soft_start: bool
) -> dict:
    out: dict = {
        "control.law": law,
        "control.attitude_feedforward": feedforward,
        "joint_reference.switch_time": 0.5,
        "joint_reference.shape": "ramp" if ramp else "step",
        "joint_reference.ramp_duration": 1.0,
        "control.consensus_soft_start": 2.0 if soft_start else 0.0,
        "control.desired_rate": "zero" if loop == "unfiltered" else "filtered",
    }
    if loop == "sampled":
        out["control.rate"] = 500.0
    if preset == "three-joint":
        out.update(
            {
                "robot.preset": "three-joint",
                "gains.k_alpha1": [5.0] * 3,
                "gains.k_alpha2": [2.0] * 3,
                "gains.lambda_alpha": [10.0] * 3,
            }
        )
        out.update({f"agents.{i}.joint_target": [0.1, -0.2, 0.3] for i in range(4)})
    else:
        out.update(
            {
                "robot.preset": "physical" if preset == "physical" else "paper",
                "robot.component": preset == "paper+component",
            }
        )
    if limits:
        out.update(
            {"robot.thrust_min": 0.5, "robot.thrust_max": 6.0, "robot.joint_torque_limit": 0.3}
        )
    return out


@cache
def teams(*options: object):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("example1", overrides=_overrides(*options))  # type: ignore[arg-type]
        oracle, x0, _, _ = build_team(scenario)
        compiled, _, _, _ = build_fast_team(scenario)
    return oracle, compiled, x0


def _state(x0: np.ndarray, k: int, seed: int, scale: float) -> np.ndarray:
    """Near hover: positions about the start (pairs inside R), bounded angles and rates."""
    rng = np.random.default_rng(seed)
    x = x0.copy()
    n = x.shape[0]
    x[:, 0:3] += rng.normal(0.0, 2.0, (n, 3))
    x[:, 3:6] = rng.uniform(-0.4, 0.4, (n, 3)) * scale  # φ, θ, ψ
    x[:, 6:k] = rng.uniform(-1.0, 1.0, (n, k - 6)) * scale  # joint angles
    x[:, k : 2 * k] = rng.normal(0.0, 0.5, (n, k)) * scale  # rates
    if x.shape[1] > 2 * k:  # the φ_d filter and the q̈ estimate's memory
        x[:, 2 * k :] += rng.normal(0.0, 0.1, (n, x.shape[1] - 2 * k)) * scale
    return x


def _close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    err = np.abs(got - want).max()
    assert err <= RTOL * max(1.0, np.abs(want).max()), f"{what}: {err:g}"


@settings(
    max_examples=25, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    preset=st.sampled_from(PRESETS),
    law=st.sampled_from(["simplified", "full"]),
    loop=st.sampled_from(LOOPS),
    feedforward=st.booleans(),
    ramp=st.booleans(),
    limits=st.booleans(),
    soft_start=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(0.0, 1.0),
    t=st.floats(0.0, 3.0),
)
def test_the_compiled_kernels_equal_the_oracle(
    preset, law, loop, feedforward, ramp, limits, soft_start, seed, scale, t
) -> None:
    oracle, compiled, x0 = teams(preset, law, loop, feedforward, ramp, limits, soft_start)
    k = oracle.n_dof
    x = _state(x0, k, seed, scale)
    if loop != "sampled":
        want, sig_ref = oracle.derivative(t, x)
        got, sig = compiled.derivative(t, x)
        _close(got[:, k : 2 * k], want[:, k : 2 * k], "q̈")
        _close(got, want, "ẋ")
    else:
        q, qd = x[:, :k], x[:, k : 2 * k]
        memory = None
        acc = None
        if compiled.memory_size:  # the full law's q̈ ≈ (q̇ − m)/T, m the previous q̇
            memory = qd + np.random.default_rng(seed + 1).normal(0.0, 0.01, qd.shape)
            acc = (qd - memory) / compiled.period
        par = compiled.sampled_parameters(compiled.tau, rate_on=False)
        pairs = compiled.pairs(np.ascontiguousarray(q[:, 0:3]))
        sig = compiled.control(t, x, None, par, pairs, memory)
        sig_ref = oracle.control(t, x, oracle.robot.dynamics_terms(q, qd), None, None, acc)
    _close(sig.control.euler_desired, sig_ref.control.euler_desired, "φ_d")
    _close(sig.control.u, sig_ref.control.u, "u")
    _close(sig.actuation.rotor_thrusts, sig_ref.actuation.rotor_thrusts, "thrusts")
    _close(sig.actuation.joint_torques, sig_ref.actuation.joint_torques, "joint torques")
    np.testing.assert_array_equal(sig.actuation.saturated, sig_ref.actuation.saturated)
