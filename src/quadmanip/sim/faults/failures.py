"""Faults that happen at a time: links lost for good, agents failing; and the actuators.

:class:`Timeline` applies every edge loss and agent failure due by t and logs it, the
same for both paths; each path then rebuilds its graphs for the new edge set. A failed
agent stops transmitting (its links go); "hover": it holds the position it had with its
own controller (consensus replaced by k (p − p_hold), k its degree in A; no avoidance of
its own); "fall": its rotor thrusts and joint torques are zero (the actuation mask), and
its roll and pitch are no longer checked for flips (there is no ground: it keeps falling).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.sim.faults.common import EPS
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.signals import Actuation


@dataclass
class Timeline:
    """Edge losses and agent failures applied so far (changes only at :meth:`advance`)."""

    config: Any  # FaultsConfig
    lost: set[tuple[str, int, int]] = field(default_factory=set)  # (graph, i < j)
    failed: dict[int, tuple[str, np.ndarray, float]] = field(default_factory=dict)
    log: list[dict[str, Any]] = field(default_factory=list)

    def reset(self) -> None:
        self.lost.clear()
        self.failed.clear()
        self.log.clear()

    def times(self) -> set[float]:
        return {e.time for e in self.config.edge_loss} | {f.time for f in self.config.agent_failure}

    def advance(self, t: float, positions: np.ndarray) -> bool:
        """Apply what is due by t (positions: where agents are); True if anything did."""
        changed = False
        for k, loss in enumerate(self.config.edge_loss):
            if loss.time <= t + EPS:
                i, j = sorted(loss.edge)
                for g in ("position", "velocity"):
                    if loss.graphs in ("both", g) and (g, i, j) not in self.lost:
                        self.lost.add((g, i, j))
                        changed = True
                        self.log.append(
                            {
                                "time": float(t),
                                "fault": f"edge_loss.{k}",
                                "what": f"{g} edge ({i}, {j}) lost",
                            }
                        )
        for k, failure in enumerate(self.config.agent_failure):
            i = failure.agent
            if failure.time <= t + EPS and i not in self.failed:
                self.failed[i] = (failure.mode, positions[i].copy(), float(t))
                changed = True
                self.log.append(
                    {
                        "time": float(t),
                        "fault": f"agent_failure.{k}",
                        "what": f"agent {i} failed ({failure.mode}) at "
                        f"{np.round(positions[i], 3).tolist()}",
                    }
                )
        return changed

    def key(self) -> tuple:
        """Names the edge set in force (for caching each one's graphs)."""
        return (
            tuple(sorted(self.lost)),
            tuple(sorted((i, m) for i, (m, _, _) in self.failed.items())),
        )

    def masks(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hover, fall) (n,) bools and the hold points (n, 3) of the hovering agents."""
        hover = np.zeros(n, dtype=bool)
        fall = np.zeros(n, dtype=bool)
        hold = np.zeros((n, 3))
        for i, (mode, point, _) in self.failed.items():
            (hover if mode == "hover" else fall)[i] = True
            hold[i] = point
        return hover, fall, hold

    def lost_edges(self, graph: str) -> list[tuple[int, int]]:
        return [(i, j) for g, i, j in self.lost if g == graph]

    def report(self) -> dict[str, Any]:
        """The failed agents: mode, time and where they were."""
        return {
            str(i): {"mode": mode, "time": tf, "position": point.tolist()}
            for i, (mode, point, tf) in self.failed.items()
        }


def dead(act: Actuation, fall: np.ndarray) -> Actuation:
    """Zero rotor thrusts and joint torques of the fallen agents (the actuation mask)."""
    thrusts = act.rotor_thrusts.copy()
    torques = act.joint_torques.copy()
    sat, joint_sat = act.saturated.copy(), act.joint_saturated.copy()
    thrusts[fall] = 0.0
    torques[fall] = 0.0
    sat[fall] = False
    joint_sat[fall] = False
    return Actuation(thrusts, torques, sat, joint_sat)


@dataclass(frozen=True)
class FaultMonitor(Monitor):
    """The run's monitor, without flip checks on agents that have fallen."""

    fault: Any = None  # anything with a ``falling`` (n,) bool mask

    def check(self, t: float, x: np.ndarray) -> Any:
        fall = self.fault.falling if self.fault is not None else None
        if fall is not None and fall.any():
            x = x.copy()
            x[fall, 3:5] = 0.0
        return super().check(t, x)


def check_edge_losses(
    cfg: Any,
    in_a: Callable[[int, int], bool],
    in_b: Callable[[int, int], bool],
    edges: Callable[[], Any],
) -> None:
    """Every lost edge must be one of the graph(s) it is lost from (an input error)."""
    for k, loss in enumerate(cfg.edge_loss):
        i, j = loss.edge
        a, b = in_a(i, j), in_b(i, j)
        wanted = {"both": a or b, "position": a, "velocity": b}[loss.graphs]
        if not wanted:
            raise QuadmanipInputError(
                f"faults.edge_loss.{k}.edge: ({i}, {j}) is not an edge of the "
                f"{'graphs' if loss.graphs == 'both' else loss.graphs + ' graph'}; "
                f"the position graph's edges are {edges()}"
            )
