"""Each law written once (issue 11): the laws of quadmanip.control.laws on the fast path.

* the full law (45)/(64)/(72), compiled, against the numpy oracle (tests/oracle/), on the paper
  robot with and without its component and on the three-joint robot: continuous runs at
  tight tolerances agree in the final state to 1e-6 (relative; measured ~1e-13 in q,
  ~1e-11 in q̇), sampled runs take the same steps and agree to round-off;
* a law written in this file (PD + gravity compensation, under a test-only name)
  compiles and flies on the fast path, with its own parameters; the numpy oracle,
  which implements only the paper's two laws, refuses it in one line;
* the kernel index is keyed on the law: its name, and a law's file bytes when it comes
  from outside the package.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from oracle import simulate_reference
from quadmanip.control.laws import (
    AgentSymbols,
    BaseLaw,
    LawOutput,
    Parameter,
    law_source_key,
    paper_simplified,
)
from quadmanip.errors import QuadmanipInputError
from quadmanip.model import compiled
from quadmanip.model.presets import paper_spec
from quadmanip.registry import register
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import build_fast_team, simulate
from quadmanip.sim.fast import symbolic
from quadmanip.sim.fast.team import sampled_library

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")

ROBOTS = ["paper", "paper+component", "three-joint"]
TIGHT = {"solver.rtol": 1e-10, "solver.atol": 1e-12}


def robot_overrides(robot: str, k_alpha1: float = 5.0, k_alpha2: float = 2.0) -> dict:
    """Example 1's team on ``robot`` (the three-joint arm gets a gain and target per joint)."""
    if robot == "three-joint":
        out: dict = {
            "robot.preset": "three-joint",
            "gains.k_alpha1": [k_alpha1] * 3,
            "gains.k_alpha2": [k_alpha2] * 3,
            "gains.lambda_alpha": [10.0] * 3,
        }
        out.update({f"agents.{i}.joint_target": [0.1, -0.2, 0.3] for i in range(4)})
        return out
    return {
        "robot.component": robot == "paper+component",
        "gains.k_alpha1": [k_alpha1] * 2,
        "gains.k_alpha2": [k_alpha2] * 2,
    }


def both_paths(overrides: dict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fast = simulate(load_scenario("example1", overrides=overrides))
        ref = simulate_reference(load_scenario("example1", overrides=overrides))
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    return fast, ref


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("robot", ROBOTS)
def test_full_law_continuous_agrees_with_the_reference(robot: str) -> None:
    fast, ref = both_paths(
        {**robot_overrides(robot), **TIGHT, "control.law": "full", "duration": 0.2}
    )
    assert fast.status == ref.status == "completed"
    np.testing.assert_array_equal(fast.time, ref.time)
    for a, b in [(fast.q, ref.q), (fast.qd, ref.qd)]:
        assert relative(a[-1], b[-1]) < 1e-6  # the final state
        assert relative(a, b) < 1e-6  # and every logged sample
    assert relative(fast.euler_desired, ref.euler_desired) < 1e-6
    # the exact Jacobian (now with the law's memory) saves LSODA its finite differences
    assert fast.rhs_evaluations < ref.rhs_evaluations


@pytest.mark.parametrize("robot", ROBOTS)
def test_full_law_sampled_agrees_with_the_reference_to_round_off(robot: str) -> None:
    """A soft arm (K¹_α = 0.01, no K²_α) so that 1 kHz suffices. On the three-joint robot
    the sampled full law diverges after ~17 samples on both paths alike (its q̈ estimate
    closes an algebraic loop through the inertial couplings): 15 samples there."""
    periods = 15 if robot == "three-joint" else 300
    fast, ref = both_paths(
        {
            **robot_overrides(robot, k_alpha1=0.01, k_alpha2=0.0),
            "control.law": "full",
            "control.rate": 1000.0,
            "solver.dt": 1e-3,
            "duration": periods * 1e-3,
            "output.sample_dt": 1e-3,
            "control.consensus_soft_start": 10.0,
        }
    )
    assert fast.status == ref.status == "completed"
    assert fast.steps == ref.steps == periods
    np.testing.assert_array_equal(fast.time, ref.time)
    for a, b in [
        (fast.q, ref.q),
        (fast.qd, ref.qd),
        (fast.rotor_thrusts, ref.rotor_thrusts),
        (fast.euler_desired, ref.euler_desired),
    ]:
        # round-off, amplified by the q̈ estimate (q̇_k − q̇_{k−1})/T: measured <= 3e-11
        assert relative(a, b) < 1e-9
    np.testing.assert_array_equal(fast.saturated, ref.saturated)


def test_full_law_initial_state_matches_the_reference() -> None:
    """[q, q̇, z_φ, m] with m = q̇(0): the layout and values of the reference's state."""
    from oracle.build import build_team

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("example1", overrides={"control.law": "full"})
        team, x0, _, _ = build_team(scenario)
        fast, fx0, _, _ = build_fast_team(scenario)
    assert fast.memory_size == fast.n_dof and fast.width == team.width
    np.testing.assert_array_equal(fx0, x0)


# ----------------------------------------------------------------- a law of one's own
@register("law", "test-pd-gravity")
class PDGravity(BaseLaw):
    """PD + gravity compensation: u = G(q) + [w_f − d ṗ; −k(φ − φ_d) − d φ̇; −k(α − α_d) − d α̇]."""

    parameters = {
        "pd_k": Parameter(size=1, default=4.0, doc="stiffness, N·m/rad"),
        "pd_d": Parameter(size=-1, default=(3.0, 3.0), doc="arm damping, one per joint"),
    }

    def build(self, me: AgentSymbols) -> LawOutput:
        g, q, qd, grav = me.gains, me.q, me.qd, me.terms.gravity
        u_f = grav[0:3] + me.w[0:3] - 3.0 * qd[0:3]
        euler_d = paper_simplified.desired_attitude(u_f, q[5])
        u_tau = grav[3:6] - g["pd_k"] * (q[3:6] - euler_d) - 3.0 * qd[3:6]
        u_alpha = grav[6:] - g["pd_k"] * (q[6:] - me.alpha_d) - g["pd_d"] * qd[6:]
        return LawOutput(u=ca.vertcat(u_f, u_tau, u_alpha), euler_desired=euler_d)


def test_a_law_written_in_a_test_file_flies_on_the_fast_path() -> None:
    overrides = {
        "control.law": "test-pd-gravity",
        "duration": 0.3,
        "control.consensus_soft_start": 10.0,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(load_scenario("example1", overrides=overrides))
        team, _, _, _ = build_fast_team(load_scenario("example1", overrides=overrides))
    assert result.extra["backend"] == "compiled" and result.status == "completed"
    assert np.abs(result.positions[:, :, 2] - 5.0).max() < 0.05  # gravity compensated
    # its own parameters follow the common ones, at their defaults
    assert team.par[-3:].tolist() == [4.0, 3.0, 3.0]
    assert team.law_name == "test-pd-gravity" and team.memory_size == 0


def test_the_oracle_refuses_a_law_it_does_not_implement() -> None:
    scenario = load_scenario("example1", overrides={"control.law": "test-pd-gravity"})
    with pytest.raises(QuadmanipInputError) as info:
        simulate_reference(scenario)
    message = str(info.value)
    assert "\n" not in message and "solver.backend" in message
    assert "the reference path cannot run this scenario" in message
    assert "test-pd-gravity" in message


def test_the_kernel_index_is_keyed_on_the_law() -> None:
    assert law_source_key("simplified") == "simplified"  # the package's source keys it
    assert law_source_key("full") == "full"
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:20]
    key = law_source_key("test-pd-gravity")
    assert key is not None and key.startswith("test-pd-gravity|") and key.endswith(digest)
    # another law, another library (and another parameter vector)
    spec = paper_spec()
    assert sampled_library(spec, "full").path != sampled_library(spec).path
    assert symbolic.parameter_size(2, "test-pd-gravity") == symbolic.parameter_size(2) + 3
