"""Learn a residual on the paper's law for Example 2 with PPO (issue 16, item 3).

    pip install -e '.[rl-train]'
    python examples/rl/train_residual.py [--timesteps 1200000] [--out results/rl]

Every robot of W worlds of ``example2-smooth`` (the 4 paper robots, smooth references,
1 kHz RK4, 250 Hz control) is one sample of one shared policy (parameter sharing,
decentralised execution: each agent acts on its own observation only). The policy is
Stable-Baselines3's PPO with state-dependent (smooth) exploration and normalised
observations and returns; its action is the residual Δu on the paper's law (docs/rl.md,
"Actions"), at most 0.3 of the robot's unit (0.3 · W/4 N of force). After training, the
deterministic policy and the law alone (Δu = 0) fly the same 16 seeded starts; the script
prints both episodes' mean reward terms and writes ``learning_curve.png``,
``results.json``, the policy (``policy.zip``) and the normaliser (``normalize.pkl``) to
``--out``. The machine's cores go to the environment's kernels: torch runs one thread.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import quadmanip.envs as qe

try:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv, VecNormalize
except ImportError:  # pragma: no cover - the example's own extra
    raise SystemExit("this example needs: pip install 'quadmanip[rl-train]'") from None

#: The environment's options: 4 s episodes from jittered starts.
OPTIONS: dict[str, Any] = {
    "duration": 4.0,
    "position_jitter": 0.3,
    "control_rate": 250.0,
    "action_scale": 0.3,
}


class AgentVecEnv(VecEnv):
    """Stable-Baselines3's VecEnv over the W·n agents of a quadmanip vector env: agent
    w·n + i is sub-env number w·n + i; a world's agents end and reset together."""

    def __init__(self, worlds: int, seed: int) -> None:
        self.env = qe.vector_env("example2-smooth", num_worlds=worlds, **OPTIONS)
        self.n = self.env.worlds.n
        single = self.env.single_observation_space
        act = self.env.single_action_space
        from gymnasium import spaces

        obs_space = spaces.Box(single.low[0], single.high[0], dtype=np.float32)
        act_space = spaces.Box(act.low[0], act.high[0], dtype=np.float32)
        super().__init__(worlds * self.n, obs_space, act_space)
        self._seed = seed
        self._actions: np.ndarray | None = None
        self._sums = np.zeros(worlds)
        self._count = 0
        #: (agent steps so far, mean reward per agent step) of every finished episode
        self.episodes: list[tuple[int, float]] = []

    def reset(self) -> np.ndarray:
        obs, _ = self.env.reset(seed=self._seed)
        self._seed += self.env.num_envs
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        assert self._actions is not None
        shape = self.env.action_space.shape
        obs, _, term, trunc, info = self.env.step(self._actions.reshape(shape))
        rewards = info["agent_rewards"].reshape(-1).astype(np.float32)
        self._count += self.num_envs
        self._sums += info["agent_rewards"].mean(axis=1)
        ended = term | trunc
        for w in np.flatnonzero(ended):
            length = max(int(round(self.env.worlds.steps)), 1)
            self.episodes.append((self._count, float(self._sums[w]) / length))
            self._sums[w] = 0.0
        done = np.repeat(ended, self.n)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if done.any():
            final = info["final_obs"].reshape(self.num_envs, -1)
            timeout = np.repeat(trunc & ~term, self.n)
            for k in np.flatnonzero(done):
                infos[k] = {"terminal_observation": final[k], "TimeLimit.truncated": timeout[k]}
        return obs.reshape(self.num_envs, -1), rewards, done, infos

    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name)] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        return [getattr(self.env, method_name)(*args, **kw)]

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


Act = Callable[[np.ndarray], np.ndarray]


def ppo_actor(model: PPO, norm: VecNormalize) -> Act:
    """The trained policy, deterministic, on (agents, obs) observations."""

    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(norm.normalize_obs(obs), deterministic=True)[0]

    return act


def neighbour_push(gain: float, own: int, slots: int) -> Act:
    """A hand-written residual for comparison: Δu_f,xy = gain × the mean over the agent's
    neighbour slots of its pairs' formation error (p_j − δ_j) − (p_i − δ_i), clipped."""

    def act(obs: np.ndarray) -> np.ndarray:
        slot = obs[:, own:].reshape(obs.shape[0], slots, 10)
        error = slot[:, :, 6:8].sum(axis=1) / np.maximum(slot[:, :, 9].sum(axis=1), 1)[:, None]
        out = np.zeros((obs.shape[0], 8))
        out[:, 0:2] = np.clip(gain * error, -1.0, 1.0)
        return out

    return act


def evaluate(act: Act | None, seeds: list[int]) -> dict[str, float]:
    """Mean per-agent reward terms and return over one episode per seed (the law alone
    when ``act`` is None)."""
    env = qe.vector_env("example2-smooth", num_worlds=len(seeds), **OPTIONS)
    obs, _ = env.reset(seed=seeds)
    n, size = env.worlds.n, env.worlds.observation_size
    terms, returns = [], np.zeros(len(seeds))
    for _ in range(env.worlds.steps):
        if act is None:
            action = np.zeros(env.action_space.shape)
        else:
            action = act(obs.reshape(-1, size)).reshape(env.action_space.shape)
        obs, reward, term, trunc, info = env.step(action)
        terms.append(info["terms"])
        returns += reward
        if (term | trunc).any():
            break
    mean = np.mean(np.concatenate(terms, axis=0).reshape(-1, len(qe.TERMS)), axis=0)
    out = dict(zip(qe.TERMS, (float(v) for v in mean), strict=True))
    out["episode_return"] = float(returns.mean())
    out["agents"] = float(n * len(seeds))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=1_200_000)
    parser.add_argument("--worlds", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/rl"))
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the paper robot's inertia
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # small networks; the env's kernels have the cores (OpenMP)
    agents = AgentVecEnv(args.worlds, args.seed)
    venv = VecNormalize(agents, gamma=0.995)  # observations and returns to unit scale
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=2048,
        n_epochs=10,
        learning_rate=3e-4,
        gamma=0.995,
        ent_coef=0.0,
        use_sde=True,  # smooth exploration: white noise at 250 Hz averages out
        sde_sample_freq=32,
        policy_kwargs={"log_std_init": -2.0, "net_arch": [64, 64]},
        seed=args.seed,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    wall = time.perf_counter() - start
    model.save(args.out / "policy.zip")
    venv.save(str(args.out / "normalize.pkl"))
    venv.training = False
    curve = agents.episodes
    seeds = list(range(1000, 1016))
    observer = agents.env.worlds.observer
    before = evaluate(None, seeds)
    after = evaluate(ppo_actor(model, venv), seeds)
    hand = evaluate(neighbour_push(1.0 / 3.0, observer.own_size, observer.slots), seeds)
    results = {
        "timesteps": args.timesteps,
        "train_wall_s": wall,
        "law_alone": before,
        "law_plus_residual": after,
        "law_plus_neighbour_push": hand,
        "curve": curve,
    }
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    steps, values = zip(*curve, strict=True)
    ax.plot(np.array(steps) / 1e6, values, ".", ms=3, label="training episodes (law + residual)")
    per_step = before["episode_return"] / agents.env.worlds.steps
    ax.axhline(per_step, color="k", ls="--", label="paper's law alone (evaluation)")
    ax.set_xlabel("agent steps (millions)")
    ax.set_ylabel("episode's mean reward per step")
    ax.set_title("Example 2 (smooth), 4 s episodes, 0.3 m start jitter")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "learning_curve.png", dpi=120)
    print(f"trained {args.timesteps} agent steps in {wall:.0f} s")
    print(f"{'term':<16}{'law alone':>12}{'law + PPO':>12}{'law + push':>12}")
    for key in (*qe.TERMS, "episode_return"):
        print(f"{key:<16}{before[key]:>12.5g}{after[key]:>12.5g}{hand[key]:>12.5g}")


if __name__ == "__main__":
    main()
