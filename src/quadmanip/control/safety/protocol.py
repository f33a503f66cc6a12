"""The safety-filter protocol: a force between sensed pairs of agents, added to the command.

A safety filter acts on the formation force each agent commands (u_f of eqs. 45/76, the
``w[0:3]`` a law hears, :class:`quadmanip.control.laws.AgentSymbols`) from what that agent
may know: the relative position and velocity of every agent inside its sensing range,
found by the same pair search the simulator uses for collisions (all pairs for small
teams, a k-d tree Verlet list for large ones; :mod:`quadmanip.sim.fast.pairs`).

It is written per **pair** (i, j), i < j, over arrays of all the pairs at once:
``pair_force(pairs)`` returns f_ij (P, 3), the force the pair adds to agent i's command;
agent j gets −f_ij. The force must be *odd*, f(−Δp, −Δv) = −f(Δp, Δv), so that −f_ij is
what agent j computes for itself from what it senses of i (the potential's eq. 44), and
zero for pairs at least ``radius`` apart (small teams pass every pair, large ones those
within ``radius``). Nothing else of the team enters: that is what makes it run for
10,000 agents in O(pairs).

The stiff solvers want ∂f/∂x: ``pair_jacobian(pairs)`` returns (∂f_ij/∂p_i, ∂f_ij/∂v_i),
(P, 3, 3) each (the second None for a filter that reads no velocities), or None, and the
simulator then differences ``pair_force`` itself, centrally over the pair's relative
position (and velocity), 6 (12) more calls per Jacobian, still O(pairs)
(:func:`numeric_pair_jacobian`). A sensing range (``faults.sensing.range``) scales each
pair's force by its detection factor: the simulator does that, not the filter.

The built-in is the paper's artificial potential (42)-(43), "apf" (:mod:`.apf`); a user's
filter is one file with ``@register("safety", NAME)`` (docs/extending.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["PairFilter", "PairView", "SafetyFilter", "numeric_pair_jacobian", "pair_view"]


@dataclass(slots=True, eq=False)
class PairView:
    """What the agents of each sensed pair know of each other at time ``t``.

    ``i``, ``j`` (P,): the pair's agents, i < j; ``diff`` (P, 3) = p_i − p_j and ``d2``
    (P,) = ‖p_i − p_j‖² (their own position estimates, m); ``dv`` (P, 3) = v_i − v_j
    (m/s) for a filter that reads velocities (None otherwise); ``n`` the team's size.
    Read-only by contract: the simulator builds one per evaluation (tens of thousands
    per run, so a plain slotted class, not a frozen one, whose ``__init__`` costs five
    times as much) and hands the same view to ``pair_force`` and ``pair_jacobian``; a
    filter that needs other values makes its own (``dataclasses.replace``).
    """

    t: float
    i: np.ndarray
    j: np.ndarray
    diff: np.ndarray
    d2: np.ndarray
    dv: np.ndarray | None
    n: int

    @property
    def distance(self) -> np.ndarray:
        """‖p_i − p_j‖ (P,)."""
        return np.sqrt(self.d2)


def pair_view(
    t: float,
    i: np.ndarray,
    j: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    diff: np.ndarray | None = None,
    d2: np.ndarray | None = None,
) -> PairView:
    """The :class:`PairView` of the pairs (i, j) of agents at ``positions`` (n, 3)."""
    if diff is None:
        diff = positions[i] - positions[j]
    if d2 is None:
        d2 = np.einsum("ij,ij->i", diff, diff)
    dv = None if velocities is None else velocities[i] - velocities[j]
    return PairView(float(t), i, j, diff, d2, dv, positions.shape[0])


@runtime_checkable
class SafetyFilter(Protocol):
    """A force between sensed pairs (registered with ``@register("safety", NAME)``).

    ``radius`` (m): it senses agents closer than this (the pair search's radius).
    ``reads_velocity``: ``pairs.dv`` is given (the relative velocities).
    ``pair_force(pairs)`` -> (P, 3): f_ij on agent i (−f_ij on j), odd, zero at d ≥ radius.
    ``pair_jacobian(pairs)`` -> (∂f/∂p_i (P, 3, 3), ∂f/∂v_i (P, 3, 3) or None), or None:
    the simulator differences ``pair_force``.
    """

    radius: float
    reads_velocity: bool

    def pair_force(self, pairs: PairView) -> np.ndarray: ...

    def pair_jacobian(self, pairs: PairView) -> tuple[np.ndarray, np.ndarray | None] | None: ...


class PairFilter:
    """Defaults for a filter: reads no velocities, no Jacobian of its own (differenced);
    subclasses give ``radius`` and write ``pair_force``."""

    radius: float
    reads_velocity: bool = False

    def pair_force(self, pairs: PairView) -> np.ndarray:
        raise NotImplementedError

    def pair_jacobian(self, pairs: PairView) -> tuple[np.ndarray, np.ndarray | None] | None:
        return None


def _difference(flt: SafetyFilter, pairs: PairView, field: str) -> np.ndarray:
    """∂f/∂(``field``) (P, 3, 3) by central differences over the pair's ``diff`` or ``dv``."""
    base = getattr(pairs, field)
    assert base is not None
    scale = np.maximum(np.sqrt(np.einsum("ij,ij->i", base, base)), 1.0)
    h = 1e-6 * scale  # truncation O(h²), round-off O(ε/h) ≈ 1e-10 relative
    out = np.empty((base.shape[0], 3, 3))
    for axis in range(3):
        shifted = []
        for sign in (1.0, -1.0):
            moved = base.copy()
            moved[:, axis] += sign * h
            if field == "diff":
                view = replace(pairs, diff=moved, d2=np.einsum("ij,ij->i", moved, moved))
            else:
                view = replace(pairs, dv=moved)
            shifted.append(np.asarray(flt.pair_force(view), dtype=float))
        out[:, :, axis] = (shifted[0] - shifted[1]) / (2.0 * h[:, None])
    return out


def numeric_pair_jacobian(
    flt: SafetyFilter, pairs: PairView
) -> tuple[np.ndarray, np.ndarray | None]:
    """(∂f/∂p_i, ∂f/∂v_i or None) of ``flt`` by central differences, (P, 3, 3) each.

    A pair's force depends on p_i − p_j (and v_i − v_j): ∂f/∂p_i = ∂f/∂Δp, ∂f/∂p_j = −∂f/∂Δp.
    """
    dp = _difference(flt, pairs, "diff")
    dv = _difference(flt, pairs, "dv") if flt.reads_velocity and pairs.dv is not None else None
    return dp, dv
