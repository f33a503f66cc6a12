"""The second kind of safety filter: each agent corrects its own nominal command.

A :class:`~.protocol.SafetyFilter` ("apf") is a pairwise odd force; an **agent filter**
is what a control barrier function needs instead: every agent solves its own small
problem from what it may know (its own state and nominal command, the relative state of
the agents it senses) and returns a correction Δw_f of the formation force it hears.
The simplified law (76) is u_f = C12 φ̇ + C13 α̇ + G1 + w_f − K_p ṗ, so Δw_f is the same
change of the commanded force u_f, and of the acceleration the translational row of
(22) gives, m p̈ = w_f − K_p ṗ (M11 = m I; the couplings M12 φ̈ + M13 α̈ and the
attitude loop's lag left out).

``agent_correction(view)`` takes an :class:`AgentView`, batched over agents and over
the sensed pairs (the same pair search as the potential's, within ``radius``), and
returns an :class:`AgentCorrection`: Δw_f (n, 3) with, per agent, whether its filter
acted and whether its problem was infeasible (the simulator counts both; summary.json
reports them). It must return zeros where nothing is at risk, so that a safe formation
is left exact. The fast path adds Δw_f to w_f where w is formed, for continuous and
sampled runs alike; the stiff solvers' Jacobian leaves it out (docs/safety.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from quadmanip.control.safety.protocol import PairView

__all__ = ["AgentCorrection", "AgentFilter", "AgentFilterBase", "AgentView"]


@dataclass(frozen=True)
class AgentView:
    """What each agent knows when it filters its command, at time ``pairs.t``.

    ``pairs``: the sensed pairs (i < j, d ≤ radius; ``dv`` given); ``positions``,
    ``velocities`` (n, 3): the agents' own estimates; ``acceleration`` (n, 3): the nominal
    p̈ = (w_f − K_p ṗ)/m of each agent's law; ``force`` (n, 3): its nominal w_f (N);
    ``mass``: m, the robot's total mass (kg), so that Δp̈ = Δw_f/m; ``radius`` (m): how
    far the agents sense in this run (the filter's radius, or a shorter sensing range).
    """

    pairs: PairView
    positions: np.ndarray
    velocities: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray
    mass: float
    radius: float


@dataclass(frozen=True)
class AgentCorrection:
    """Δw_f (n, 3) per agent, and per agent (n,) bool: ``active`` (its filter changed the
    command) and ``infeasible`` (no command met its constraints: a best effort applied)."""

    force: np.ndarray
    active: np.ndarray
    infeasible: np.ndarray


@runtime_checkable
class AgentFilter(Protocol):
    """A per-agent safety filter (registered with ``@register("safety", NAME)``).

    ``radius`` (m): it senses agents closer than this. ``agent_correction(view)`` ->
    :class:`AgentCorrection`, zero for every agent with nothing at risk.
    """

    radius: float

    def agent_correction(self, view: AgentView) -> AgentCorrection: ...


class AgentFilterBase:
    """Base of an agent filter: subclasses give ``radius`` and ``agent_correction``."""

    radius: float

    def agent_correction(self, view: AgentView) -> AgentCorrection:
        raise NotImplementedError
