"""The compiled path against the numpy oracle (tests/oracle/; issues 4 and 11).

* at identical states the right-hand side, the signals and the Jacobian agree to round-off;
* a short Example 1 run at tight tolerances agrees in the logged states to 1e-9: the two
  paths step differently (the fast path hands LSODA the exact Jacobian, the reference
  lets it difference the right-hand side), so agreement is at the solver's tolerance;
* sampled-data runs take the same steps in the same order and agree to round-off;
* the sparse (k-d tree, scipy.sparse) evaluation for large teams equals the dense one.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from oracle import simulate_reference
from oracle.build import build_team
from quadmanip.control.graph import make_graph
from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import build_fast_team, simulate
from quadmanip.scenario.generated import SPACING, swarm_positions
from quadmanip.scenario.schema import GraphConfig
from quadmanip.sim.fast import team as fast_team
from quadmanip.sim.fast.build import fastest_loop_rate_fast
from quadmanip.sim.fast.graphs import sparse_adjacency

TIGHT = {"solver.rtol": 1e-10, "solver.atol": 1e-12}


@pytest.fixture(scope="module")
def example1():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("example1")
        team, x0, _, _ = build_team(scenario)
        fast, fx0, _, _ = build_fast_team(scenario)
    return scenario, team, x0, fast, fx0


def _states(x0: np.ndarray, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        x = x0 + rng.normal(0.0, 0.3, x0.shape)
        x[:, 0:3] = x0[:, 0:3] + rng.normal(0.0, 4.0, (x0.shape[0], 3))  # pairs inside R
        out.append(x)
    return out


def test_rhs_and_signals_match_the_reference(example1) -> None:
    _, team, x0, fast, fx0 = example1
    np.testing.assert_array_equal(fx0, x0)
    for k, x in enumerate(_states(x0, 20, seed=1)):
        t = 0.5 * k
        ref, sig_ref = team.derivative(t, x)
        got, sig = fast.derivative(t, x)
        scale = np.abs(ref).max()
        assert np.abs(got - ref).max() <= 1e-12 * scale
        for a, b in [
            (sig.control.u, sig_ref.control.u),
            (sig.control.euler_desired, sig_ref.control.euler_desired),
            (sig.actuation.rotor_thrusts, sig_ref.actuation.rotor_thrusts),
            (sig.actuation.joint_torques, sig_ref.actuation.joint_torques),
        ]:
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
        np.testing.assert_array_equal(sig.control.joint_targets, sig_ref.control.joint_targets)


def test_jacobian_is_the_derivative_of_the_rhs(example1) -> None:
    _, _, x0, fast, _ = example1
    x = _states(x0, 1, seed=2)[0]
    jac = fast.jacobian(1.0, x)
    y = x.ravel()
    fd = np.empty_like(jac)
    for c in range(y.size):
        h = 1e-6 * max(1.0, abs(y[c]))
        yp, ym = y.copy(), y.copy()
        yp[c] += h
        ym[c] -= h
        fd[:, c] = (fast.rhs(1.0, yp) - fast.rhs(1.0, ym)) / (2 * h)
    assert np.abs(jac - fd).max() <= 1e-7 * np.abs(jac).max()


def test_sparse_path_equals_the_dense_one(example1, monkeypatch) -> None:
    """k-d tree pairs, bincount sums, sparse products and a CSC Jacobian: same numbers."""
    scenario, _, x0, dense, _ = example1
    monkeypatch.setattr(fast_team, "SMALL_TEAM", 0)
    monkeypatch.setattr(fast_team, "DENSE_GRAPH_MAX", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sparse, _, _, _ = build_fast_team(scenario)
    assert not sparse.small and dense.small
    for k, x in enumerate(_states(x0, 5, seed=3)):
        a, _ = dense.derivative(0.3 * k, x)
        b, _ = sparse.derivative(0.3 * k, x)
        assert np.abs(a - b).max() <= 1e-13 * np.abs(a).max()
        ja = dense.jacobian(0.3 * k, x)
        jb = sparse.jacobian(0.3 * k, x)
        assert sp.issparse(jb)
        assert np.abs(ja - jb.toarray()).max() <= 1e-12 * np.abs(ja).max()


def test_short_example1_run_matches_the_reference() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fast = simulate(load_scenario("example1", overrides={**TIGHT, "duration": 0.4}))
        ref = simulate_reference(load_scenario("example1", overrides={**TIGHT, "duration": 0.4}))
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    assert fast.status == ref.status == "completed"
    np.testing.assert_array_equal(fast.time, ref.time)
    assert np.abs(fast.q - ref.q).max() < 1e-9
    assert np.abs(fast.qd - ref.qd).max() < 1e-9
    # the exact Jacobian saves LSODA its finite differences
    assert fast.rhs_evaluations < ref.rhs_evaluations / 2


def test_sampled_run_matches_the_reference() -> None:
    overrides = {"duration": 0.3}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fast = simulate(load_scenario("swarm", overrides=overrides, agents=6))
        ref = simulate_reference(load_scenario("swarm", overrides=overrides, agents=6))
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    assert fast.steps == ref.steps == 300 and fast.rhs_evaluations == ref.rhs_evaluations
    np.testing.assert_array_equal(fast.time, ref.time)
    for a, b in [
        (fast.q, ref.q),
        (fast.qd, ref.qd),
        (fast.rotor_thrusts, ref.rotor_thrusts),
        (fast.euler_desired, ref.euler_desired),
    ]:
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
    np.testing.assert_array_equal(fast.saturated, ref.saturated)
    assert fast.extra["min_step_distance"] == pytest.approx(
        ref.extra["min_step_distance"], rel=1e-12
    )


@pytest.mark.parametrize(
    "topology,k",
    [("ring", None), ("path", None), ("star", None), ("k_nearest", 3), ("complete", None)],
)
def test_sparse_graphs_equal_the_dense_ones(topology: str, k: int | None) -> None:
    positions = np.random.default_rng(4).uniform(-5, 5, (9, 3))
    cfg = GraphConfig(topology=topology, weight=0.7, k=k)
    sparse = sparse_adjacency(cfg, positions)
    dense = make_graph(topology, 9, 0.7, positions=positions, k=k)
    np.testing.assert_array_equal(sparse.toarray(), dense.adjacency)


def test_backend_choice(monkeypatch) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # every registered law is compiled (issue 11): the full law runs fast too
        full = load_scenario("example1", overrides={"duration": 0.05, "control.law": "full"})
        assert simulate(full).extra["backend"] == "compiled"
        vm = load_scenario(
            "example1",
            overrides={"duration": 0.05, "control.law": "full", "solver.backend": "casadi-vm"},
        )
        assert simulate(vm).extra["backend"] == "casadi-vm"
        # "reference" is refused in one line: the numpy path is a test oracle now
        with pytest.raises(QuadmanipInputError, match="test oracle") as info:
            load_scenario("example1", overrides={"solver.backend": "reference"})
        assert "\n" not in str(info.value) and "'casadi-vm'" in str(info.value)
        with monkeypatch.context() as patch:  # no compiler: "auto" runs the VM, "fast" refused
            patch.setenv("QUADMANIP_NO_COMPILE", "1")
            assert simulate(full).extra["backend"] == "casadi-vm"
            for name in ("fast", "compiled"):
                with pytest.raises(QuadmanipInputError, match="no C compiler"):  # load or run
                    simulate(
                        load_scenario(
                            "example1",
                            overrides={
                                "duration": 0.05,
                                "control.law": "full",
                                "solver.backend": name,
                            },
                        )
                    )
        # faults are stages of the fast path (issue 11): no fallback for them
        faults = load_scenario(
            "example1", overrides={"duration": 0.05, "faults.message_delay": 0.01}
        )
        assert simulate(faults).extra["backend"] == "compiled"


def test_swarm_scenario_family() -> None:
    starts, offsets = swarm_positions(200, seed=0)
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + 1e9 * np.eye(200)
    assert gaps.min() > 2.0  # every start outside R: no avoidance kick at t = 0
    goal_gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1) + 1e9 * np.eye(200)
    assert goal_gaps.min() == pytest.approx(SPACING)
    # the same density at the start and at the goal: one agent per SPACING³
    volume = np.prod(np.ptp(starts, axis=0) + SPACING)
    assert 0.7 < volume / (200 * SPACING**3) < 1.5
    scenario = load_scenario("swarm", agents=200)
    assert scenario.n_agents == 200 and scenario.robot.preset == "physical"
    assert scenario.control.rate == 1000.0
    with pytest.raises(QuadmanipInputError, match="agents"):
        load_scenario("example1", agents=10)
    # the retuned gains: the fastest loop is far below the 1 kHz rate (T·rate = 0.05)
    fast, _, _, _ = build_fast_team(scenario)
    assert fastest_loop_rate_fast(fast) == pytest.approx(50.0, rel=0.05)


def test_verlet_pair_list_is_the_all_pairs_search() -> None:
    """The large-team pair list (k-d tree + Verlet skin) finds exactly the pairs within R,
    and the avoidance gradient equals the all-pairs one of control.avoidance to 1e-12."""
    from quadmanip.control.avoidance import avoidance_gradient

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team, x0, _, _ = build_fast_team(load_scenario("swarm", agents=150))
    assert not team.small
    big_r, r = team.avoidance
    rng = np.random.default_rng(5)
    p = np.ascontiguousarray(x0[:, 0:3])
    found = 0
    for step in range(120):
        p = p + rng.normal(0.0, 0.02 if step % 40 else 0.4, p.shape)  # mostly small moves
        pairs = team.pairs(p)
        got = set(zip(pairs.i.tolist(), pairs.j.tolist(), strict=True))
        d = np.linalg.norm(p[:, None] - p[None], axis=-1)
        i, j = np.nonzero(np.triu(d <= big_r, k=1))
        assert got == set(zip(i.tolist(), j.tolist(), strict=True))
        found += len(got)
        ref = avoidance_gradient(p, big_r, r, method="all_pairs")
        np.testing.assert_allclose(
            team.avoidance_gradient(p, pairs), ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max())
        )
    assert found > 1000  # pairs inside R at most steps
    assert 1 < team.list_builds < 120  # rebuilt when needed, not every step


def test_cli_runs_a_sized_swarm_with_decimated_logging(tmp_path) -> None:
    import json

    from quadmanip.cli import main
    from quadmanip.io.results import load_run

    out = tmp_path / "swarm"
    rc = main(
        [
            "run",
            "swarm",
            "--agents",
            "5",
            "--duration",
            "0.2",
            "--log-every",
            "0.05",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["n_agents"] == 5
    assert summary["collisions"] == 0
    np.testing.assert_allclose(load_run(out)["time"].values, [0.0, 0.05, 0.1, 0.15, 0.2])
    assert main(["check", "example1", "--agents", "3"]) == 2  # only generated scenarios
