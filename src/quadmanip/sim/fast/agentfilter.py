"""The per-agent safety filter's stage of the fast path (``avoidance.kind = "cbf"``, …).

:class:`AgentFilterStage` is the part of :class:`~quadmanip.sim.fast.team.FastTeam` that
runs an :class:`~quadmanip.control.safety.AgentFilter`: where w is formed (the continuous
right-hand side and the sampled controller), :meth:`AgentFilterStage.filter_messages`
adds each agent's correction Δw_f to the formation part w[0:3] of the message it hears,
from the same pairs the potential would use (searched within the filter's radius). The
nominal acceleration it hands the filter is p̈ = (w_f − K_p ṗ)/m of the law (76), m the
robot's total mass M11. A sensing range drops the pairs beyond it (and is the radius the
filter fades its constraints in by, ``AgentView.radius``); agents that do no
avoidance of their own (``mute``) get no correction. The correction is left out of the
stiff solvers' Jacobian (continuous runs): it is zero while every pair is safe and
piecewise smooth when active, and the solver's Newton iteration absorbs it
(docs/safety.md). It counts evaluations, agents corrected and infeasible problems:
:meth:`AgentFilterStage.safety_report`, which summary.json reports as "safety_filter".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from quadmanip.control.data import Gains
from quadmanip.control.safety import AgentFilter, AgentView, pair_view
from quadmanip.sim.fast.pairs import Pairs
from quadmanip.sim.layout import POSITION

__all__ = ["AgentFilterStage"]


class AgentFilterStage:
    """Per-agent safety filter of a team (mixed into FastTeam, which sets the fields)."""

    n: int
    n_dof: int
    gains: Gains
    reach: float | None
    mute: np.ndarray | None
    safety: Any
    avoidance: tuple[float, float] | None
    mass_matrix: Callable[[np.ndarray], np.ndarray]  # FastTeam's: M(q) of one agent
    #: the team's per-agent filter (None: none, or a pairwise one)
    agent_filter: AgentFilter | None = None

    def use_filter(self, flt: Any) -> None:
        """Make ``flt`` the team's safety filter: an agent filter runs here (the pair
        search keeps its radius, the pairwise force is off), any other as before."""
        super().use_filter(flt)  # type: ignore[misc]
        if isinstance(flt, AgentFilter):
            self.safety = None
            self.avoidance = None
            self.agent_filter = flt
            self._robot_mass = float(self.mass_matrix(np.zeros(self.n_dof))[0, 0])
            self._k_p = np.asarray(self.gains.k_p, dtype=float)
            self.safety_counts = {
                "evaluations": 0,
                "active_evaluations": 0,
                "corrected_agents": 0,
                "infeasible_evaluations": 0,
                "infeasible_agents": 0,
                "first_infeasible_time": math.inf,
                "max_correction": 0.0,
            }
        else:
            self.agent_filter = None

    def filter_messages(
        self, t: float, q: np.ndarray, qd: np.ndarray, w: np.ndarray, pairs: Pairs
    ) -> np.ndarray:
        """w with each agent's correction added to w[0:3] (w itself when no agent filter)."""
        flt = self.agent_filter
        if flt is None:
            return w
        counts = self.safety_counts
        counts["evaluations"] += 1
        positions = np.ascontiguousarray(q[:, POSITION])
        velocities = np.ascontiguousarray(qd[:, POSITION])
        i, j, d2, diff = pairs.i, pairs.j, pairs.d2, pairs.diff
        limit = flt.radius if self.reach is None else min(flt.radius, self.reach)
        keep = d2 <= limit * limit
        if not keep.all():
            i, j, d2 = i[keep], j[keep], d2[keep]
            diff = None if diff is None else diff[keep]
        if i.size == 0:
            return w
        view = pair_view(t, i, j, positions, velocities, diff=diff, d2=d2)
        force = w[:, 0:3]
        acc = (force - self._k_p * velocities) / self._robot_mass
        out = flt.agent_correction(
            AgentView(view, positions, velocities, acc, np.array(force), self._robot_mass, limit)
        )
        delta = np.asarray(out.force, dtype=float)
        if delta.shape != (self.n, 3):
            raise ValueError(
                f"avoidance.kind: the safety filter's agent_correction returned shape "
                f"{delta.shape} for {self.n} agents; it must be (n, 3)"
            )
        active, infeasible = np.asarray(out.active, bool), np.asarray(out.infeasible, bool)
        if self.mute is not None:
            delta = np.where(self.mute[:, None], 0.0, delta)
            active, infeasible = active & ~self.mute, infeasible & ~self.mute
        if active.any():
            counts["active_evaluations"] += 1
            counts["corrected_agents"] += int(active.sum())
            size = float(np.sqrt(np.einsum("ik,ik->i", delta, delta)).max())
            counts["max_correction"] = max(counts["max_correction"], size)
        if infeasible.any():
            counts["infeasible_evaluations"] += 1
            counts["infeasible_agents"] += int(infeasible.sum())
            counts["first_infeasible_time"] = min(counts["first_infeasible_time"], float(t))
        w = w.copy()
        w[:, 0:3] += delta
        return w

    def safety_report(self) -> dict[str, Any] | None:
        """The agent filter's counters (None without one); ``first_infeasible_time`` None
        when no problem was infeasible. Evaluations include a solver's rejected trials."""
        if self.agent_filter is None:
            return None
        report: dict[str, Any] = {"kind": type(self.agent_filter).__name__}
        report.update(self.safety_counts)
        if not math.isfinite(report["first_infeasible_time"]):
            report["first_infeasible_time"] = None
        return report
