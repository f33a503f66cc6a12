"""Cross-field checks of transport (issue 14): the pinned agents, the shapes, directed graphs.

Formation tracking converges when every agent hears the reference, directly or relayed:
a directed spanning tree of graph A (and of graph B for the velocities) rooted at the
pinned agents (docs/transport.md). Without a reference, a directed graph needs one agent
that everyone hears from, relayed (a rooted spanning tree) for consensus. A graph that
breaks it is one line naming the agents that never hear.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmanip.scenario.messages import ScenarioError

__all__ = ["check_transport"]


def _names(agents: list[int]) -> str:
    shown = ", ".join(map(str, agents[:12]))
    return shown + (f" and {len(agents) - 12} more" if len(agents) > 12 else "")


def check_transport(scn: Any) -> None:
    """``[reference]``, ``[[shape_changes]]`` and the directed graphs of ``scn``."""
    n = scn.n_agents
    ref = scn.reference
    if ref.active:
        for k, agent in enumerate(ref.pinned):
            if not 0 <= agent < n:
                raise ScenarioError(
                    f"reference.pinned.{k}",
                    f"no agent {agent}; the scenario has agents 0 to {n - 1} (0-based)",
                )
        if len(set(ref.pinned)) != len(ref.pinned):
            raise ScenarioError("reference.pinned", "names an agent twice; list each once")
    last_end = 0.0
    for k, change in enumerate(scn.shape_changes):
        if len(change.offsets) != n:
            raise ScenarioError(
                f"shape_changes.{k}.offsets",
                f"has {len(change.offsets)} offsets but the scenario has {n} agents; give one "
                "[x, y, z] per agent",
            )
        if change.time < last_end:
            raise ScenarioError(
                f"shape_changes.{k}.time",
                f"{change.time:g} s starts before the previous change ends ({last_end:g} s); "
                "give the changes in time order, each after the one before has finished",
            )
        last_end = change.time + change.duration
    graphs = [("graph", scn.graph)]
    if scn.velocity_graph is not None:
        graphs.append(("velocity_graph", scn.velocity_graph))
    for field, cfg in graphs:
        _check_reach(scn, field, cfg)


def _check_reach(scn: Any, field: str, cfg: Any) -> None:
    from quadmanip.control.topology import adjacency_of, from_settings
    from quadmanip.control.topology.reach import roots, unreachable

    if scn.n_agents < 2:
        return
    topology = from_settings(cfg)
    if not (topology.directed or scn.reference.active):
        return  # undirected, no leader: connectivity (scenario/checks.py) is enough
    positions = np.asarray([a.position for a in scn.agents], dtype=float)
    adjacency = adjacency_of(topology, positions, cfg.topology)
    where = f"{field}.adjacency" if cfg.adjacency is not None else f"{field}.topology"
    if scn.reference.active:
        lost = unreachable(adjacency, scn.reference.pinned)
        if lost:
            raise ScenarioError(
                where,
                f"agents {_names(lost)} never hear the reference: no path of a_ij > 0 (i "
                f"hears j) leads to them from the pinned agents {scn.reference.pinned}; add "
                "edges from them, or pin one of them (reference.pinned)",
            )
    elif not roots(adjacency):
        heard = np.asarray(adjacency.sum(axis=1)).ravel() > 0
        deaf = np.flatnonzero(~heard).tolist()
        detail = f"agents {_names(deaf)} hear nobody" if len(deaf) > 1 else "it has no root"
        raise ScenarioError(
            where,
            f"the directed graph has no agent that every other hears from, directly or "
            f"relayed ({detail}), so the formation cannot reach consensus; add edges so "
            "that one agent reaches all",
        )
