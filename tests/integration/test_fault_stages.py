"""Faults as stages of the compiled path (issue 11): the numpy oracle's results.

Each fault kind runs on both paths from the same scenario and must give the same run:

* **continuous** runs integrate the same closed loop (a delay differential equation under
  a message delay) with BDF at rtol 1e-9, atol 1e-11. The paths step differently (the
  fast path hands BDF the exact Jacobian, the reference lets it difference the right-hand
  side), so they agree to the solver's tolerance, not to round-off: measured at most
  3e-9 relative on the final state. Asserted: 1e-6 relative, while every fault moves the
  final state by more than 1e-2 (a path that ignored or misapplied it would fail).
* **sampled** runs take the same operations at the same instants in the same order, up
  to the order of floating-point sums: round-off (1e-12 relative), the same saturation
  flags and the same record of what the faults did.
* seeded draws are the same on both paths: the fast path draws the message losses only
  at its links' indices of the reference's (n, n) matrix of each slot.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from oracle import simulate_reference
from quadmanip.analysis.metrics import summarize
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate
from quadmanip.sim.faults.common import STREAM_DROP, counter_generator, philox_uniform
from quadmanip.sim.faults.exchange import Drops

ARM = [0.0, 0.0]
FAST = {"control.consensus_soft_start": 0.0, "joint_reference.switch_time": 100.0}
# Example 2's robots; agent 0 at the origin, 1 and 2 swap sides through it (R = 1.5 m).
CROSS = {
    **FAST,
    "graph.weight": 2.0,
    "velocity_graph.weight": 2.0,
    "agents": [
        {"position": [0.0, 0.0, 5.0], "offset": [0.0, 0.0, 0.0], "joint_target": ARM},
        {"position": [-3.0, 0.2, 5.0], "offset": [1.5, 0.0, 0.0], "joint_target": ARM},
        {"position": [3.0, -0.2, 5.0], "offset": [-1.5, 0.0, 0.0], "joint_target": ARM},
    ],
}
# Three agents at rest in formation, the arms moving to a target (joint torques matter).
HOLD = {
    **FAST,
    "joint_reference.switch_time": 0.0,
    "joint_reference.shape": "ramp",
    "joint_reference.ramp_duration": 0.5,
    "agents": [
        {"position": [0.0, 0.0, 5.0], "offset": [0.0, 0.0, 0.0], "joint_target": [1.0, 1.0]},
        {"position": [3.0, 0.0, 5.0], "offset": [3.0, 0.0, 0.0], "joint_target": [1.0, 1.0]},
        {"position": [0.0, 3.0, 5.0], "offset": [0.0, 3.0, 0.0], "joint_target": [1.0, 1.0]},
    ],
}
TIGHT = {"solver.method": "BDF", "solver.rtol": 1e-9, "solver.atol": 1e-11}
BASES = {"cross": CROSS, "hold": HOLD}

CONTINUOUS = {
    "delay_and_drops": (
        "cross",
        {"faults.message_delay": 0.3, "faults.drop_probability": 0.3, "faults.message_rate": 10.0},
    ),
    "sensing_noise": (
        "cross",
        {
            "faults.sensing.position_noise": 0.02,
            "faults.sensing.velocity_noise": 0.02,
            "faults.sensing.attitude_noise": 0.005,
            "faults.sensing.noise_rate": 10.0,
        },
    ),
    "hover_and_range": (
        "cross",
        {
            "faults.agent_failure": [{"agent": 0, "time": 0.0, "mode": "hover"}],
            "faults.sensing.range": 0.8,
        },
    ),
    "fall_and_edge_loss": (
        "cross",
        {
            "faults.agent_failure": [{"agent": 0, "time": 0.4, "mode": "fall"}],
            "faults.edge_loss": [{"edge": [1, 2], "time": 0.6}],
        },
    ),
    "wind_and_gust": (
        "hold",
        {
            "faults.wind.velocity": [4.0, 0.0, 0.0],
            "faults.wind.gusts": [{"time": 0.3, "duration": 0.5, "velocity": [0.0, 6.0, 0.0]}],
        },
    ),
    "turbulence": (
        "hold",
        {"faults.wind.turbulence.intensity": 3.0, "faults.wind.turbulence.correlation_length": 2.0},
    ),
    "actuator_limits": (
        "hold",
        {"faults.actuators.thrust_max": 5.6, "faults.actuators.joint_torque_limit": 0.5},
    ),
}


def _run(
    base: dict,
    duration: float,
    overrides: dict,
    scenario: str = "example2-smooth",
    agents: int | None = None,
    oracle: bool = False,
):
    """The run on the compiled path, or on the numpy oracle (``oracle``)."""
    ov = {**base, "duration": duration, **overrides}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(scenario, overrides=ov, agents=agents)
        return simulate_reference(scn) if oracle else simulate(scn)


@pytest.fixture(scope="module")
def nominal() -> dict:
    return {name: _run(base, 1.0, TIGHT) for name, base in BASES.items()}


@pytest.mark.parametrize("kind", list(CONTINUOUS))
def test_continuous_fault_runs_agree_with_the_reference(kind: str, nominal: dict) -> None:
    base_name, faults = CONTINUOUS[kind]
    base = BASES[base_name]
    fast = _run(base, 1.0, {**TIGHT, **faults})
    ref = _run(base, 1.0, {**TIGHT, **faults}, oracle=True)
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    assert fast.status == ref.status == "completed"
    np.testing.assert_array_equal(fast.time, ref.time)
    scale = np.abs(ref.q[-1]).max()
    assert np.abs(fast.q[-1] - ref.q[-1]).max() <= 1e-6 * scale
    assert np.abs(fast.q - ref.q).max() <= 1e-6 * np.abs(ref.q).max()
    assert np.abs(fast.qd - ref.qd).max() <= 1e-6 * max(1.0, np.abs(ref.qd).max())
    # the fault really acts (on both paths alike)
    assert np.abs(ref.q[-1] - nominal[base_name].q[-1]).max() > 1e-2
    a, b = fast.extra["faults"], ref.extra["faults"]
    assert a["events"] == b["events"] and a.get("messages") == b.get("messages")
    assert a.keys() == b.keys()
    if "wind" in b:
        for key, value in b["wind"].items():
            assert a["wind"][key] == pytest.approx(value, rel=1e-6)
    summaries = [summarize(fast)["faults"], summarize(ref)["faults"]]
    for entry in (e for s in summaries for e in s["active"]):
        entry.pop("closest_agent", None)  # agents 1 and 2 cross symmetrically: a tie
    _assert_close(*summaries, rel=1e-5)


def _assert_close(a: object, b: object, rel: float) -> None:
    """Equal structure and strings, numbers to ``rel`` (nested dicts and lists)."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and a.keys() == b.keys()
        for key in b:
            _assert_close(a[key], b[key], rel)
    elif isinstance(b, list | tuple):
        assert isinstance(a, list | tuple) and len(a) == len(b)
        for u, v in zip(a, b, strict=True):
            _assert_close(u, v, rel)
    elif isinstance(b, float) and not isinstance(b, bool):
        assert a == pytest.approx(b, rel=rel, abs=1e-9)
    else:
        assert a == b


SAMPLED = {
    "everything": {
        "faults.drop_probability": 0.4,
        "faults.message_delay": 0.003,
        "faults.sensing.position_noise": 0.02,
        "faults.sensing.velocity_noise": 0.05,
        "faults.sensing.attitude_noise": 0.01,
        "faults.sensing.range": 1.2,
        "faults.wind.velocity": [2.0, 0.0, 0.0],
        "faults.wind.turbulence.intensity": 2.0,
        "faults.agent_failure": [
            {"agent": 0, "time": 0.1, "mode": "fall"},
            {"agent": 2, "time": 0.2, "mode": "hover"},
        ],
        "faults.edge_loss": [{"edge": [1, 3], "time": 0.15}],
        "faults.actuators.thrust_max": 5.0,
    },
    # a wind the same at every body takes the compiled RK4 step with the drag
    "drops_noise_gust": {
        "faults.drop_probability": 0.2,
        "faults.sensing.position_noise": 0.02,
        "faults.wind.velocity": [3.0, 0.0, 0.0],
        "faults.actuators.thrust_max": 4.0,
        "faults.agent_failure": [{"agent": 0, "time": 0.1, "mode": "fall"}],
        "faults.wind.gusts": [{"time": 0.05, "duration": 0.2, "velocity": [0.0, 8.0, 0.0]}],
    },
}


@pytest.mark.parametrize("kind", list(SAMPLED))
def test_sampled_fault_runs_equal_the_reference_to_round_off(kind: str) -> None:
    faults = SAMPLED[kind]
    fast = _run({}, 0.4, faults, "swarm", agents=6)
    ref = _run({}, 0.4, faults, "swarm", agents=6, oracle=True)
    plain = _run({}, 0.4, {}, "swarm", agents=6)
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    assert fast.steps == ref.steps == 400 and fast.status == ref.status == "completed"
    for a, b in [
        (fast.q, ref.q),
        (fast.qd, ref.qd),
        (fast.rotor_thrusts, ref.rotor_thrusts),
        (fast.joint_torques, ref.joint_torques),
        (fast.euler_desired, ref.euler_desired),
    ]:
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
    np.testing.assert_array_equal(fast.saturated, ref.saturated)
    np.testing.assert_array_equal(fast.joint_saturated, ref.joint_saturated)
    assert fast.saturated.any()  # the thrust limit bites
    assert np.all(fast.rotor_thrusts[fast.time > 0.1, 0] == 0.0)  # agent 0 fell
    assert np.abs(fast.q[-1] - plain.q[-1]).max() > 1e-2
    a, b = fast.extra["faults"], ref.extra["faults"]
    assert a["events"] == b["events"] and a["messages"] == b["messages"]
    assert a.keys() == b.keys()
    _assert_close(a["failed"], b["failed"], rel=1e-12)
    _assert_close(a["wind"], b["wind"], rel=1e-12)


def test_drops_at_the_links_are_the_reference_matrix_draws() -> None:
    n, seed = 37, 11
    rng = np.random.default_rng(0)
    flat = np.unique(rng.integers(0, n * n, 200))
    for slot in (0, 1, 2**20 + 3):
        whole = counter_generator(seed, STREAM_DROP, slot).random((n, n)).ravel()
        np.testing.assert_array_equal(philox_uniform(seed, (STREAM_DROP, slot), flat), whole[flat])
    matrix, links = Drops(seed, 0.3, n), Drops(seed, 0.3, n, flat.astype(np.int64))
    for slot in range(5):
        np.testing.assert_array_equal(links(slot), matrix(slot).ravel()[flat])


def test_the_jacobian_under_faults_is_the_derivative_of_the_rhs(monkeypatch) -> None:
    """Stale links (a delay), a hovering agent, a sensing range's fade and sensing noise:
    the exact Jacobian equals central differences of the right-hand side, and the sparse
    (large-team) assembly equals the dense one."""
    from quadmanip.scenario.build import build_fast_team
    from quadmanip.sim.fast import team as fast_team

    faults = {
        "faults.message_delay": 0.3,
        "faults.sensing.range": 0.8,
        "faults.sensing.position_noise": 0.01,
        "faults.sensing.velocity_noise": 0.01,
        "faults.agent_failure": [{"agent": 2, "time": 0.0, "mode": "hover"}],
    }
    scenario = load_scenario("example2-smooth", overrides={**CROSS, **faults})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team, x0, _, _ = build_fast_team(scenario)
        monkeypatch.setattr(fast_team, "SMALL_TEAM", 0)
        monkeypatch.setattr(fast_team, "DENSE_GRAPH_MAX", 0)
        sparse, _, _, _ = build_fast_team(scenario)
    assert team.small and not sparse.small
    x = x0.copy()
    x[1, 0:3] = [-0.76, 0.05, 5.0]  # inside the range's fade (0.72 … 0.8 m) of agent 0
    x[2, 0:3] = [1.0, 0.1, 5.0]  # within R of agent 0, outside the range
    x += np.random.default_rng(1).normal(0.0, 0.05, x.shape)
    t = 0.2  # messages from t − τ < 0: the initial state (not the state evaluated)
    for fast in (team, sparse):
        fast.faults.start(0.0, x0)
    jac = team.jacobian(t, x)
    np.testing.assert_allclose(
        sparse.jacobian(t, x).toarray(), jac, rtol=0, atol=1e-12 * np.abs(jac).max()
    )
    y = x.ravel()
    fd = np.empty_like(jac)
    for c in range(y.size):
        h = 1e-6 * max(1.0, abs(y[c]))
        yp, ym = y.copy(), y.copy()
        yp[c] += h
        ym[c] -= h
        fd[:, c] = (team.rhs(t, yp) - team.rhs(t, ym)) / (2 * h)
    assert np.abs(jac - fd).max() <= 1e-7 * np.abs(jac).max()


def test_the_compiled_draws_equal_the_numpy_ones() -> None:
    from quadmanip.model.compiled import _compiler
    from quadmanip.sim.faults import philox

    assert (philox._native() is not None) == (_compiler() is not None)
    flat = np.arange(0, 5000, 7, dtype=np.int64)
    k0, k1 = philox._key([3, STREAM_DROP, 9])
    np.testing.assert_array_equal(
        philox.uniform_at([3, STREAM_DROP, 9], flat), philox.uniform_numpy(k0, k1, flat)
    )
    np.testing.assert_array_equal(
        philox.uniform_numpy(k0, k1, flat), counter_generator(3, STREAM_DROP, 9).random(5000)[flat]
    )
