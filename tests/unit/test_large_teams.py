"""Large teams without (T, n, n) arrays: metrics, result files and streaming (issue 4)."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

from quadmanip.analysis import metrics
from quadmanip.io.results import load_run, load_summary, to_dataset
from quadmanip.io.stream import LazySeries, TrajectoryStream
from quadmanip.runfolder import write_run
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate
from quadmanip.sim.fast import record
from quadmanip.sim.result import Event, Result

N = 70  # above metrics.DENSE_PAIRS_MAX


def synthetic(n: int = N, samples: int = 40) -> Result:
    """Agents on a line 3 m apart; agents 10 and 11 close to 0.4 m (< r = 1) twice."""
    time = np.arange(samples) * 0.1
    pos = np.zeros((samples, n, 3))
    pos[:, :, 0] = 3.0 * np.arange(n)
    gap = np.full(samples, 3.0)
    gap[5:9] = 0.4
    gap[20:22] = 0.8
    gap[30] = 1.5
    pos[:, 11, 0] = pos[:, 10, 0] + gap
    q = np.concatenate([pos, np.zeros((samples, n, 5))], axis=-1)
    adjacency = np.zeros((n, n))
    idx = np.arange(n - 1)
    adjacency[idx, idx + 1] = adjacency[idx + 1, idx] = 0.5
    z = np.zeros((samples, n, 2))
    return Result(
        time=time,
        q=q,
        qd=np.zeros_like(q),
        euler_desired=np.zeros((samples, n, 3)),
        rotor_thrusts=np.full((samples, n, 4), 4.0),
        joint_torques=z,
        joint_targets=z,
        saturated=np.zeros((samples, n, 4), dtype=bool),
        status="collision",
        events=[Event("collision", 0.55, (10, 11), "x"), Event("collision", 3.05, (10, 11))],
        wall_time=1.0,
        steps=samples,
        rhs_evaluations=4 * samples,
        scenario=None,
        offsets=np.zeros((n, 3)),
        position_adjacency=adjacency,
        detection_radius=2.0,
        safe_distance=1.0,
    )


def test_large_team_metrics_equal_the_dense_ones(monkeypatch) -> None:
    result = synthetic()
    sparse_summary = metrics.summarize(result)
    sparse_episodes = metrics.collision_episodes(result)
    monkeypatch.setattr(metrics, "DENSE_PAIRS_MAX", 10**6)
    dense_summary = metrics.summarize(result)
    assert metrics.collision_episodes(result) == sparse_episodes
    for key in ("min_pair_distance", "min_pair_distance_time", "collisions"):
        assert sparse_summary[key] == pytest.approx(dense_summary[key], abs=1e-12)
    assert sparse_summary["collisions"] == 3  # two sampled episodes + the lone event at 3.05
    dmin, pair = metrics.pair_minimum(result)
    assert dmin[6] == pytest.approx(0.4) and tuple(pair[6]) == (10, 11)


def test_formation_edges_from_sparse_adjacency() -> None:
    import scipy.sparse as sp

    result = synthetic()
    dense = metrics.formation_edges(result)
    sparse = metrics.formation_edges(
        dataclasses.replace(result, position_adjacency=sp.csr_matrix(result.position_adjacency))
    )
    assert dense == sparse == [(i, i + 1) for i in range(N - 1)]


def test_large_team_dataset_keeps_the_closest_pair_not_all_pairs() -> None:
    ds = to_dataset(synthetic())
    assert "pair_distance" not in ds and "agent2" not in ds.dims
    assert ds["min_pair_distance"].dims == ("time",)
    assert ds["min_pair_distance"].values[6] == pytest.approx(0.4)
    assert ds["min_pair"].values[6].tolist() == [10, 11]
    edges = json.loads(ds.attrs["position_edges_json"])
    assert edges[0] == [0, 1, 0.5] and len(edges) == N - 1
    assert "position_adjacency_json" not in ds.attrs


@pytest.mark.parametrize("agents", [5, 80])
def test_streamed_run_writes_the_same_files(tmp_path, monkeypatch, agents: int) -> None:
    """Chunks of two samples streamed to trajectories.nc = the in-memory run's files."""
    monkeypatch.setattr(record, "CHUNK_BYTES", 2 * record.sample_bytes(agents, 16, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario(
            "swarm", agents=agents, overrides={"duration": 0.2, "output.sample_dt": 0.01}
        )
        memory = simulate(scenario)
        sink = TrajectoryStream(tmp_path / "streamed")
        streamed = simulate(scenario, sink=sink)
    assert isinstance(streamed.q, LazySeries) and streamed.q.shape == memory.q.shape
    write_run(memory, tmp_path / "memory", figures=False)
    write_run(streamed, tmp_path / "streamed", figures=False)
    a, b = load_run(tmp_path / "memory"), load_run(tmp_path / "streamed")
    assert sorted(a.data_vars) == sorted(b.data_vars)
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values)
    for key in a.attrs:
        if key != "wall_time":
            assert a.attrs[key] == b.attrs[key], key
    sa, sb = load_summary(tmp_path / "memory"), load_summary(tmp_path / "streamed")
    assert {k: v for k, v in sa.items() if k != "wall_time"} == {
        k: v for k, v in sb.items() if k != "wall_time"
    }
    leftovers = [p.name for p in (tmp_path / "streamed").iterdir() if p.name.startswith(".")]
    assert leftovers == []
