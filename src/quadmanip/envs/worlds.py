"""W independent worlds of one scenario's team, stepped together (issue 16).

:class:`Worlds` is what every environment of :mod:`quadmanip.envs` runs: the W·n agents of
W copies of the scenario's team in one sampled :class:`~quadmanip.sim.fast.team.FastTeam`
(world-major on the leading axis, block-diagonal graphs), so one compiled call evaluates
the paper's law for all of them and one the plant's RK4 sub-steps. Per control period,
as ``simulate()``'s sampled loop (sim/fast/run.py): the law at the held sample (its φ_d
filter and memory carried per agent), the action turned into rotor thrusts and joint
torques (:mod:`.actions`), the plant's sub-steps, then the simulator's events, the
rewards and the observations at the new state.

Each world keeps its own clock (control periods since its reset): with W > 1 the team's
joint reference α_d(t) and consensus soft start s(t) are read per agent from tables of
their values at t = k·T (:class:`WorldClock`), and the pairs come from
:class:`~quadmanip.envs.pairs.WorldPairs`, so no term couples two worlds. One world runs
the team exactly as :class:`~quadmanip.sim.controller.TeamController` does.

The environment hangs its parts on the team's instance, not on the class: the clock's
``reference`` and ``soft_start`` (W > 1, with ``small`` off so that the messages are the
explicit per-agent sums), and ``messages`` wrapped to add the residual's share of the law's
input w (:mod:`.actions`; zero outside :meth:`Worlds.step`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.backends import fast_path_obstacle, resolve_backend
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.envs.actions import Actuator
from quadmanip.envs.observe import Observer
from quadmanip.envs.options import DEFAULT_CONTROL_RATE, EnvOptions, check_num_worlds
from quadmanip.envs.pairs import EVENTS, WorldPairs, world_events
from quadmanip.envs.rewards import RewardTerms
from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario.build import run_spec
from quadmanip.scenario.loader import load_scenario
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.controller import substeps
from quadmanip.sim.fast.pairs import Pairs
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.spec import RunSpec

__all__ = ["StepResult", "WorldClock", "Worlds", "prepared_scenario"]


def prepared_scenario(
    scenario: Scenario | str | Path, options: EnvOptions, overrides: dict[str, Any] | None = None
) -> Scenario:
    """The scenario (a Scenario, a built-in's name or a TOML path) with the options'
    control rate, physics sub-step and duration; refused: one with ``[faults]`` on."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides=overrides)
    elif overrides:
        raise QuadmanipInputError(
            "overrides: give them with a scenario name or path, not with a loaded Scenario"
        )
    if scenario.faults.any_active:
        raise QuadmanipInputError(
            "scenario: its [faults] are stages of simulate()'s loop, which the RL "
            "environments do not run yet; turn [faults] off"
        )
    if scenario.reference.active or scenario.shape_changes:
        raise QuadmanipInputError(
            "scenario: its [reference] / [[shape_changes]] (formation tracking, "
            "docs/transport.md) keep one clock for the whole team, which the RL environments "
            "do not run yet; remove them"
        )
    rate = options.control_rate or scenario.control.rate or DEFAULT_CONTROL_RATE
    control = scenario.control.model_copy(update={"rate": float(rate)})
    solver = scenario.solver
    if options.physics_dt is not None:
        solver = solver.model_copy(update={"dt": float(options.physics_dt)})
    duration = float(options.duration or scenario.duration)
    return scenario.model_copy(update={"control": control, "solver": solver, "duration": duration})


def _tiled(run: RunSpec, copies: int) -> RunSpec:
    """The run of ``copies`` disjoint copies of the team (block-diagonal graphs)."""
    if copies == 1:
        return run
    jr = run.joint_reference
    return dataclasses.replace(
        run,
        q0=np.tile(run.q0, (copies, 1)),
        qd0=np.tile(run.qd0, (copies, 1)),
        adjacency_a=sp.block_diag([run.adjacency_a] * copies, format="csr"),
        adjacency_b=sp.block_diag([run.adjacency_b] * copies, format="csr"),
        offsets=np.tile(run.offsets, (copies, 1)),
        joint_reference=dataclasses.replace(
            jr, initial=np.tile(jr.initial, (copies, 1)), target=np.tile(jr.target, (copies, 1))
        ),
    )


class WorldClock:
    """α_d, α̇_d and s(t) per agent for worlds at different times t_w = k_w·T.

    The team's :class:`JointReference` and :class:`SoftStart` are evaluated once, at every
    t = k·T of an episode (the values ``simulate()`` uses at those samples), and read here
    by each world's k; :meth:`reference` and :meth:`soft_start` take the team's places.
    """

    def __init__(
        self, reference: JointReference, soft: SoftStart, period: float, steps: int, n: int
    ) -> None:
        times = np.arange(steps + 1) * period
        rows = [reference(float(t)) for t in times]  # once per episode length
        self.alpha = np.array([r[0][:n] for r in rows])  # (K, n, p)
        self.rate = np.array([r[1][:n] for r in rows])
        self.soft = np.array([soft(float(t)) for t in times])
        self.k = np.zeros(1, dtype=np.intp)
        self._cache: tuple[bytes, tuple[np.ndarray, ...]] | None = None

    def set_steps(self, k: np.ndarray) -> None:
        self.k = np.minimum(k, self.soft.size - 1)

    def reference(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(α_d, α̇_d, [α_d, α̇_d]) per agent, (W·n, ·) each, at each world's own time."""
        key = self.k.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]  # type: ignore[return-value]
        a = self.alpha[self.k].reshape(-1, self.alpha.shape[2])
        r = self.rate[self.k].reshape(-1, self.rate.shape[2])
        out = (a, r, np.ascontiguousarray(np.concatenate([a, r], axis=1)))
        self._cache = (key, out)
        return out

    def soft_start(self, t: float = 0.0) -> np.ndarray:
        """s per agent, (W·n, 1)."""
        n = self.alpha.shape[1]
        return np.repeat(self.soft[self.k], n)[:, None]


@dataclasses.dataclass
class StepResult:
    """One control period of every world: per agent (W·n, ·) and per world (W,)."""

    observations: np.ndarray  # (W·n, obs) float32
    rewards: np.ndarray  # (W·n,)
    terms: np.ndarray  # (W·n, len(TERMS))
    terminated: np.ndarray  # (W,) bool: a simulator event
    truncated: np.ndarray  # (W,) bool: the duration reached
    events: np.ndarray  # (W,) int8, codes of envs.pairs.EVENTS


class Worlds:
    """W worlds of ``scenario``'s team (see the module's docstring)."""

    def __init__(self, scenario: Scenario, num_worlds: int, options: EnvOptions) -> None:
        from quadmanip.sim.fast.build import build_fast_team, check_control_rate_fast
        from quadmanip.sim.fast.native import NativeUnavailable
        from quadmanip.sim.fast.vm import use_vm

        self.num_worlds = w = check_num_worlds(num_worlds)
        self.options = options
        self.scenario = scenario
        reason = fast_path_obstacle(scenario.control.law, scenario.solver.backend)
        if reason is not None:
            raise QuadmanipInputError(f"scenario: {reason}")
        run = run_spec(scenario)
        self.run = run
        self.n = n = run.n
        assert run.rate is not None
        self.period = 1.0 / run.rate
        self.sub, self.h = substeps(self.period, run.solver.dt)
        self.steps = int(math.floor(run.duration / self.period + 1e-9))
        try:
            with use_vm(resolve_backend(scenario.solver.backend) == "casadi-vm"):
                team = build_fast_team(_tiled(run, w))[0]
        except NativeUnavailable as exc:
            raise QuadmanipInputError(f"scenario: {exc}") from None
        check_control_rate_fast(team, run.rate)  # SampledRateWarning, as simulate()
        self.team = team
        self.n_dof = k = team.n_dof
        self.clock: WorldClock | None = None
        self.world_pairs: WorldPairs | None = None
        if w > 1:
            self.clock = WorldClock(run.joint_reference, run.soft_start, self.period, self.steps, n)
            team.reference = self.clock.reference  # type: ignore[method-assign]
            team.soft_start = self.clock.soft_start  # type: ignore[assignment]
            team.small = False  # the explicit messages (s per agent), never the dense W(t)
            self.world_pairs = WorldPairs(w, n)
        # the residual's part on the law's input w (envs.actions): added to what the
        # agents hear, zero outside step()
        self.extra_messages = np.zeros((w * n, team.m))
        heard = team.messages

        def messages(*args: Any, **kwargs: Any) -> np.ndarray:
            return heard(*args, **kwargs) + self.extra_messages

        team.messages = messages  # type: ignore[method-assign]
        self.filtered = run.filtered_rate
        self.blend = 1.0 - math.exp(-self.period / team.tau)
        self.par_on = team.sampled_parameters(team.tau, rate_on=True)
        self.par_off = team.sampled_parameters(team.tau, rate_on=False)
        self.monitor = Monitor(run.safe_distance, k)
        self.actuator = Actuator(run, options.action_mode, options.scale)
        self.observer = Observer(
            w, n, k, run.adjacency_a, options.observation_radius, options.max_neighbours
        )
        self.rewards = RewardTerms(w, run.adjacency_a, self.actuator.hover, options.reward_weights)
        self.offsets = np.tile(run.offsets, (w, 1))
        self.x0 = np.concatenate([run.q0, run.qd0], axis=1)  # one world's start
        self.x = np.ascontiguousarray(np.tile(self.x0, (w, 1)))
        self.k = np.zeros(w, dtype=np.intp)
        self.z = np.zeros((w * n, 3))
        self.memory = np.zeros((w * n, team.memory_size))
        self.rngs = [np.random.default_rng() for _ in range(w)]
        self.uses_law = options.action_mode == "residual"
        self.pairs = self._pairs(self.x)
        self.last_thrusts = np.tile(self.actuator.hover, (w * n, 1))

    # ------------------------------------------------------------------ pieces
    @property
    def action_size(self) -> int:
        return self.actuator.size

    @property
    def observation_size(self) -> int:
        return self.observer.size

    def time(self) -> np.ndarray:
        """Each world's time since its reset (s), (W,)."""
        return self.k * self.period

    def _t(self) -> float:
        """The scalar time the team's methods take: world 0's (the only one when W = 1;
        with W > 1 the references are per world, WorldClock)."""
        return float(self.k[0]) * self.period

    def _pairs(self, x: np.ndarray) -> Pairs:
        if self.world_pairs is not None:
            return self.world_pairs.within(x[:, 0:3], self.team.search_radius)
        positions = x[:, 0:3]
        if self.n < 2 or not np.isfinite(positions).all():
            return Pairs(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0))
        return self.team.pairs(np.ascontiguousarray(positions))

    def _sync_clock(self) -> None:
        if self.clock is not None:
            self.clock.set_steps(self.k)

    def joint_targets(self) -> np.ndarray:
        """α_d(t) of every agent at its world's time, (W·n, p)."""
        self._sync_clock()
        return self.team.reference(self._t())[0]

    def observe(self) -> np.ndarray:
        elapsed = np.repeat(self.k / max(self.steps, 1), self.n)
        return self.observer(self.x, self.offsets, self.joint_targets(), elapsed)

    # ------------------------------------------------------------------ reset and step
    def reset(self, worlds: np.ndarray, seeds: list[int | None] | None = None) -> None:
        """Start the worlds ``worlds`` (indices) anew: the scenario's start plus the
        options' jitter (drawn from each world's generator; a seed reseeds it), the law's
        memory at its start value and the φ_d filter at rest (as simulate() starts)."""
        worlds = np.asarray(worlds, dtype=np.intp)
        if worlds.size == 0:
            return
        n, k = self.n, self.n_dof
        jp, jv = self.options.position_jitter, self.options.velocity_jitter
        for index, world in enumerate(worlds.tolist()):
            seed = None if seeds is None else seeds[index]
            if seed is not None:
                self.rngs[world] = np.random.default_rng(seed)
            start = self.x0.copy()
            rng = self.rngs[world]
            if jp > 0.0:
                start[:, 0:3] += rng.uniform(-jp, jp, (n, 3))
            if jv > 0.0:
                start[:, k : k + 3] += rng.uniform(-jv, jv, (n, 3))
            self.x[world * n : (world + 1) * n] = start
        self.k[worlds] = 0
        rows = (worlds[:, None] * n + np.arange(n)).ravel()
        self.pairs = self._pairs(self.x)
        self.last_thrusts[rows] = self.actuator.hover
        if not self.uses_law:
            return
        self._sync_clock()
        team, t = self.team, self._t()
        law_in: np.ndarray | None = None
        if team.memory_size:
            start_memory = team.law_step(t, self.x, None, self.par_off, self.pairs)[2]
            assert start_memory is not None
            self.memory[rows] = start_memory[rows]
            law_in = self.memory
        if self.filtered:
            first = team.control(t, self.x, None, self.par_off, self.pairs, law_in)
            self.z[rows] = first.control.euler_desired[rows]

    def step(self, actions: np.ndarray) -> StepResult:
        """One control period of every world under ``actions`` (W·n, action_size)."""
        team = self.team
        actions = np.asarray(actions, dtype=float).reshape(self.x.shape[0], self.action_size)
        self._sync_clock()
        signals = None
        if self.uses_law:
            t = self._t()
            self.extra_messages = self.actuator.messages(actions)
            law_in = self.memory if team.memory_size else None
            if self.filtered:
                signals, memory_next, _ = team.law_step(
                    t, self.x, self.z, self.par_on, self.pairs, law_in
                )
                self.z = self.z + self.blend * (signals.control.euler_desired - self.z)
            else:
                signals, memory_next, _ = team.law_step(
                    t, self.x, None, self.par_off, self.pairs, law_in
                )
            self.extra_messages = np.zeros_like(self.extra_messages)
            if memory_next is not None:
                self.memory = np.array(memory_next, dtype=float)
        act = self.actuator(self.x, signals, actions)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            self.x = np.ascontiguousarray(team.plant_step(self.x, act, self.h, self.sub))
        self.k += 1
        self.last_thrusts = act.rotor_thrusts
        return self._outcome(act.rotor_thrusts)

    def _outcome(self, thrusts: np.ndarray) -> StepResult:
        self.pairs = pairs = self._pairs(self.x)
        events, collided = world_events(self.x, self.num_worlds, pairs, self.monitor)
        self._sync_clock()
        positions, velocities = self.x[:, 0:3], self.x[:, self.n_dof : self.n_dof + 3]
        with np.errstate(all="ignore"):
            # on a copy of the pairs: the law's next call builds its own view of them
            seen = dataclasses.replace(pairs, view=None)
            push = self.team.avoidance_gradient(positions, seen, self._t(), velocities)
            rewards, terms = self.rewards(
                self.x, self.n_dof, self.offsets, self.joint_targets(), collided, push, thrusts
            )
        truncated = (self.k >= self.steps) & (events == 0)
        return StepResult(self.observe(), rewards, terms, events > 0, truncated, events)

    @staticmethod
    def event_name(code: int) -> str:
        return EVENTS[int(code)]
