"""The RL environments' bad input (issue 16): one line naming the argument and the fix."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadmanip.envs.options import EnvOptions, RewardWeights, check_num_worlds, env_options
from quadmanip.envs.pairs import WorldPairs, world_events
from quadmanip.errors import QuadmanipInputError
from quadmanip.sim.monitor import Monitor

BAD = [
    ({"action_mode": "torque"}, "action_mode: got 'torque'; choose one of 'residual'"),
    ({"observation_radius": 0.0}, "observation_radius: got 0.0; give a number > 0"),
    ({"observation_radius": -1.5}, "observation_radius: got -1.5; give a number > 0"),
    ({"observation_radius": float("nan")}, "observation_radius: got nan"),
    ({"control_rate": 0}, "control_rate: got 0; give a number > 0"),
    ({"physics_dt": True}, "physics_dt: got True; give a number > 0"),
    ({"position_jitter": -0.1}, "position_jitter: got -0.1; give a number >= 0"),
    ({"max_neighbours": -1}, "max_neighbours: got -1"),
    ({"reward_weights": {"speed": 1.0}}, "reward_weights: got 'speed'; the terms are formation"),
    ({"reward_weights": {"tilt": "x"}}, "reward_weights.tilt: got 'x'; give a number"),
    ({"colour": "red"}, "options: got 'colour'; the options are action_mode"),
]


@pytest.mark.parametrize(("options", "message"), BAD)
def test_bad_options_name_the_argument(options, message) -> None:
    with pytest.raises(QuadmanipInputError) as info:
        env_options(**options)
    text = str(info.value)
    assert text.startswith(message) and "\n" not in text


@pytest.mark.parametrize("count", [0, -3, 1.5, True, "4"])
def test_num_worlds_below_one_is_refused(count) -> None:
    with pytest.raises(QuadmanipInputError, match=r"^num_worlds: got .*; give a whole number"):
        check_num_worlds(count)


def test_good_options_and_defaults() -> None:
    opts = env_options(observation_radius=2.0, reward_weights={"tilt": 3.0})
    assert opts.reward_weights == RewardWeights(tilt=3.0)
    assert EnvOptions().scale == 0.2 and EnvOptions(action_mode="force").scale == 1.0
    assert EnvOptions(action_scale=0.5).scale == 0.5
    assert check_num_worlds(7) == 7


def test_the_factories_refuse_before_building() -> None:
    import quadmanip.envs as qe

    with pytest.raises(QuadmanipInputError, match="^num_worlds: got 0"):
        qe.vector_env("example2-smooth", num_worlds=0)
    with pytest.raises(QuadmanipInputError, match="^action_mode: got 'thrust'"):
        qe.make_worlds("example2-smooth", action_mode="thrust")
    with pytest.raises(QuadmanipInputError, match=r"^scenario: its \[faults\]"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            qe.make_worlds("example2-smooth", overrides={"faults.sensing.position_noise": 0.01})


def _monitor_check(x: np.ndarray, monitor: Monitor) -> str:
    event = monitor.check(0.0, x)
    return "" if event is None else event.kind


@pytest.mark.parametrize("seed", range(6))
def test_world_events_are_the_monitors_per_world(seed) -> None:
    """sim.monitor.Monitor.check on each world alone is the oracle."""
    rng = np.random.default_rng(seed)
    worlds, n, k = 5, 4, 8
    x = np.zeros((worlds * n, 2 * k))
    x[:, 0:3] = rng.uniform(-2.0, 2.0, (worlds * n, 3))
    x[:, 3:5] = rng.uniform(-1.3, 1.3, (worlds * n, 2)) * (rng.random((worlds * n, 1)) < 0.2)
    if seed % 2:
        x[rng.integers(worlds * n), rng.integers(2 * k)] = np.nan
    monitor = Monitor(0.8, k)
    pairs = WorldPairs(worlds, n).within(x[:, 0:3], 1.5)
    codes, collided = world_events(x, worlds, pairs, monitor)
    names = ["", "diverged", "flipped", "collision"]
    for w in range(worlds):
        assert names[codes[w]] == _monitor_check(x[w * n : (w + 1) * n], monitor)
    assert collided.shape == (worlds * n,)


def test_world_pairs_never_join_two_worlds() -> None:
    wp = WorldPairs(3, 4)
    assert wp.i.size == 3 * 6
    assert np.array_equal(wp.i // 4, wp.j // 4) and np.all(wp.i < wp.j)
    same = np.zeros((12, 3))  # every agent of every world at one point
    pairs = wp.within(same, 1.0)
    assert pairs.i.size == 18 and np.array_equal(pairs.i // 4, pairs.j // 4)


def test_formation_tracking_scenarios_are_refused_in_one_line() -> None:
    from quadmanip.envs import parallel_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(QuadmanipInputError, match=r"scenario: its \[reference\]"):
            parallel_env("transport")
