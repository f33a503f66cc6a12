"""The worked training example's adapter (examples/rl/train_residual.py, issue 16): the
agents of W worlds as Stable-Baselines3's VecEnv, a few PPO updates, the evaluation.

Needs the ``rl-train`` extra (Stable-Baselines3, torch), which the test extra leaves out:
skipped without it.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rl"


@pytest.fixture(scope="module")
def example():
    sys.path.insert(0, str(EXAMPLE))
    try:
        import train_residual

        yield train_residual
    finally:
        sys.path.remove(str(EXAMPLE))


@pytest.mark.slow
def test_agents_as_a_vec_env_train_and_evaluate(example) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        agents = example.AgentVecEnv(2, seed=0)
        assert agents.num_envs == 8
        obs = agents.reset()
        assert obs.shape == (8, agents.observation_space.shape[0])
        agents.step_async(np.zeros((8, 8), np.float32))
        obs2, rewards, done, infos = agents.step_wait()
        assert rewards.shape == (8,) and not done.any() and (rewards < 0).all()
        venv = VecNormalize(agents)
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0)
        model.learn(total_timesteps=256)
        venv.training = False
        seeds = [1000, 1001]
        law = example.evaluate(None, seeds)
        ppo = example.evaluate(example.ppo_actor(model, venv), seeds)
        own, slots = agents.env.worlds.observer.own_size, agents.env.worlds.observer.slots
        push = example.evaluate(example.neighbour_push(1.0 / 3.0, own, slots), seeds)
    assert set(law) == set(ppo) == set(push)
    # the hand-written residual closes the formation faster than the law alone (docs/rl.md)
    assert push["formation"] < law["formation"] and push["episode_return"] > law["episode_return"]
