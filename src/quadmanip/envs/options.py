"""The environments' options, checked: one clear line naming the argument and the fix.

:class:`EnvOptions` holds what :func:`quadmanip.envs.parallel_env`,
:func:`~quadmanip.envs.vector_env` and :func:`~quadmanip.envs.world_env` take as keyword
arguments; :func:`env_options` builds it from them and refuses bad input with a
:class:`~quadmanip.errors.QuadmanipInputError` (exit code 2 in a command line).
:class:`RewardWeights` are the weights of the reward's terms (docs/rl.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line

__all__ = [
    "ACTION_MODES",
    "DEFAULT_CONTROL_RATE",
    "EnvOptions",
    "RewardWeights",
    "env_options",
    "check_num_worlds",
]

#: "residual": an addition to the paper's law's generalised force u (before allocation);
#: "force": the desired generalised force u itself; "actuators": rotor thrusts and joint
#: torques.
ACTION_MODES = ("residual", "force", "actuators")

#: Control rate (Hz) when neither the options nor the scenario's ``control.rate`` give one:
#: Example 2's gains need more than 200 Hz under a zero-order hold (docs/rl.md).
DEFAULT_CONTROL_RATE = 250.0


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward r_i = −Σ_k w_k c_k,i per control step (docs/rl.md).

    ``formation``: the mean over agent i's edges of ‖(p_i − p_j) − (δ_i − δ_j)‖, m (the
    formation error of :mod:`quadmanip.analysis.metrics`, per agent); ``joint``:
    ‖α_i − α_d,i(t)‖, rad; ``collision``: 1 while agent i is within r of another;
    ``safety``: the safety filter's push on i, ‖Σ_j f_ij‖ over the robot's weight;
    ``effort``: mean over rotors of (F_k/F_hover − 1)²; ``tilt``: φ² + θ², rad².
    """

    formation: float = 1.0
    joint: float = 0.5
    collision: float = 10.0
    safety: float = 0.1
    effort: float = 0.1
    tilt: float = 1.0


@dataclass(frozen=True)
class EnvOptions:
    """What an environment is built with (the keyword arguments of its factory).

    ``action_mode``: one of :data:`ACTION_MODES` (default "residual": the team flies the
    paper's law from the first step). ``action_scale``: the action [−1, 1] times this
    fraction of the robot's scale (docs/rl.md; default 0.2 for "residual", 1.0 otherwise).
    ``control_rate`` (Hz; default the scenario's ``control.rate``, else
    :data:`DEFAULT_CONTROL_RATE`) and ``physics_dt`` (s, the RK4 sub-step; default the
    scenario's ``solver.dt``). ``duration`` (s): truncation (default the scenario's).
    ``observation_radius`` (m): observe the agents within this range; None: the
    communication graph's neighbours. ``max_neighbours``: neighbour slots (padded; default
    every other agent in range, the largest degree for the graph). ``position_jitter``,
    ``velocity_jitter``: the half-width of the uniform noise added to each start
    coordinate at reset (m, m/s). ``reward_weights``: :class:`RewardWeights` or a mapping
    of some of its fields.
    """

    action_mode: str = "residual"
    action_scale: float | None = None
    control_rate: float | None = None
    physics_dt: float | None = None
    duration: float | None = None
    observation_radius: float | None = None
    max_neighbours: int | None = None
    position_jitter: float = 0.0
    velocity_jitter: float = 0.0
    reward_weights: RewardWeights = field(default_factory=RewardWeights)

    @property
    def scale(self) -> float:
        """The action scale in force (its default by mode)."""
        if self.action_scale is not None:
            return self.action_scale
        return 0.2 if self.action_mode == "residual" else 1.0


def _bad(name: str, value: object, need: str) -> QuadmanipInputError:
    return QuadmanipInputError(one_line(f"{name}: got {value!r}; {need}"))


def _positive(name: str, value: Any, allow_none: bool = True) -> None:
    if value is None and allow_none:
        return
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value <= 0
    ):
        raise _bad(name, value, "give a number > 0")


def _nonnegative(name: str, value: Any) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value < 0
    ):
        raise _bad(name, value, "give a number >= 0")


def check_num_worlds(num_worlds: Any) -> int:
    """``num_worlds`` as an int ≥ 1, or the input error naming it."""
    if isinstance(num_worlds, bool) or not isinstance(num_worlds, int) or num_worlds < 1:
        raise _bad("num_worlds", num_worlds, "give a whole number of worlds >= 1")
    return int(num_worlds)


def _weights(value: Any) -> RewardWeights:
    if isinstance(value, RewardWeights):
        return value
    if not isinstance(value, Mapping):
        raise _bad("reward_weights", value, "give a RewardWeights or a mapping of its fields")
    names = [f.name for f in dataclasses.fields(RewardWeights)]
    for key, weight in value.items():
        if key not in names:
            raise _bad("reward_weights", key, f"the terms are {', '.join(names)}")
        if isinstance(weight, bool) or not isinstance(weight, (int, float)):
            raise _bad(f"reward_weights.{key}", weight, "give a number")
        if not math.isfinite(weight):
            raise _bad(f"reward_weights.{key}", weight, "give a finite number")
    return RewardWeights(**{k: float(v) for k, v in value.items()})


def env_options(**options: Any) -> EnvOptions:
    """:class:`EnvOptions` from keyword arguments, each checked (an unknown one too)."""
    names = [f.name for f in dataclasses.fields(EnvOptions)]
    for key in options:
        if key not in names:
            raise _bad("options", key, f"the options are {', '.join(names)}")
    mode = options.get("action_mode", "residual")
    if mode not in ACTION_MODES:
        raise _bad("action_mode", mode, f"choose one of {', '.join(map(repr, ACTION_MODES))}")
    for name in ("action_scale", "control_rate", "physics_dt", "duration"):
        _positive(name, options.get(name))
    radius = options.get("observation_radius")
    if radius is not None:
        _positive("observation_radius", radius)
    slots = options.get("max_neighbours")
    if slots is not None and (isinstance(slots, bool) or not isinstance(slots, int) or slots < 0):
        raise _bad("max_neighbours", slots, "give a whole number >= 0, or None")
    for name in ("position_jitter", "velocity_jitter"):
        _nonnegative(name, options.get(name, 0.0))
    values = dict(options)
    if "reward_weights" in values:
        values["reward_weights"] = _weights(values["reward_weights"])
    return EnvOptions(**values)
