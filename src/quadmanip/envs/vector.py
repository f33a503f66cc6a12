"""Gymnasium environments: W worlds in one vector env, and one world as an Env (issue 16).

:class:`QuadmanipVectorEnv` (``quadmanip.envs.vector_env(scenario, num_worlds=W)``) steps
W independent worlds of the scenario's team in one compiled call per period (W·n agents
on the kernels' leading axis, no coupling across worlds; :mod:`.worlds`). Arrays in and
out: actions (W, n, a), observations (W, n, o), rewards (W,) the mean of the world's
agents' (each agent's in ``info["agent_rewards"]`` (W, n)), terminations and truncations
(W,). A world that ends is reset in the same step (``AutoresetMode.SAME_STEP``): its
last observation is in ``info["final_obs"]`` where ``info["_final_obs"]`` is set.

:class:`QuadmanipWorldEnv` (``world_env``) is one such world as a plain ``gymnasium.Env``
(the same spaces as the vector env's ``single_*``), for Gymnasium's checker and wrappers.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadmanip.envs.observe import OBS_BOUND
from quadmanip.envs.pairs import EVENTS
from quadmanip.envs.rewards import TERMS
from quadmanip.envs.worlds import Worlds

__all__ = ["QuadmanipVectorEnv", "QuadmanipWorldEnv"]


def _spaces(worlds: Worlds) -> tuple[spaces.Box, spaces.Box]:
    n = worlds.n
    obs = spaces.Box(-OBS_BOUND, OBS_BOUND, (n, worlds.observation_size), np.float32)
    act = spaces.Box(-1.0, 1.0, (n, worlds.action_size), np.float32)
    return obs, act


def _seeds(seed: int | list[int | None] | None, count: int) -> list[int | None]:
    """One seed per world: seed + w (as Gymnasium's vector envs), a list as given."""
    if seed is None:
        return [None] * count
    if isinstance(seed, int):
        return [seed + w for w in range(count)]
    if len(seed) != count:
        raise ValueError(f"seed: {len(seed)} seeds for {count} worlds")
    return list(seed)


class QuadmanipVectorEnv(VectorEnv):
    """W worlds of one team, stepped together (see the module's docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, worlds: Worlds) -> None:
        self.worlds = worlds
        self.num_envs = worlds.num_worlds
        self.single_observation_space, self.single_action_space = _spaces(worlds)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.closed = False

    def _shape(self, rows: np.ndarray) -> np.ndarray:
        return rows.reshape(self.num_envs, self.worlds.n, -1)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seeds = _seeds(seed, self.num_envs)
        if seed is not None:
            self.action_space.seed(seed if isinstance(seed, int) else None)
        self.worlds.reset(np.arange(self.num_envs), seeds)
        return self._shape(self.worlds.observe()), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        w = self.worlds
        batch = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
        out = w.step(batch.reshape(-1, w.action_size))
        per_agent = out.rewards.reshape(self.num_envs, w.n)
        done = out.terminated | out.truncated
        obs = self._shape(out.observations)
        infos: dict[str, Any] = {
            "agent_rewards": per_agent,
            "terms": out.terms.reshape(self.num_envs, w.n, len(TERMS)),
            "event": np.array(EVENTS)[out.events],
        }
        if done.any():
            infos["final_obs"] = obs.copy()
            infos["_final_obs"] = done.copy()
            w.reset(np.flatnonzero(done))
            obs = np.where(done[:, None, None], self._shape(w.observe()), obs)
        return obs, per_agent.mean(axis=1), out.terminated, out.truncated, infos


class QuadmanipWorldEnv(gym.Env):
    """One world as a ``gymnasium.Env``: (n, o) observations, (n, a) actions, the mean
    reward of its agents (each agent's in ``info["agent_rewards"]``)."""

    metadata = {"render_modes": []}

    def __init__(self, worlds: Worlds) -> None:
        assert worlds.num_worlds == 1
        self.worlds = worlds
        self.observation_space, self.action_space = _spaces(worlds)
        self._done = True

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.worlds.reset(np.array([0]), [seed])
        self._done = False
        return self.worlds.observe().reshape(self.observation_space.shape), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        w = self.worlds
        out = w.step(np.clip(np.asarray(action, dtype=float), -1.0, 1.0))
        info = {
            "agent_rewards": out.rewards.copy(),
            "terms": dict(zip(TERMS, out.terms.mean(axis=0).tolist(), strict=True)),
            "event": EVENTS[int(out.events[0])],
        }
        obs = out.observations.reshape(self.observation_space.shape)
        return obs, float(out.rewards.mean()), bool(out.terminated[0]), bool(out.truncated[0]), info
