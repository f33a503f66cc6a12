"""The PettingZoo ParallelEnv: one agent per robot of one world (issue 16, item 1).

``quadmanip.envs.parallel_env(scenario, **options)`` builds it. Every agent observes what
it may know (:mod:`.observe`) and acts by the options' ``action_mode`` (:mod:`.actions`;
default the residual on the paper's law). The episode ends for every agent at once: on a
simulator event (collision, flip, divergence; ``infos[agent]["event"]`` names it) or,
truncated, at the duration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from quadmanip.envs.observe import OBS_BOUND
from quadmanip.envs.pairs import EVENTS
from quadmanip.envs.rewards import TERMS
from quadmanip.envs.worlds import Worlds

__all__ = ["QuadmanipParallelEnv"]


class QuadmanipParallelEnv(ParallelEnv):
    """One world's team as a PettingZoo parallel environment (agents "agent_0", …)."""

    metadata = {"name": "quadmanip_team_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, worlds: Worlds) -> None:
        assert worlds.num_worlds == 1
        self.worlds = worlds
        self.possible_agents = [f"agent_{i}" for i in range(worlds.n)]
        self.agents: list[str] = []
        self.render_mode = None
        self._obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (worlds.observation_size,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (worlds.action_size,), np.float32)
        self._spaces = {a: (self._obs_space, self._act_space) for a in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Box:
        return self._spaces[agent][0]

    def action_space(self, agent: str) -> spaces.Box:
        return self._spaces[agent][1]

    @property
    def period(self) -> float:
        """The control period (s): one env step."""
        return self.worlds.period

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self.worlds.reset(np.array([0]), [seed])
        self.agents = list(self.possible_agents)
        obs = self.worlds.observe()
        return self._per_agent(obs), {a: {} for a in self.agents}

    def _per_agent(self, rows: np.ndarray) -> dict[str, Any]:
        return {a: rows[i] for i, a in enumerate(self.possible_agents) if a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict[str, Any], ...]:
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        w = self.worlds
        batch = np.zeros((w.n, w.action_size))
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                batch[i] = np.clip(np.asarray(actions[agent], dtype=float), -1.0, 1.0)
        out = w.step(batch)
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        event = EVENTS[int(out.events[0])]
        observations = self._per_agent(out.observations)
        rewards = {a: float(out.rewards[i]) for i, a in enumerate(self.possible_agents)}
        terms = {a: {name: float(out.terms[i, c]) for c, name in enumerate(TERMS)} for a in rewards}
        now = float(w.time()[0])
        infos = {a: {"terms": terms[a], "event": event, "time": now} for a in rewards}
        terminations = dict.fromkeys(rewards, terminated)
        truncations = dict.fromkeys(rewards, truncated)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None
