"""The team's controller as a callable, and the compiled plant, for a loop of your own.

:class:`TeamController` is the sampled-data controller that :func:`quadmanip.simulate`
runs (the compiled per-agent kernels with the cross-agent terms, one call for the whole
team), with its memory passed in and out instead of kept inside the loop::

    memory = controller.initial_memory(q0, qd0)
    for k in range(steps):
        command = controller(k * controller.period, state.q, state.qd, memory)
        state = plant.step(state, command, controller.period)
        memory = command.memory_next

:class:`CompiledPlant` is the built-in :class:`~quadmanip.sim.interface.Plant`: the
model's RK4 sub-steps in C under the held command, as the sampled loop takes them. With
both, this loop reproduces ``simulate()``'s sampled run (the same numbers: it calls the
same kernels in the same order). Build them from a scenario with
:func:`quadmanip.controller_for` and :func:`quadmanip.plant_for`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.interface import Command, ControllerMemory, TeamState
from quadmanip.sim.layout import POSITION

if TYPE_CHECKING:
    from quadmanip.sim.fast.team import FastTeam, Pairs
    from quadmanip.sim.signals import Signals

__all__ = ["CompiledPlant", "TeamController", "TeamPlant", "command_of", "substeps"]


def substeps(dt: float, plant_dt: float) -> tuple[int, float]:
    """(count, length) of the RK4 sub-steps of one period ``dt`` no longer than
    ``plant_dt`` (the sampled loop's rule, ``solver.dt``)."""
    count = max(1, int(math.ceil(dt / plant_dt - 1e-9)))
    return count, dt / count


class TeamController:
    """The sampled controller of a team: ``(t, q, q̇, memory) -> Command``.

    ``team`` is a :class:`quadmanip.sim.fast.team.FastTeam` in "sampled" mode (its gains,
    graphs, references, limits and control law; :func:`quadmanip.controller_for` builds
    it from a scenario); ``filtered_rate``: φ̇_d from the filter state in the memory
    (``control.desired_rate = "filtered"``) or zero. Call it once per ``period``, at
    t = k·period, with the memory the previous call returned: the φ_d filter is
    discretised exactly for that period. Every array has the agents on its leading axis.
    """

    def __init__(self, team: FastTeam, filtered_rate: bool = True) -> None:
        if team.mode != "sampled" or team.period is None:
            raise ValueError(
                "TeamController: the team must be built in 'sampled' mode with a control period"
            )
        if team.faults is not None:
            raise ValueError(
                "TeamController: the team carries faults (simulate()'s "
                "stages); the public controller is the fault-free one"
            )
        self.team = team
        self.filtered_rate = bool(filtered_rate)
        self.period = float(team.period)
        self.spec: AerialManipulatorSpec = team.spec
        self.n_agents = int(team.n)
        self.n_dof = int(team.n_dof)
        self.n_joints = int(team.p)
        self.memory_size = int(team.memory_size)
        self._blend = 1.0 - math.exp(-self.period / team.tau)
        self._par_on = team.sampled_parameters(team.tau, rate_on=True)
        self._par_off = team.sampled_parameters(team.tau, rate_on=False)

    @property
    def rate(self) -> float:
        """The control rate, Hz."""
        return 1.0 / self.period

    def __repr__(self) -> str:
        return (
            f"TeamController({self.n_agents} agents, law {self.team.law_name!r}, {self.rate:g} Hz)"
        )

    # ------------------------------------------------------------------ helpers
    def _state(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        shape = (self.n_agents, self.n_dof)
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if q.shape != shape or qd.shape != shape:
            raise ValueError(
                f"q and qd must be {shape} (agents × [x, y, z, φ, θ, ψ, α…]), "
                f"got {q.shape} and {qd.shape}"
            )
        return np.ascontiguousarray(np.concatenate([q, qd], axis=1))

    def _pairs(self, x: np.ndarray) -> Pairs:
        """The pairs the avoidance term sees at x (as the sampled loop finds them)."""
        from quadmanip.sim.fast.pairs import Pairs

        if self.n_agents < 2 or not np.all(np.isfinite(x[:, POSITION])):
            return Pairs(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0))
        return self.team.pairs(np.ascontiguousarray(x[:, POSITION]))

    def _law_memory(self, memory: ControllerMemory) -> np.ndarray | None:
        if not self.memory_size:
            return None
        law = np.asarray(memory.law, dtype=float)
        if law.shape != (self.n_agents, self.memory_size):
            raise ValueError(
                f"memory.law must be {(self.n_agents, self.memory_size)}, got {law.shape}"
            )
        return np.ascontiguousarray(law)

    # ------------------------------------------------------------------ the interface
    def initial_memory(self, q: np.ndarray, qd: np.ndarray, t: float = 0.0) -> ControllerMemory:
        """The memory at the first sample, as ``simulate()`` starts it: the law's memory
        at its start value, and the φ_d filter at rest on φ_d(t) (so φ̇_d = 0 at first)."""
        x = self._state(q, qd)
        team, n = self.team, self.n_agents
        pairs = self._pairs(x)
        law = np.zeros((n, self.memory_size))
        law_in: np.ndarray | None = None
        if self.memory_size:
            start = team.law_step(t, x, None, self._par_off, pairs)[2]
            assert start is not None
            law = np.array(start, dtype=float)
            law_in = law
        euler = np.zeros((n, 3))
        if self.filtered_rate:
            first = team.control(t, x, None, self._par_off, pairs, law_in)
            euler = np.array(first.control.euler_desired, dtype=float)
        return ControllerMemory(euler_filter=euler, law=law)

    def __call__(
        self, t: float, q: np.ndarray, qd: np.ndarray, memory: ControllerMemory
    ) -> Command:
        """The command at time t for the team at (q, q̇), each (n, n_dof), and the memory
        for the next sample (``Command.memory_next``)."""
        x = self._state(q, qd)
        team = self.team
        pairs = self._pairs(x)
        law_in = self._law_memory(memory)
        z = np.ascontiguousarray(memory.euler_filter, dtype=float)
        if z.shape != (self.n_agents, 3):
            raise ValueError(f"memory.euler_filter must be {(self.n_agents, 3)}, got {z.shape}")
        if self.filtered_rate:
            sig, law_next, _ = team.law_step(t, x, z, self._par_on, pairs, law_in)
            z_next = z + self._blend * (sig.control.euler_desired - z)
        else:
            sig, law_next, _ = team.law_step(t, x, None, self._par_off, pairs, law_in)
            z_next = z.copy()
        law = np.zeros((self.n_agents, 0)) if law_next is None else np.array(law_next, dtype=float)
        return command_of(sig, ControllerMemory(euler_filter=z_next, law=law))


def command_of(sig: Signals, memory: ControllerMemory, copy: bool = True) -> Command:
    """The :class:`Command` of one evaluation's signals (copies of its arrays, or views of
    them with ``copy`` False, as the sampled loop holds them for one period)."""
    act, ctl = sig.actuation, sig.control
    conv = np.array if copy else np.asarray
    return Command(
        thrusts=conv(act.rotor_thrusts, dtype=float),
        joint_torques=conv(act.joint_torques, dtype=float),
        euler_desired=conv(ctl.euler_desired, dtype=float),
        memory_next=memory,
        generalized_force=conv(ctl.u, dtype=float),
        joint_targets=conv(ctl.joint_targets, dtype=float),
        saturated=conv(act.saturated, dtype=bool),
        joint_saturated=conv(act.joint_saturated, dtype=bool),
    )


class CompiledPlant:
    """The built-in plant: every agent's dynamics (22) under the held command, by RK4
    sub-steps of at most ``plant_dt`` seconds, in C (the fast path's ``batch_rk4``).

    ``spec``: the robot every agent is (:class:`~quadmanip.model.AerialManipulatorSpec`);
    ``law``: which compiled library to take the plant step from (the plant is the same in
    every one; give the controller's law to share its library instead of compiling
    another). In C, or in CasADi's VM without a C compiler (as the fast path).
    """

    def __init__(
        self, spec: AerialManipulatorSpec, plant_dt: float = 1e-3, law: str = "simplified"
    ) -> None:
        if not plant_dt > 0.0:
            raise ValueError(f"plant_dt must be > 0, got {plant_dt!r}")
        from quadmanip.control.laws import law_source_key
        from quadmanip.sim.fast.team import sampled_library
        from quadmanip.sim.fast.vm import vm_selected

        self.spec = spec
        self.plant_dt = float(plant_dt)
        self.n_dof = spec.n_dof
        self._library = sampled_library(spec, law, law_source_key(law) or "", vm_selected())

    def __repr__(self) -> str:
        return f"CompiledPlant({self.spec.name!r}, plant_dt={self.plant_dt:g})"

    def step(self, state: TeamState, command: Command, dt: float, t: float = 0.0) -> TeamState:
        """The state ``dt`` seconds on (RK4 sub-steps of dt/⌈dt/plant_dt⌉; time-invariant,
        so ``t`` is not used)."""
        if state.n_dof != self.n_dof:
            raise ValueError(f"state has {state.n_dof} coordinates, the robot {self.n_dof}")
        count, h = substeps(float(dt), self.plant_dt)
        x = self._library.rk4(state.as_array(), command.thrusts, command.joint_torques, h, count)
        return TeamState.from_array(x)


class TeamPlant:
    """The plant of a :class:`~quadmanip.sim.fast.team.FastTeam`: its compiled RK4 (the
    kernels its controller uses) with its fault stages (the wind evaluated at every RK4
    stage from time ``t``): what ``simulate()``'s sampled loop drives by default."""

    def __init__(self, team: FastTeam, plant_dt: float) -> None:
        if not plant_dt > 0.0:
            raise ValueError(f"plant_dt must be > 0, got {plant_dt!r}")
        self.team = team
        self.plant_dt = float(plant_dt)

    def __repr__(self) -> str:
        return f"TeamPlant({self.team.n} agents, plant_dt={self.plant_dt:g})"

    def step(self, state: TeamState, command: Command, dt: float, t: float = 0.0) -> TeamState:
        """The state ``dt`` seconds after time ``t`` (RK4 sub-steps of dt/⌈dt/plant_dt⌉)."""
        from quadmanip.sim.signals import Actuation

        count, h = substeps(float(dt), self.plant_dt)
        act = Actuation(
            command.thrusts, command.joint_torques, command.saturated, command.joint_saturated
        )
        return TeamState.from_array(self.team.plant_step(state.as_array(), act, h, count, t))
