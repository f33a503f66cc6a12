"""Multi-agent reinforcement-learning environments on batched worlds (issue 16; docs/rl.md).

* :func:`parallel_env` — a PettingZoo ``ParallelEnv``: one agent per robot of one world;
* :func:`vector_env` — a Gymnasium ``VectorEnv`` of W independent worlds, all W·n agents
  stepped in one compiled call per control period;
* :func:`world_env` — one world as a plain ``gymnasium.Env``.

Each takes a scenario (a :class:`~quadmanip.scenario.schema.Scenario`, a built-in's name
or a TOML path; ``overrides`` as :func:`quadmanip.load_scenario`'s) and the options of
:class:`~quadmanip.envs.options.EnvOptions` as keywords. Bad options raise
:class:`~quadmanip.errors.QuadmanipInputError` naming the argument. Needs the ``rl`` extra
(``pip install 'quadmanip[rl]'``: gymnasium, pettingzoo); import this package explicitly
(``import quadmanip.envs``), the package root never imports it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadmanip.envs.options import (
    ACTION_MODES,
    DEFAULT_CONTROL_RATE,
    EnvOptions,
    RewardWeights,
    check_num_worlds,
    env_options,
)
from quadmanip.envs.rewards import TERMS
from quadmanip.envs.worlds import Worlds, prepared_scenario
from quadmanip.errors import QuadmanipInputError

if TYPE_CHECKING:
    from quadmanip.envs.parallel import QuadmanipParallelEnv
    from quadmanip.envs.vector import QuadmanipVectorEnv, QuadmanipWorldEnv
    from quadmanip.scenario.schema import Scenario

__all__ = [
    "ACTION_MODES",
    "DEFAULT_CONTROL_RATE",
    "TERMS",
    "EnvOptions",
    "RewardWeights",
    "Worlds",
    "parallel_env",
    "vector_env",
    "world_env",
    "make_worlds",
]


def _need(module: str) -> None:
    try:
        __import__(module)
    except ImportError:
        raise QuadmanipInputError(
            f"quadmanip.envs: {module} is not installed; pip install 'quadmanip[rl]'"
        ) from None


def make_worlds(
    scenario: Scenario | str | Path,
    num_worlds: int = 1,
    overrides: dict[str, Any] | None = None,
    **options: Any,
) -> Worlds:
    """The batched worlds every environment runs (no gymnasium needed): the scenario's
    team W times, with the options (:class:`EnvOptions`) checked."""
    count = check_num_worlds(num_worlds)
    opts = env_options(**options)
    return Worlds(prepared_scenario(scenario, opts, overrides), count, opts)


def parallel_env(
    scenario: Scenario | str | Path, overrides: dict[str, Any] | None = None, **options: Any
) -> QuadmanipParallelEnv:
    """A PettingZoo ``ParallelEnv`` of one world of ``scenario``'s team."""
    _need("pettingzoo")
    from quadmanip.envs.parallel import QuadmanipParallelEnv

    return QuadmanipParallelEnv(make_worlds(scenario, 1, overrides, **options))


def vector_env(
    scenario: Scenario | str | Path,
    num_worlds: int = 1,
    overrides: dict[str, Any] | None = None,
    **options: Any,
) -> QuadmanipVectorEnv:
    """A Gymnasium ``VectorEnv`` of ``num_worlds`` independent worlds of the team."""
    _need("gymnasium")
    from quadmanip.envs.vector import QuadmanipVectorEnv

    return QuadmanipVectorEnv(make_worlds(scenario, num_worlds, overrides, **options))


def world_env(
    scenario: Scenario | str | Path, overrides: dict[str, Any] | None = None, **options: Any
) -> QuadmanipWorldEnv:
    """One world of the team as a ``gymnasium.Env`` (centralised: all agents' arrays)."""
    _need("gymnasium")
    from quadmanip.envs.vector import QuadmanipWorldEnv

    return QuadmanipWorldEnv(make_worlds(scenario, 1, overrides, **options))
