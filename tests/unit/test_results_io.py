"""Run summaries, the run folder (summary.json, trajectories.nc, figures) and its safety rules.

The Result is synthetic, so every number has a hand computation: four agents on the line
y = 0 fly straight (s = min(t/10, 1)) to the corners of a 2 m square centred at
c = (0.5, 0.25, 1.5), with the ring graph along the square's sides.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadmanip.analysis.metrics import (
    FORMATION_TOLERANCE,
    formation_error,
    summarize,
    tilt_deg,
)
from quadmanip.errors import QuadmanipInputError
from quadmanip.io.results import (
    atomic_write_bytes,
    atomic_write_text,
    load_run,
    load_summary,
)
from quadmanip.runfolder import write_run
from quadmanip.scenario.schema import AgentConfig, AvoidanceConfig, RobotConfig, Scenario
from quadmanip.sim.result import Event, Result

T = 200
DT = 0.1
STARTS = np.array([[-3.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [3.0, 0.0, 1.0]])
OFFSETS = np.array([[-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0]])
CENTRE = np.array([0.5, 0.25, 1.5])
RING = np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]], dtype=float) * 0.5
SWITCH = 12.0  # joint targets step from 0 to JOINT_TARGET at this time
JOINT_TARGET = np.array([0.5, 1.0])
TAU = 1.0  # joints approach their targets as exp(-(t - SWITCH) / TAU)


def make_result(
    safe_distance: float = 0.5,
    component: bool = False,
    events: list[Event] | None = None,
    joint_target: np.ndarray = JOINT_TARGET,
) -> Result:
    n, p = 4, 2
    time = np.round(np.arange(T) * DT, 10)
    s = np.minimum(time / 10.0, 1.0)[:, None, None]
    goals = OFFSETS + CENTRE
    pos = STARTS[None] + (goals - STARTS)[None] * s  # (T, n, 3)
    vel = np.where(time[:, None, None] < 10.0, (goals - STARTS)[None] / 10.0, 0.0)

    euler = np.zeros((T, n, 3))
    euler[:, :, 0] = 0.01 * np.sin(time)[:, None]
    euler[30, 2] = [0.2, 0.1, 0.3]  # the largest tilt: agent 3 at t = 3 s

    targets = np.where(time[:, None, None] >= SWITCH, joint_target, 0.0) * np.ones((T, n, p))
    decay = np.where(time >= SWITCH, np.exp(-(time - SWITCH) / TAU), 1.0)[:, None, None]
    alpha = targets * (1.0 - decay)

    q = np.concatenate([pos, euler, alpha], axis=-1)
    qd = np.concatenate([vel, np.zeros((T, n, 3 + p))], axis=-1)
    rotor = np.arange(4)[None, None, :]
    thrusts = 3.0 + 0.5 * np.sin(time[:, None, None] + rotor) + 0.1 * np.arange(n)[None, :, None]
    saturated = np.zeros((T, n, 4), dtype=bool)
    saturated[:20, 0, 0] = True
    torques = 0.2 * np.cos(time)[:, None, None] * np.ones((T, n, p))

    scenario = Scenario(
        name="synthetic-square",
        duration=float(time[-1]),
        robot=RobotConfig(component=component),
        agents=[
            AgentConfig(
                position=tuple(STARTS[i]), offset=tuple(OFFSETS[i]), joint_target=list(joint_target)
            )
            for i in range(n)
        ],
        avoidance=AvoidanceConfig(detection_radius=1.2, safe_distance=safe_distance),
    )
    return Result(
        time=time,
        q=q,
        qd=qd,
        euler_desired=0.5 * euler,
        rotor_thrusts=thrusts,
        joint_torques=torques,
        joint_targets=targets,
        saturated=saturated,
        status="completed",
        events=list(events or []),
        wall_time=1.5,
        steps=T,
        rhs_evaluations=1234,
        scenario=scenario,
        offsets=OFFSETS.copy(),
        position_adjacency=RING.copy(),
        detection_radius=1.2,
        safe_distance=safe_distance,
    )


def _assert_plain(value: object) -> None:
    """Only JSON's own types, and no NaN or infinity."""
    if isinstance(value, dict):
        for k, v in value.items():
            assert isinstance(k, str)
            _assert_plain(v)
    elif isinstance(value, list):
        for v in value:
            _assert_plain(v)
    elif isinstance(value, float):
        assert type(value) is float and math.isfinite(value)
    else:
        assert value is None or type(value) in (int, str, bool), type(value)


# ----------------------------------------------------------------- summary numbers
def test_summary_matches_hand_computation() -> None:
    result = make_result()
    s = summarize(result)
    _assert_plain(s)
    json.dumps(s, allow_nan=False)

    assert s["status"] == "completed"
    assert s["sim_time"] == pytest.approx(19.9)
    assert (s["wall_time"], s["steps"], s["rhs_evaluations"], s["n_agents"]) == (1.5, 200, 1234, 4)
    assert (s["safe_distance"], s["detection_radius"]) == (0.5, 1.2)

    # Pairs (1,2) and (3,4) come closest at s = 1/2: sqrt(4(1-s)^2 + 4s^2) = sqrt(2).
    assert s["min_pair_distance"] == pytest.approx(math.sqrt(2.0), abs=1e-12)
    assert s["min_pair_distance_time"] == pytest.approx(5.0)
    assert s["collisions"] == 0

    # Edge errors shrink as (1 - s) times their initial value, the largest being 4 m on
    # edge (1,4): below 0.05 m once 1 - t/10 < 0.05/4, i.e. t > 9.875, first sample 9.9.
    err = formation_error(result)
    assert err.shape == (T,)
    assert err[0] == pytest.approx(4.0)
    assert err[98] == pytest.approx(0.08) and err[99] == pytest.approx(0.04)
    assert s["formation_time"] == pytest.approx(9.9)
    assert s["formation_tolerance"] == FORMATION_TOLERANCE == 0.05
    assert s["formation_error_final"] == pytest.approx(0.0, abs=1e-12)
    # Centroid (0, 0, 1) -> (0.5, 0.25, 1.5).
    assert s["formation_centroid_drift"] == pytest.approx(0.75)

    tilt = tilt_deg(result)
    assert tilt.shape == (T, 4)
    expected_tilt = math.degrees(math.acos(math.cos(0.2) * math.cos(0.1)))
    assert tilt[30, 2] == pytest.approx(expected_tilt)
    assert s["max_tilt_deg"] == pytest.approx(expected_tilt)

    assert s["rotor_thrust_min"] == pytest.approx(result.rotor_thrusts.min())
    assert s["rotor_thrust_max"] == pytest.approx(result.rotor_thrusts.max())
    assert s["saturated_fraction"] == pytest.approx(20 / (T * 4 * 4))

    # Joint 2 steps by 1 rad at t = 12 and decays as exp(-(t-12)): below 0.01 rad once
    # t - 12 > ln 100 = 4.605, first sample 16.7; at t = 19.9 the error is exp(-7.9).
    assert s["joint_time"] == pytest.approx(16.7)
    assert s["joint_tolerance"] == 0.01
    assert s["joint_error_final"] == pytest.approx(math.exp(-7.9), rel=1e-9)
    assert s["events"] == []


def test_never_settled_gives_none() -> None:
    result = make_result()
    result.q[-1, 0, 0] += 1.0  # the last sample is out of formation
    result.q[-1, 0, 6] += 0.5
    s = summarize(result)
    assert s["formation_time"] is None
    assert s["joint_time"] is None
    assert s["formation_error_final"] == pytest.approx(1.0, abs=1e-9)
    assert s["joint_error_final"] == pytest.approx(0.5, abs=1e-3)


def test_collision_episodes_from_samples_and_events() -> None:
    # With r = 1.5 pairs (1,2) and (3,4) each dip below r once; the event of pair (1,2) at
    # t = 5 is the same episode, the one of pair (1,3) at t = 15 is a new one.
    events = [
        Event("collision", 5.0, (0, 1), "pair 1-2"),
        Event("collision", 15.0, (2, 0), "pair 1-3"),
        Event("collision", 15.01, (0, 2), "pair 1-3 again, same step"),
        Event("flipped", 16.0, (3,), "not a collision"),
    ]
    s = summarize(make_result(safe_distance=1.5, events=events))
    assert s["collisions"] == 3
    assert s["min_pair_distance"] == pytest.approx(math.sqrt(2.0))
    assert [e["kind"] for e in s["events"]] == ["collision", "collision", "collision", "flipped"]
    assert s["events"][1] == {
        "kind": "collision",
        "time": 15.0,
        "agents": [2, 0],
        "message": "pair 1-3",
    }
    _assert_plain(s)


def test_single_agent_and_non_finite_values() -> None:
    full = make_result()
    one = Result(
        time=full.time,
        q=full.q[:, :1].copy(),
        qd=full.qd[:, :1],
        euler_desired=full.euler_desired[:, :1],
        rotor_thrusts=full.rotor_thrusts[:, :1].copy(),
        joint_torques=full.joint_torques[:, :1],
        joint_targets=full.joint_targets[:, :1],
        saturated=full.saturated[:, :1],
        status="diverged",
        events=[Event("diverged", float("nan"), (0,))],
        wall_time=0.1,
        steps=3,
        rhs_evaluations=9,
        scenario=None,
        offsets=OFFSETS[:1],
        position_adjacency=np.zeros((1, 1)),
        detection_radius=1.2,
        safe_distance=0.5,
    )
    one.rotor_thrusts[5, 0, 2] = np.nan
    s = summarize(one)
    _assert_plain(s)
    json.dumps(s, allow_nan=False)
    assert s["min_pair_distance"] is None and s["min_pair_distance_time"] is None
    assert s["formation_error_final"] is None and s["formation_time"] is None
    assert s["collisions"] == 0
    assert s["rotor_thrust_min"] == pytest.approx(np.nanmin(one.rotor_thrusts))
    assert s["events"][0]["time"] is None


# ----------------------------------------------------------------- the run folder
def test_write_run_and_netcdf_round_trip(tmp_path) -> None:
    result = make_result()
    out = tmp_path / "run"
    paths = write_run(result, out, figures=False)
    assert paths["summary"] == out / "summary.json"
    assert paths["trajectories"] == out / "trajectories.nc"
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectories.nc"]

    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(json.dumps(summarize(result)))
    assert load_summary(out) == summary
    assert (out / "summary.json").read_text().startswith("{\n  ")  # indented

    ds = load_run(out)
    assert dict(ds.sizes) == {
        "time": T,
        "agent": 4,
        "agent2": 4,
        "dof": 8,
        "euler": 3,
        "rotor": 4,
        "joint": 2,
    }
    assert list(ds["q"].coords["dof"].values) == [
        "x",
        "y",
        "z",
        "phi",
        "theta",
        "psi",
        "alpha1",
        "alpha2",
    ]
    assert list(ds.coords["rotor"].values) == [1, 2, 3, 4]
    assert list(ds.coords["joint"].values) == ["alpha1", "alpha2"]
    assert list(ds.coords["euler"].values) == ["phi", "theta", "psi"]
    assert ds["q"].dims == ds["qd"].dims == ("time", "agent", "dof")
    np.testing.assert_array_equal(ds["time"].values, result.time)
    np.testing.assert_array_equal(ds["q"].values, result.q)
    np.testing.assert_array_equal(ds["qd"].values, result.qd)
    np.testing.assert_array_equal(ds["euler_desired"].values, result.euler_desired)
    np.testing.assert_array_equal(ds["rotor_thrusts"].values, result.rotor_thrusts)
    np.testing.assert_array_equal(ds["joint_torques"].values, result.joint_torques)
    np.testing.assert_array_equal(ds["joint_targets"].values, result.joint_targets)
    assert ds["saturated"].dtype == np.int8
    np.testing.assert_array_equal(ds["saturated"].values.astype(bool), result.saturated)
    assert ds["pair_distance"].dims == ("time", "agent", "agent2")
    np.testing.assert_allclose(ds["pair_distance"].values, result.pair_distances())
    assert ds["q"].sel(dof="z", agent=2).values[-1] == pytest.approx(1.5)

    assert ds.attrs["status"] == "completed"
    assert ds.attrs["quadmanip_version"]
    scenario = json.loads(ds.attrs["scenario_json"])
    assert scenario == result.scenario.model_dump(mode="json")
    assert Scenario.model_validate(scenario) == result.scenario
    np.testing.assert_array_equal(json.loads(ds.attrs["offsets_json"]), OFFSETS)
    np.testing.assert_array_equal(json.loads(ds.attrs["position_adjacency_json"]), RING)


def test_refuses_to_overwrite_an_earlier_run(tmp_path) -> None:
    out = tmp_path / "run"
    write_run(make_result(), out, figures=False)
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}

    other = make_result(safe_distance=1.5)
    with pytest.raises(QuadmanipInputError) as info:
        write_run(other, out)
    assert str(info.value) == (
        f"{out}: holds an earlier run; pass overwrite=True (--overwrite on the command line) "
        "to replace it, or choose another folder (--out)"
    )
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    assert after == before  # nothing written, not even figures/ or a temporary file

    # Either file alone marks an earlier run.
    (out / "summary.json").unlink()
    with pytest.raises(QuadmanipInputError, match="holds an earlier run"):
        write_run(other, out, figures=False)


def test_overwrite_replaces_the_run(tmp_path) -> None:
    out = tmp_path / "run"
    write_run(make_result(), out, figures=False)
    write_run(make_result(safe_distance=1.5), out, overwrite=True, figures=False)
    summary = load_summary(out)
    assert summary["safe_distance"] == 1.5 and summary["collisions"] == 2
    assert load_run(out).attrs["safe_distance"] == 1.5
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectories.nc"]


def test_figures_are_written(tmp_path) -> None:
    out = tmp_path / "run"
    paths = write_run(make_result(), out)
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == [
        "clearance.png",
        "distances.png",
        "euler.png",
        "joints.png",
        "positions.png",
        "thrusts.png",
        "torques.png",
        "trajectory.png",
    ]
    for name in names:
        data = (out / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 5_000, name
    assert paths["trajectory"] == out / "figures" / "trajectory.png"
    assert paths["figures"] == out / "figures"


def test_component_run_adds_the_3d_snapshots(tmp_path) -> None:
    out = tmp_path / "run"
    write_run(make_result(component=True, joint_target=np.array([0.0, math.pi / 2])), out)
    figs = out / "figures"
    for name in ("start_3d.png", "end_3d.png"):
        data = (figs / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
    assert len(list(figs.iterdir())) == 10  # with clearance.png

    # Overwriting with a run without a component leaves no stale snapshot behind, nor
    # the figures an earlier version wrote under the old names.
    (figs / "fig10_thrusts.png").write_bytes(b"old")
    write_run(make_result(), out, overwrite=True)
    assert not (figs / "start_3d.png").exists()
    assert not (figs / "fig10_thrusts.png").exists()
    assert len(list(figs.iterdir())) == 8  # with clearance.png


def test_atomic_helpers_leave_only_the_target(tmp_path) -> None:
    target = tmp_path / "sub" / "a.json"
    atomic_write_text(target, '{"a": 1}\n')
    assert target.read_text() == '{"a": 1}\n'
    atomic_write_bytes(target, b"replaced")
    assert target.read_bytes() == b"replaced"
    assert [p.name for p in target.parent.iterdir()] == ["a.json"]

    class Boom(Exception):
        pass

    from quadmanip.io.results import atomic_output

    with pytest.raises(Boom), atomic_output(target) as tmp:
        tmp.write_bytes(b"half")
        raise Boom
    assert target.read_bytes() == b"replaced"
    assert [p.name for p in target.parent.iterdir()] == ["a.json"]
