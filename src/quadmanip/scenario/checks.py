"""Cross-field checks of a typed Scenario: hover, radii, starts, graphs, timing.

:func:`quadmanip.scenario.loader.validate_scenario` runs them in order; each raises a
:class:`~quadmanip.scenario.messages.ScenarioError` on the first problem it finds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario.messages import ScenarioError
from quadmanip.scenario.schema import GraphConfig, Scenario

#: From this many agents the start and graph checks use a k-d tree and sparse graphs.
_SPARSE_CHECK_MIN = 256


def check_hover(scn: Scenario, spec: Any) -> None:
    weight = spec.total_mass * spec.gravity
    hover = weight / 4.0
    lo, hi = spec.quadrotor.thrust_min, spec.quadrotor.thrust_max
    if hi is not None and 4.0 * hi < weight:
        raise ScenarioError(
            "robot.thrust_max",
            f"four rotors of at most {hi:g} N give {4.0 * hi:g} N, less than the robot's "
            f"weight {spec.total_mass:g} kg × {spec.gravity:g} m/s² = {weight:.4g} N, so it "
            f"cannot hover; give thrust_max > {hover:.4g} N",
        )
    if lo is not None and lo > hover:
        raise ScenarioError(
            "robot.thrust_min",
            f"every rotor pushes at least {lo:g} N, more than the hover thrust {hover:.4g} N "
            f"per rotor ({spec.total_mass:g} kg), so the robot cannot hold still; give "
            f"thrust_min < {hover:.4g} N",
        )


def check_avoidance(scn: Scenario) -> None:
    big_r, r = scn.avoidance.detection_radius, scn.avoidance.safe_distance
    if r >= big_r:
        raise ScenarioError(
            "avoidance.safe_distance",
            f"r = {r:g} m is not smaller than detection_radius R = {big_r:g} m, so the "
            "potential (42) has no room to act; give 0 < safe_distance < detection_radius",
        )


def check_agents(scn: Scenario, n_joints: int, robot_name: str) -> None:
    for i, agent in enumerate(scn.agents):
        for field in ("joints", "joint_target"):
            values = getattr(agent, field)
            if values is not None and len(values) != n_joints:
                raise ScenarioError(
                    f"agents.{i}.{field}",
                    f"has {len(values)} angles but the '{robot_name}' arm has {n_joints} "
                    f"joints; give {n_joints} angles in rad (or leave {field} out for zeros)",
                )
    if not scn.avoidance.enabled or scn.n_agents < 2:
        return
    r = scn.avoidance.safe_distance
    pos = np.array([a.position for a in scn.agents], dtype=float)
    if scn.n_agents > _SPARSE_CHECK_MIN:
        # Large teams: only pairs within r matter; a k-d tree finds them in O(n log n).
        from scipy.spatial import cKDTree

        close = cKDTree(pos).query_pairs(r, output_type="ndarray")
        if close.size:
            close = np.sort(close, axis=1)
            i, j = (int(v) for v in close[np.lexsort((close[:, 1], close[:, 0]))[0]])
            d = float(np.linalg.norm(pos[i] - pos[j]))
            raise ScenarioError(
                f"agents.{j}.position",
                f"agents {i} and {j} start {d:.4g} m apart, within the safe "
                f"distance r = {r:g} m (avoidance.safe_distance); place every pair of "
                "agents more than r apart",
            )
        return
    with np.errstate(over="ignore", invalid="ignore"):
        dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    for i in range(scn.n_agents):
        for j in range(i + 1, scn.n_agents):
            if not dist[i, j] > r:
                raise ScenarioError(
                    f"agents.{j}.position",
                    f"agents {i} and {j} start {dist[i, j]:.4g} m apart, within the safe "
                    f"distance r = {r:g} m (avoidance.safe_distance); place every pair of "
                    "agents more than r apart",
                )


def check_graph(scn: Scenario, field: str, cfg: GraphConfig) -> None:
    n = scn.n_agents
    if cfg.topology == "custom":
        adj = cfg.adjacency
        if adj is None:
            raise ScenarioError(
                f"{field}.adjacency",
                f"is required when topology = 'custom'; give an {n} x {n} matrix of weights, "
                "one row per agent",
            )
        rows = len(adj)
        widths = sorted({len(row) for row in adj})
        if rows != n or widths != [n]:
            size = (
                f"{rows} x {widths[0]}" if len(widths) == 1 else f"{rows} rows of lengths {widths}"
            )
            extra = max([rows, *widths])
            ghost = (
                f": indices {n}..{extra - 1} name agents that don't exist" if extra > n else ""
            )
            raise ScenarioError(
                f"{field}.adjacency",
                f"is {size} but the scenario has {n} agents (0..{n - 1}){ghost}; give an "
                f"{n} x {n} matrix, one row and column per agent",
            )
    elif cfg.adjacency is not None:
        raise ScenarioError(
            f"{field}.adjacency",
            f"is given but topology = '{cfg.topology}' does not use it; set topology = "
            "'custom' to use it, or remove adjacency",
        )
    if cfg.topology == "k_nearest":
        if cfg.k is None:
            raise ScenarioError(
                f"{field}.k",
                f"is required when topology = 'k_nearest'; give an integer in 1..{max(1, n - 1)}",
            )
    elif cfg.k is not None:
        raise ScenarioError(
            f"{field}.k",
            f"is given but topology = '{cfg.topology}' does not use it; set topology = "
            "'k_nearest' to use it, or remove k",
        )
    if cfg.topology != "custom" and cfg.weight <= 0.0 and n > 1:
        raise ScenarioError(
            f"{field}.weight",
            "is 0, so no agent hears any other (the graph has no edges); give a weight > 0, "
            "e.g. 0.5 (errata 12)",
        )

    from quadmanip.control.graph import make_graph

    positions = [a.position for a in scn.agents]
    if n > _SPARSE_CHECK_MIN and cfg.topology in ("ring", "path", "star", "k_nearest") and (
        cfg.topology != "k_nearest" or (cfg.k is not None and 1 <= cfg.k <= n - 1)
    ):
        # Large teams: the same graph, sparse (a dense n x n adjacency is 800 MB at 10^4).
        from scipy.sparse.csgraph import connected_components

        from quadmanip.topology import sparse_adjacency

        adjacency = sparse_adjacency(cfg.topology, cfg.weight, np.asarray(positions, dtype=float),
                                     k=cfg.k, adjacency=cfg.adjacency)
        count, labels = connected_components(adjacency, directed=False)
        connected = count == 1
    else:
        try:
            graph = make_graph(
                cfg.topology, n, cfg.weight if cfg.weight > 0 else 1.0, adjacency=cfg.adjacency,
                positions=positions, k=cfg.k,
            )
        except QuadmanipInputError as exc:
            head, sep, detail = str(exc).partition(": ")
            sub = head.split("/")[-1].partition(".")[2] if sep else ""
            path = f"{field}.{sub}" if sub else field
            raise ScenarioError(path, detail if sep else str(exc)) from None
        connected = graph.is_connected()
        labels = None
    if not connected:
        from scipy.sparse.csgraph import connected_components

        if labels is None:
            _, labels = connected_components(graph.adjacency > 0.0, directed=False)
        groups = [sorted(np.flatnonzero(labels == c).tolist()) for c in np.unique(labels)]
        shown = " | ".join("{" + ", ".join(map(str, g)) + "}" for g in groups)
        where = {"custom": "adjacency", "k_nearest": "k"}.get(cfg.topology, "topology")
        raise ScenarioError(
            f"{field}.{where}",
            f"the graph is not connected: agents {shown} never exchange information, so "
            "the formation cannot reach consensus (Sec. 2.1); add edges joining the groups",
        )


def check_timing(scn: Scenario) -> None:
    dt = scn.output.sample_dt
    if scn.duration < dt:
        raise ScenarioError(
            "duration",
            f"{scn.duration:g} s is shorter than output.sample_dt = {dt:g} s, so nothing "
            "would be logged; make duration >= sample_dt",
        )
