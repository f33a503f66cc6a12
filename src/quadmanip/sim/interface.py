"""The public controller and plant interface: plain data and one protocol.

A closed loop is a controller (:class:`quadmanip.sim.controller.TeamController`) and a
plant (anything with the :class:`Plant` protocol's ``step``), joined by these types:

* :class:`TeamState`: the team's q and q̇, (n, 6 + p) each, agents on the leading axis;
* :class:`ControllerMemory`: what the controller carries from one sample to the next
  (the φ_d filter state and the control law's own memory), explicit, never hidden;
* :class:`Command`: what the controller asks the actuators for at one sample (rotor
  thrusts and joint torques per agent, after the limits), with what it logs and its
  next memory.

All arrays are float64 numpy arrays; nothing here computes anything.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from quadmanip.sim.layout import layout_of

__all__ = ["Command", "ControllerMemory", "Plant", "TeamState"]


@dataclass(frozen=True)
class TeamState:
    """The state of n agents: ``q`` = [x, y, z, φ, θ, ψ, α1 … αp] and its rate ``qd``,
    each (n, n_dof) (m, rad, m/s, rad/s; the paper's coordinates)."""

    q: np.ndarray
    qd: np.ndarray

    def __post_init__(self) -> None:
        q = np.atleast_2d(np.asarray(self.q, dtype=float))
        qd = np.atleast_2d(np.asarray(self.qd, dtype=float))
        if q.ndim != 2 or q.shape != qd.shape or q.shape[1] < 6:
            raise ValueError(
                f"TeamState: q and qd must both be (n, 6 + p), got {q.shape} and {qd.shape}"
            )
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qd", qd)

    @property
    def n_agents(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_dof(self) -> int:
        return int(self.q.shape[1])

    def as_array(self) -> np.ndarray:
        """[q, q̇] side by side, (n, 2 n_dof), C-contiguous (the compiled kernels' layout,
        :class:`quadmanip.sim.layout.StateLayout`)."""
        n, k = self.q.shape
        layout = layout_of(k)
        x = np.empty((n, layout.width))
        x[:, layout.q], x[:, layout.qd] = self.q, self.qd
        return x

    @classmethod
    def from_array(cls, x: np.ndarray) -> TeamState:
        """The inverse of :meth:`as_array`: x is (n, 2 n_dof)."""
        x = np.asarray(x, dtype=float)
        layout = layout_of(x.shape[1] // 2)
        return cls(x[:, layout.q].copy(), x[:, layout.qd].copy())


@dataclass(frozen=True)
class ControllerMemory:
    """What the team's controller remembers between samples, for every agent.

    ``euler_filter`` (n, 3): the state z of the first-order filter of φ_d from which
    φ̇_d = (φ_d − z)/τ is estimated (errata 9; zeros and unused when the scenario's
    ``control.desired_rate`` is not "filtered"). ``law`` (n, m): the control law's own
    memory (m = 0 for a law without one, such as the simplified law (76)-(78)).
    """

    euler_filter: np.ndarray
    law: np.ndarray


@dataclass(frozen=True)
class Command:
    """The controller's output at one sample, for n agents with p joints each.

    ``thrusts`` (n, 4): rotor thrusts, N, along body z, after the rotor limits;
    ``joint_torques`` (n, p): N·m, after the joint torque limit. The plant holds both
    for one period (zero-order hold). ``euler_desired`` (n, 3): φ_d, θ_d, ψ_d, rad.
    ``memory_next``: the controller's memory for the next sample. Also logged:
    ``generalized_force`` (n, n_dof), the desired u of eq. (34) before allocation and
    limits; ``joint_targets`` (n, p), α_d at this sample; ``saturated`` (n, 4) and
    ``joint_saturated`` (n, p), which actuators sit at a limit.
    """

    thrusts: np.ndarray
    joint_torques: np.ndarray
    euler_desired: np.ndarray
    memory_next: ControllerMemory
    generalized_force: np.ndarray
    joint_targets: np.ndarray
    saturated: np.ndarray
    joint_saturated: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """A team's physics: the state ``dt`` seconds on under a held :class:`Command`.

    ``t`` is the time at the start of the step (a time-varying plant needs it: the wind
    stage of ``[faults]``); a plant that does not depend on time ignores it, and the
    default 0.0 keeps ``step(state, command, dt)`` working. The built-in ones:
    :class:`quadmanip.sim.controller.CompiledPlant` (the model's compiled RK4),
    :class:`quadmanip.sim.controller.TeamPlant` (the same with a team's fault stages, the
    plant :func:`quadmanip.simulate`'s sampled loop drives) and
    :class:`quadmanip.sim.mujoco_plant.MujocoPlant` (MuJoCo, docs/mujoco.md); any object
    with this ``step`` closes the loop with a :class:`~quadmanip.sim.controller.TeamController`.
    """

    def step(self, state: TeamState, command: Command, dt: float, t: float = 0.0) -> TeamState:
        """The state ``dt`` seconds after ``state`` (at time ``t``) under ``command``."""
        ...
