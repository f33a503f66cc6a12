"""The stale-message correction of small teams (one dense product per group of links)
equals the per-link one of large teams (issue 11's fault targets).

Under a delay, message drops, sensing noise and a moving joint reference, a small team's
right-hand side (``FastFaults._correct_dense``: (s W_pos + W_rest)(x̂(t) − x̂(s_ij)) with
the blocks of ``messages.linear_blocks``, plus the reference's move) must be the large-team
assembly's (per link, w_i −= s a_ij Δp̂_j + b_ij Δv̂_j, the arm's K²_α a_ij Δŝ_j) to
round-off, and the correction must matter.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadmanip.scenario import load_scenario

ARM = [1.0, 1.0]
BASE = {
    "control.consensus_soft_start": 0.0,
    "joint_reference.switch_time": 0.0,
    "joint_reference.shape": "ramp",
    "joint_reference.ramp_duration": 0.5,
    "agents": [
        {"position": [0.0, 0.0, 5.0], "offset": [0.0, 0.0, 0.0], "joint_target": ARM},
        {"position": [1.2, 0.0, 5.0], "offset": [3.0, 0.0, 0.0], "joint_target": ARM},
        {"position": [0.0, 1.2, 5.0], "offset": [0.0, 3.0, 0.0], "joint_target": ARM},
    ],
}
FAULTS = {
    "faults.message_delay": 0.3,
    "faults.drop_probability": 0.5,
    "faults.message_rate": 10.0,
    "faults.sensing.position_noise": 0.02,
    "faults.sensing.velocity_noise": 0.02,
}


def _teams(monkeypatch: pytest.MonkeyPatch, overrides: dict) -> tuple:
    from quadmanip.scenario.build import build_fast_team
    from quadmanip.sim.fast import team as fast_team

    scenario = load_scenario("example2-smooth", overrides={**BASE, **overrides})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dense, x0, _, _ = build_fast_team(scenario)
        with monkeypatch.context() as m:
            m.setattr(fast_team, "SMALL_TEAM", 0)
            m.setattr(fast_team, "DENSE_GRAPH_MAX", 0)
            sparse, _, _, _ = build_fast_team(scenario)
    assert dense.dense_graphs and not sparse.dense_graphs
    return dense, sparse, x0


def _state(x0: np.ndarray) -> np.ndarray:
    x = x0 + np.random.default_rng(3).normal(0.0, 0.05, x0.shape)
    x[:, 0:3] += np.random.default_rng(4).normal(0.0, 0.3, (x0.shape[0], 3))
    return x


def test_dense_stale_correction_equals_the_per_link_one(monkeypatch) -> None:
    dense, sparse, x0 = _teams(monkeypatch, FAULTS)
    nominal, _, _ = _teams(monkeypatch, {})
    x = _state(x0)
    for team in (dense, sparse):
        team.faults.start(0.0, x0)
        # a second history point, so that some held states are interpolated
        team.faults.history.add_point(0.05, 0.5 * (x0 + x))
    for t in (0.12, 0.4, 0.45):  # t − τ before and after the first points; α_d ramping
        groups = dense.faults._stale(t)
        assert groups and sum(sel.size for _, sel in groups) > 0
        a = dense.rhs(t, x.ravel())
        b = sparse.rhs(t, x.ravel())
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= 1e-12 * scale
        # the faults move the right-hand side well beyond round-off
        plain = nominal.rhs(t, x.ravel())
        assert np.abs(a - plain).max() > 1e-3 * scale


def test_the_reference_moving_under_a_delay_enters_the_correction(monkeypatch) -> None:
    """A delay only (one group): at t = 0.4 the held s_α is from t − τ = 0.1, where α_d
    was elsewhere on its ramp; the dense path adds K²_α a_ij (Δα̇_d + Λ_α Δα_d)."""
    dense, sparse, x0 = _teams(monkeypatch, {"faults.message_delay": 0.3})
    x = _state(x0)
    for team in (dense, sparse):
        team.faults.start(0.0, x0)
    t = 0.4
    alpha_now = dense.reference(t)[0]
    alpha_then = dense.reference(t - 0.3)[0]
    assert np.abs(alpha_now - alpha_then).max() > 0.1
    a, b = dense.rhs(t, x.ravel()), sparse.rhs(t, x.ravel())
    assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
