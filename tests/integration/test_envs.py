"""The RL environments (issue 16): PettingZoo's and Gymnasium's checks, and the same
trajectories as ``simulate()`` under a zero residual, for one world and for W worlds at
different times (their clocks), with no coupling across worlds.

Observed agreement with simulate()'s logged q (this machine): 4.2e-15 over 1 s of
Example 2 with its soft start and joint ramp inside the episode, one world and each of W
worlds alike; the compiled kernels run in the same order, only the allocation (70) of
u + Δu is the model's numpy one (another order of the same sums).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

import gymnasium as gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.utils.passive_env_checker import check_obs  # noqa: E402
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

import quadmanip  # noqa: E402
import quadmanip.envs as qe  # noqa: E402

#: |a − b| ≤ TOL · max(1, |b|): round-off.
TOL = 1e-12
#: Example 2 with its soft start and α_d ramp inside a short episode (the clocks' tables).
SHORT = {
    "control.consensus_soft_start": 0.3,
    "joint_reference.switch_time": 0.2,
    "joint_reference.ramp_duration": 1.0,
}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper robot's inertia, SampledRateWarning
        yield


def _simulate(env_worlds) -> np.ndarray:
    result = quadmanip.simulate(env_worlds.scenario)
    assert result.status == "completed"
    return np.asarray(result.q)


def _logged(track: list[np.ndarray], worlds) -> np.ndarray:
    """The samples simulate() logs of a track of states: every sample_dt and the last."""
    every = max(1, int(round(worlds.scenario.output.sample_dt / worlds.period)))
    keep = [k for k in range(len(track)) if k % every == 0 or k == len(track) - 1]
    return np.array(track)[keep]


def _agree(ours: np.ndarray, theirs: np.ndarray) -> None:
    assert ours.shape == theirs.shape
    err = np.abs(ours - theirs).max()
    assert err <= TOL * max(1.0, float(np.abs(theirs).max())), err


def test_pettingzoo_parallel_api_and_seed_tests() -> None:
    def make():
        return qe.parallel_env("example2-smooth", duration=0.6, position_jitter=0.1)

    parallel_api_test(make(), num_cycles=200)
    parallel_seed_test(make)


@pytest.mark.parametrize("mode", qe.ACTION_MODES)
def test_gymnasium_env_checker_passes(mode) -> None:
    env = qe.world_env("example2-smooth", duration=0.4, position_jitter=0.1, action_mode=mode)
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize(
    ("name", "overrides", "options"),
    [
        ("example2-smooth", SHORT, {"duration": 1.0}),
        ("example1", {"control.law": "full"}, {"duration": 0.005, "control_rate": 1e5}),
    ],
)
def test_zero_residual_is_simulate(name, overrides, options) -> None:
    env = qe.parallel_env(name, overrides=overrides, **options)
    env.reset(seed=3)
    states = [env.worlds.x.copy()]
    while env.agents:
        env.step({a: np.zeros(env.action_space(a).shape) for a in env.agents})
        states.append(env.worlds.x.copy())
    k = env.worlds.n_dof
    ours = _logged(states, env.worlds)[:, :, :k]
    _agree(ours, _simulate(env.worlds))


def test_each_world_on_its_own_clock_is_simulate() -> None:
    """Three worlds, the second and third reset 7 and 19 periods after the first: each
    world's trajectory from its own start is simulate()'s (soft start and ramp per world)."""
    venv = qe.vector_env("example2-smooth", num_worlds=3, overrides=SHORT, duration=1.0)
    w = venv.worlds
    venv.reset(seed=0)
    k, n, steps = w.n_dof, w.n, w.steps
    starts = {0: 0, 1: 7, 2: 19}
    tracks: dict[int, list[np.ndarray]] = {i: [] for i in starts}
    zero = np.zeros((3 * n, w.action_size))
    for step in range(steps + 20):  # Worlds.step: no autoreset, so each track ends whole
        for world, start in starts.items():
            if step == start and start:
                w.reset(np.array([world]))
            if start <= step <= start + steps:
                tracks[world].append(w.x[world * n : (world + 1) * n, :k].copy())
        out = w.step(zero)
        assert not out.terminated.any()
    theirs = _simulate(w)
    for world in starts:
        _agree(_logged(tracks[world], w), theirs)


def test_no_coupling_across_worlds_and_sync_vector_env_agrees() -> None:
    """World 0 of two (the other jittered differently, at the same coordinates) flies as
    one world alone; the batched env matches Gymnasium's SyncVectorEnv of world envs."""
    opts = {"duration": 0.3, "position_jitter": 0.2, "velocity_jitter": 0.1}
    venv = qe.vector_env("example2-smooth", num_worlds=2, **opts)
    sync = gym.vector.SyncVectorEnv(
        [lambda: qe.world_env("example2-smooth", **opts) for _ in range(2)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    obs_v, _ = venv.reset(seed=11)
    obs_s, _ = sync.reset(seed=11)
    np.testing.assert_allclose(obs_v, obs_s, rtol=0, atol=1e-6)
    assert not np.array_equal(obs_v[0], obs_v[1])  # the jitter differs per world
    rng = np.random.default_rng(0)
    for _ in range(venv.worlds.steps + 3):  # past one autoreset
        action = rng.uniform(-1.0, 1.0, venv.action_space.shape).astype(np.float32)
        out_v, out_s = venv.step(action), sync.step(action)
        np.testing.assert_allclose(out_v[0], out_s[0], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out_v[1], out_s[1], rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(out_v[2], out_s[2])
        np.testing.assert_array_equal(out_v[3], out_s[3])
        check_obs(out_v[0], venv.observation_space, "step")
        assert out_v[1].shape == (2,) and out_v[4]["agent_rewards"].shape == (2, 4)
        if out_v[3].any():
            assert out_v[4]["_final_obs"].tolist() == out_v[3].tolist()
            np.testing.assert_allclose(
                out_v[4]["final_obs"][out_v[3]],
                np.stack(out_s[4]["final_obs"][out_s[3]]),
                rtol=1e-6,
                atol=1e-6,
            )
    alone = qe.world_env("example2-smooth", **opts)
    alone.reset(seed=11)
    venv.reset(seed=[11, 99])
    for _ in range(10):
        action = rng.uniform(-1.0, 1.0, venv.action_space.shape)
        venv.step(action)
        alone.step(action[0])
    np.testing.assert_allclose(venv.worlds.x[:4], alone.worlds.x, rtol=0, atol=1e-12)


def test_vector_env_spaces_autoreset_and_events() -> None:
    closing = {  # agents 0 and 1 0.55 m apart (r = 0.5 m), closing at 6 m/s, no avoidance
        "avoidance.enabled": False,
        "agents.1.position": [-3.45, 0.0, 5.0],
        "agents.0.velocity": [3.0, 0.0, 0.0],
        "agents.1.velocity": [-3.0, 0.0, 0.0],
    }
    venv = qe.vector_env("example2-smooth", num_worlds=4, overrides=closing, duration=0.2)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (4, 4, venv.worlds.observation_size) and obs.dtype == np.float32
    assert venv.action_space.shape == (4, 4, 8)
    for _ in range(10):
        obs2, rewards, term, trunc, info = venv.step(np.zeros(venv.action_space.shape))
        if term.any():
            break
    assert term.all() and not trunc.any()
    assert info["event"].tolist() == ["collision"] * 4
    assert (info["terms"][:, :2, 2] == 1.0).all()  # the collision term of both agents
    assert (rewards < -10.0).all()
    np.testing.assert_array_equal(obs2, obs)  # reset in the same step (no jitter)
    assert info["_final_obs"].all() and not np.array_equal(info["final_obs"], obs)


def test_open_loop_modes_hover_at_zero_action() -> None:
    """Zero action in "force" (u = G(q)) and "actuators" (hover thrusts) holds a level
    team with hanging arms still: nothing moves but round-off."""
    for mode in ("force", "actuators"):
        env = qe.world_env("example2-smooth", action_mode=mode, duration=0.5)
        env.reset(seed=0)
        x0 = env.worlds.x.copy()
        for _ in range(env.worlds.steps):
            env.step(np.zeros(env.action_space.shape))
        assert np.abs(env.worlds.x - x0).max() < 1e-9, mode


def test_residual_changes_the_flight_and_observations_by_range() -> None:
    env = qe.parallel_env("example2-smooth", duration=0.2, observation_radius=2.5)
    obs, _ = env.reset(seed=0)
    size = env.worlds.observer.own_size
    slots = obs["agent_0"][size:].reshape(3, 10)
    # agent 0 at x = −4: only agent 1 (x = −2) within 2.5 m, relative position +2 m
    assert slots[:, 9].tolist() == [1.0, 0.0, 0.0]
    np.testing.assert_allclose(slots[0, 0:3], [2.0, 0.0, 0.0])
    push = {a: np.zeros(8) for a in env.agents}
    push["agent_0"][2] = 1.0  # Δu_z = 0.2 W/4 upward on agent 0
    for _ in range(10):
        env.step(push)
    assert env.worlds.x[0, 2] > 5.0 + 1e-4
    # a horizontal Δu_f joins the law's input, so the airframe tilts and the agent moves
    law = qe.world_env("example2-smooth", duration=0.4)
    side = qe.world_env("example2-smooth", duration=0.4)
    law.reset(seed=0)
    side.reset(seed=0)
    nudge = np.zeros((4, 8))
    nudge[0, 1] = 1.0  # +y on agent 0
    for _ in range(100):
        law.step(np.zeros((4, 8)))
        side.step(nudge)
    moved = side.worlds.x[0, 1] - law.worlds.x[0, 1]
    assert moved > 0.01 and abs(side.worlds.x[0, 3]) > 1e-4  # through a roll φ
    graph = qe.parallel_env("example2-smooth", duration=0.2)
    assert graph.worlds.observer.slots == 2  # the ring: two neighbours each
