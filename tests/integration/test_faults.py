"""Faults in flight and interrupted work (issue 6): every fault's effect is real.

Short runs (1-4 s) of small teams of Example 2's robots (the plate makes the arm loop
slow enough to integrate cheaply), on the default (compiled fast) path, where faults are
stages of the loop; tests/integration/test_fault_stages.py checks that it agrees with
the numpy oracle (tests/oracle/) fault by fault. Baselines run on the same path as the fault runs.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from quadmanip.analysis.metrics import summarize
from quadmanip.errors import QuadmanipInputError
from quadmanip.io.results import load_run, load_summary
from quadmanip.runfolder import write_run
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate
from quadmanip.sim.faults import SensingNoise, Wind, body_kinematics

BASE = "example2-smooth"
FAST = {"control.consensus_soft_start": 0.0, "joint_reference.switch_time": 100.0}
ARM = [0.0, 0.0]

# Agent 0 sits at the origin; 1 and 2 swap sides through it (offsets ±1.5 m on x).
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
# Three agents already in formation, 3 m apart (R = 1.5 m): at rest without faults.
HOLD = {
    **FAST,
    "agents": [
        {"position": [0.0, 0.0, 5.0], "offset": [0.0, 0.0, 0.0], "joint_target": ARM},
        {"position": [3.0, 0.0, 5.0], "offset": [3.0, 0.0, 0.0], "joint_target": ARM},
        {"position": [0.0, 3.0, 5.0], "offset": [0.0, 3.0, 0.0], "joint_target": ARM},
    ],
}
BDF = {"solver.method": "BDF"}
HOVER_0 = {"faults.agent_failure": [{"agent": 0, "time": 0.0, "mode": "hover"}]}


def run(base: dict, duration: float, **overrides: object):
    scenario = load_scenario(BASE, overrides={**base, "duration": duration, **overrides})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario)


def faults_of(result) -> dict:
    return summarize(result)["faults"]


def active(result, kind: str) -> dict:
    entries = [f for f in faults_of(result)["active"] if f["type"] == kind]
    assert entries, faults_of(result)
    return entries[0]


# ----------------------------------------------------------------- communication
def test_edge_loss_changes_the_trajectory_only_after_it_happens() -> None:
    base = run(CROSS, 2.0)
    lost = run(CROSS, 2.0, **{"faults.edge_loss": [{"edge": [1, 2], "time": 1.0}]})
    assert lost.status == "completed"
    before = base.time < 0.9
    assert np.abs(lost.q[before] - base.q[before]).max() < 1e-12
    assert np.abs(lost.q[-1] - base.q[-1]).max() > 1e-3
    entry = active(lost, "edge_loss")
    assert entry["applied"] and "position edge (1, 2) lost" in entry["what"]
    assert faults_of(base) == {"active": []}
    from oracle.build import build_team

    scenario = load_scenario(
        BASE,
        overrides={
            **CROSS,
            "faults.edge_loss": [{"edge": [1, 2], "time": 1.0, "graphs": "position"}],
        },
    )
    model = build_team(scenario)[0].faults
    assert model.adjacency_at(0.5)[1, 2] > 0 and model.adjacency_at(1.0)[1, 2] == 0
    assert model.adjacency_at(2.0, "velocity")[1, 2] > 0


def test_message_delay_changes_the_consensus() -> None:
    base = run(CROSS, 1.5, **BDF)
    late = run(CROSS, 1.5, **BDF, **{"faults.message_delay": 0.3})
    assert late.status == "completed"
    assert np.abs(late.q[-1, :, :3] - base.q[-1, :, :3]).max() > 1e-3
    assert active(late, "message_delay")["delay"] == 0.3


def test_message_drops_are_seeded_and_counted() -> None:
    sampled = {**CROSS, "control.rate": 500.0}
    base = run(sampled, 1.5)
    drop = {"faults.drop_probability": 0.5, "faults.seed": 7}
    a = run(sampled, 1.5, **drop)
    b = run(sampled, 1.5, **drop)
    assert np.array_equal(a.q, b.q)  # the same seed, the same losses, bit for bit
    assert np.abs(a.q - base.q).max() > 1e-4
    entry = active(a, "message_drop")
    assert 0.4 < entry["dropped_fraction"] < 0.6 and entry["sent"] > 1000


# ----------------------------------------------------------------- agent failures
@pytest.fixture(scope="module")
def hover_run():
    return run(CROSS, 3.0, **HOVER_0)


def test_a_hovering_failed_agent_holds_and_the_others_avoid_it(hover_run) -> None:
    r = hover_run
    assert r.status == "completed" and summarize(r)["collisions"] == 0
    assert np.abs(r.positions[:, 0] - r.positions[0, 0]).max() < 0.05  # it holds its place
    d = np.linalg.norm(r.positions[:, 1:] - r.positions[:, [0]], axis=-1)
    assert d.min() < 1.5 and d.min() > 0.5  # sensed inside R, kept outside r
    entry = active(r, "agent_failure")
    assert entry["mode"] == "hover" and entry["applied"]
    assert entry["min_distance_to_others"] > 0.5
    outcome = faults_of(r)["outcome"]
    assert outcome["formation_agents"] == [1, 2] and outcome["collisions"] == 0
    # Without the avoidance term the same crossing hits the failed agent.
    blind = run(CROSS, 3.0, **HOVER_0, **{"avoidance.enabled": False})
    assert blind.status == "collision" and 0 in blind.events[-1].agents


def test_a_failed_agent_falls_and_is_not_flagged_as_flipped() -> None:
    fall = {"faults.agent_failure": [{"agent": 0, "time": 0.5, "mode": "fall"}]}
    r = run(CROSS, 2.0, **fall)
    assert r.status == "completed"
    drop = r.positions[0, 0, 2] - r.positions[-1, 0, 2]
    assert drop == pytest.approx(0.5 * 9.81 * 1.5**2, rel=0.05)  # free fall from t = 0.5
    assert np.all(r.rotor_thrusts[r.time > 0.5, 0] == 0.0)
    entry = active(r, "agent_failure")
    assert entry["mode"] == "fall" and entry["displacement_since_failure"] > 10.0


# ----------------------------------------------------------------- sensing
def test_sensing_noise_reproduces_with_its_seed_and_differs_with_another() -> None:
    noise = {
        "faults.sensing.position_noise": 0.05,
        "faults.sensing.velocity_noise": 0.02,
        "faults.sensing.attitude_noise": 0.01,
        "faults.sensing.noise_rate": 10.0,
    }
    a = run(HOLD, 0.5, **BDF, **{**noise, "faults.seed": 1})
    b = run(HOLD, 0.5, **BDF, **{**noise, "faults.seed": 1})
    c = run(HOLD, 0.5, **BDF, **{**noise, "faults.seed": 2})
    assert a.status == b.status == c.status == "completed"
    assert np.array_equal(a.q, b.q) and np.array_equal(a.rotor_thrusts, b.rotor_thrusts)
    assert np.abs(a.q - c.q).max() > 1e-4
    assert np.abs(a.q[-1] - a.q[0]).max() > 1e-4  # the team at rest now moves
    assert active(a, "sensing_noise")["seed"] == 1


def test_noise_is_a_smooth_gaussian_function_of_time() -> None:
    noise = SensingNoise(seed=3, n=2, sigma_p=0.1, sigma_a=0.02, sigma_v=0.05, rate=50.0)
    t = np.linspace(0.0, 200.0, 40_001)
    z = np.array([noise(float(s)) for s in t])
    assert np.array_equal(z[123], SensingNoise(3, 2, 0.1, 0.02, 0.05, 50.0)(float(t[123])))
    std = z.reshape(len(t), -1).std(axis=0).reshape(2, 9)
    assert np.allclose(std[:, 0:3], 0.1, rtol=0.1) and np.allclose(std[:, 3:6], 0.02, rtol=0.1)
    assert np.allclose(std[:, 6:9], 0.05, rtol=0.1)
    # smooth and correlated over about one knot (20 ms), independent a few knots apart
    x = z[:, 0, 0]
    assert np.sqrt(np.mean(np.diff(x) ** 2)) < 0.4 * 0.1  # white noise: √2 σ
    assert np.corrcoef(x[:-1], x[1:])[0, 1] > 0.9
    assert abs(np.corrcoef(x[:-20], x[20:])[0, 1]) < 0.05


def test_a_sensing_range_below_R_lets_agents_come_closer(hover_run) -> None:
    short = run(CROSS, 3.0, **{**HOVER_0, "faults.sensing.range": 0.8})
    d_full = summarize(hover_run)["min_pair_distance"]
    d_short = summarize(short)["min_pair_distance"]
    assert d_short < d_full - 0.05
    assert active(short, "sensing_range")["range"] == 0.8
    # a range at or beyond R changes nothing (up to round-off)
    wide = run(CROSS, 1.0, **{**HOVER_0, "faults.sensing.range": 5.0})
    k = len(wide.time)
    assert np.abs(wide.q - hover_run.q[:k]).max() < 1e-8


# ----------------------------------------------------------------- wind
def test_constant_wind_displaces_the_formation_downwind() -> None:
    base = run(HOLD, 2.0)
    windy = run(HOLD, 2.0, **{"faults.wind.velocity": [4.0, 0.0, 0.0]})
    assert np.abs(base.positions[-1] - base.positions[0]).max() < 1e-3
    shift = windy.positions[-1] - windy.positions[0]
    assert np.all(shift[:, 0] > 0.3)  # every agent blown along +x
    assert summarize(windy)["formation_error_final"] < 0.05  # uniform wind: shape kept
    entry = active(windy, "wind")
    assert entry["max_wind_speed"] == pytest.approx(4.0) and entry["max_drag_force"] > 1.0


def test_gusts_act_only_on_their_window_and_turbulence_deforms_the_formation() -> None:
    gust = {"faults.wind.gusts": [{"time": 0.5, "duration": 1.0, "velocity": [0.0, 6.0, 0.0]}]}
    g = run(HOLD, 2.0, **gust)
    calm = g.time <= 0.5
    assert np.abs(g.positions[calm] - g.positions[0]).max() < 1e-6
    assert np.all(g.positions[-1, :, 1] - g.positions[0, :, 1] > 0.1)
    turb = {
        "faults.wind.turbulence.intensity": 3.0,
        "faults.wind.turbulence.correlation_length": 2.0,
    }
    t = run(HOLD, 2.0, **turb)
    assert summarize(t)["formation_error_final"] > 1e-3  # bodies apart see different wind


def test_wind_model_gust_shape_turbulence_variance_and_jacobians() -> None:
    scenario = load_scenario(
        BASE,
        overrides={
            "faults.wind.gusts": [{"time": 1.0, "duration": 2.0, "velocity": [0.0, 0.0, 2.0]}],
            "faults.wind.turbulence.intensity": 1.5,
        },
    )
    wind = Wind.from_config(scenario.faults.wind, seed=11)
    assert np.allclose(wind.gust(2.0), [0.0, 0.0, 2.0]) and np.allclose(wind.gust(0.5), 0.0)
    assert wind.breakpoints() == [1.0, 3.0]
    times = np.linspace(0.0, 4000.0, 200_001)
    u = np.array([wind(float(s), np.zeros(3)) for s in times[::10]]) - wind.constant
    u -= np.array([wind.gust(float(s)) for s in times[::10]])
    assert np.allclose(u.std(axis=0), 1.5, rtol=0.15)
    # the COM Jacobians the drag uses match finite differences of the body poses
    from quadmanip.scenario.build import robot_spec
    from quadmanip.sim.setup import robot_for

    robot = robot_for(robot_spec(scenario))
    rng = np.random.default_rng(0)
    q = rng.normal(size=robot.n_dof) * 0.3
    _, _, jac = body_kinematics(robot)(q[None], np.zeros((1, robot.n_dof)))
    h = 1e-6
    for k in range(robot.n_dof):
        dq = np.zeros(robot.n_dof)
        dq[k] = h
        plus, minus = robot.body_poses(q + dq), robot.body_poses(q - dq)
        fd = np.concatenate(
            [(plus[b]["com"] - minus[b]["com"]) / (2 * h) for b in robot.body_names]
        )
        assert np.allclose(jac[0][:, k], fd, atol=1e-6)


# ----------------------------------------------------------------- actuators
def test_actuator_limits_clip_and_count_saturation() -> None:
    moving = {
        **HOLD,
        "joint_reference.switch_time": 0.0,
        "joint_reference.shape": "ramp",
        "joint_reference.ramp_duration": 0.5,
    }
    moving["agents"] = [{**a, "joint_target": [1.0, 1.0]} for a in HOLD["agents"]]
    limits = {"faults.actuators.thrust_max": 5.6, "faults.actuators.joint_torque_limit": 0.5}
    r = run(moving, 1.0, **limits)
    s = summarize(r)
    assert s["rotor_thrust_max"] <= 5.6 + 1e-12
    assert np.abs(r.joint_torques).max() <= 0.5 + 1e-12
    assert s["saturated_fraction"] > 0.0 and s["joint_saturated_fraction"] > 0.0
    entry = active(r, "actuator_limits")
    assert entry["joint_saturated_fraction"] == s["joint_saturated_fraction"]


def test_bad_fault_settings_are_input_errors() -> None:
    with pytest.raises(QuadmanipInputError, match=r"faults\.edge_loss\.0\.edge"):
        load_scenario("example1", overrides={"faults.edge_loss": [{"edge": [0, 2]}]})
    with pytest.raises(QuadmanipInputError, match=r"faults\.agent_failure\.0\.agent"):
        load_scenario("example1", overrides={"faults.agent_failure": [{"agent": 4, "time": 1}]})
    with pytest.raises(QuadmanipInputError, match=r"faults\.drop_probability"):
        load_scenario("example1", overrides={"faults.drop_probability": 1.5})


# ----------------------------------------------------------------- interrupted and failed runs
def _start(args: list[str], tmp_path: Path) -> tuple[subprocess.Popen, list[str]]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "quadmanip.cli",
            "run",
            *args,
            "--out",
            str(tmp_path / "out"),
            "--no-figures",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=tmp_path,
    )
    chunks: list[str] = []

    def pump() -> None:
        assert proc.stderr is not None
        while True:
            data = proc.stderr.read1(4096) if hasattr(proc.stderr, "read1") else b""
            if not data:
                return
            chunks.append(data.decode(errors="replace"))

    threading.Thread(target=pump, daemon=True).start()
    return proc, chunks


def _wait_for_progress(proc: subprocess.Popen, chunks: list[str], seconds: float) -> None:
    """Until the progress bar shows ``seconds`` of simulated time."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = [float(m) for m in re.findall(r"(\d+\.\d+)/\d+\.\d+ s sim", "".join(chunks))]
        if done and max(done) >= seconds:
            return
        assert proc.poll() is None, "".join(chunks)
        time.sleep(0.02)
    raise AssertionError("no progress: " + "".join(chunks)[-500:])


@pytest.mark.parametrize(
    ("sig", "args"),
    [
        (signal.SIGINT, ["example1"]),  # the compiled fast path
        (signal.SIGTERM, ["example1"]),
        (signal.SIGINT, ["example1", "--set", "faults.wind.velocity=[1.0, 0.0, 0.0]"]),
        (signal.SIGTERM, ["example1", "--set", "faults.sensing.range=6.0"]),
    ],
    ids=["sigint-fast", "sigterm-fast", "sigint-faults", "sigterm-faults"],
)
def test_a_signal_mid_run_writes_the_results_so_far(tmp_path, sig, args) -> None:
    proc, chunks = _start(args, tmp_path)
    _wait_for_progress(proc, chunks, 1.0)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(chunks)
    folder = tmp_path / "out"
    summary = load_summary(folder)
    assert summary["status"] == "interrupted"
    assert 0.9 < summary["sim_time"] < 60.0
    assert summary["events"][-1]["kind"] == "interrupted"
    ds = load_run(folder)
    assert ds.attrs["status"] == "interrupted"
    assert ds.sizes["time"] >= 2 and float(ds["time"][-1]) == pytest.approx(summary["sim_time"])
    assert np.all(np.isfinite(ds["q"].values))
    assert sorted(p.name for p in folder.iterdir()) == ["summary.json", "trajectories.nc"]
    assert b"interrupted" in out


def test_a_run_that_fails_midway_writes_what_it_has(tmp_path, monkeypatch) -> None:
    from quadmanip import cli
    from quadmanip.sim.fast.team import FastTeam

    real = FastTeam.derivative

    def failing(self, t, x):
        if t > 0.3:
            raise RuntimeError("actuator driver crashed")
        return real(self, t, x)

    monkeypatch.setattr(FastTeam, "derivative", failing)
    r = run(HOLD, 1.0)
    assert r.status == "error" and 0.2 < r.time[-1] <= 0.3 + 1e-9
    assert "RuntimeError: actuator driver crashed" in r.events[-1].message
    write_run(r, tmp_path / "lib")
    assert load_summary(tmp_path / "lib")["status"] == "error"

    code = cli.main(
        [
            "run",
            "example1",
            "--set",
            "faults.sensing.range=6.0",
            "--duration",
            "1",
            "--out",
            str(tmp_path / "cli"),
            "--no-figures",
            "--quiet",
        ]
    )
    assert code == 1
    summary = load_summary(tmp_path / "cli")
    assert summary["status"] == "error" and "actuator driver crashed" in json.dumps(summary)
    assert load_run(tmp_path / "cli").sizes["time"] >= 2


def test_a_write_that_fails_leaves_no_half_written_file(tmp_path, monkeypatch) -> None:
    import quadmanip.runfolder

    r = run(HOLD, 0.2)

    def half(result, path, *args, **kwargs):
        Path(path).write_bytes(b"\x89HDF half a file")
        raise OSError("disk full")

    monkeypatch.setattr(quadmanip.runfolder, "write_netcdf", half)
    with pytest.raises(OSError, match="disk full"):
        write_run(r, tmp_path / "run", figures=False)
    assert list((tmp_path / "run").iterdir()) == []  # no trajectories.nc, no temporary
