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
    rotors = spec.quadrotor.n_rotors
    hover = weight / rotors
    lo, hi = spec.quadrotor.thrust_min, spec.quadrotor.thrust_max
    if hi is not None and rotors * hi < weight:
        raise ScenarioError(
            "robot.thrust_max",
            f"{rotors} rotors of at most {hi:g} N give {rotors * hi:g} N, less than the robot's "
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
            f"safety filter ({scn.avoidance.kind}) has no room to act; give 0 < "
            "safe_distance < detection_radius",
        )
    reach = scn.faults.sensing.range
    if scn.avoidance.enabled and reach is not None and reach <= r:
        raise ScenarioError(
            "faults.sensing.range",
            f"{reach:g} m is not larger than avoidance.safe_distance r = {r:g} m, so no "
            "agent senses another before they are too close; give range > safe_distance "
            "(or leave it out: the detection radius R)",
        )


def check_parts(scn: Scenario) -> None:
    """The safety filter and the disturbance the scenario names, built once: a bad option
    or a plugin's failing factory is refused now, not by ``run``."""
    from quadmanip.control.safety import make_filter
    from quadmanip.sim.faults.disturbance import make_disturbance

    av, faults = scn.avoidance, scn.faults
    kind = faults.disturbance.kind
    if kind == "wind" and faults.disturbance.options:
        raise ScenarioError(
            "faults.disturbance.options",
            "the built-in wind takes its settings from [faults.wind]; remove options, or "
            "set faults.disturbance.kind to a disturbance that takes them",
        )
    wind = faults.wind
    if kind != "wind" and wind.active:
        which = (
            "velocity" if any(wind.velocity) else "gusts" if wind.gusts else "turbulence.intensity"
        )
        raise ScenarioError(
            f"faults.wind.{which}",
            f"sets the built-in wind, but faults.disturbance.kind = '{kind}' replaces it; "
            "set kind = 'wind', or leave the wind at rest ([faults.wind.drag] still gives "
            "the bodies' drag)",
        )
    try:
        if av.enabled:
            offsets = np.array([a.offset for a in scn.agents], dtype=float)
            make_filter(av.kind, av.detection_radius, av.safe_distance, av.options, offsets)
        if kind != "wind":
            make_disturbance(faults, scn.seed if faults.seed is None else faults.seed)
    except QuadmanipInputError as exc:
        head, sep, detail = str(exc).partition(": ")
        raise ScenarioError(head, detail) if sep else exc from None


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
    """The graph ``field`` is the registered topology's, with its options, and connected."""
    from scipy.sparse.csgraph import connected_components

    from quadmanip.control.topology import adjacency_of, make_topology, parameters, takers

    n = scn.n_agents
    params = parameters(cfg.topology)  # a registered name: the schema checked it
    fixes = {
        "adjacency": f"give an {n} x {n} matrix of weights, one row per agent",
        "k": f"give an integer in 1..{max(1, n - 1)}",
    }
    for key, fix in fixes.items():
        given = getattr(cfg, key) is not None
        if params.get(key) and not given:
            raise ScenarioError(
                f"{field}.{key}", f"is required when topology = '{cfg.topology}'; {fix}"
            )
        if given and key not in params:
            users = " or ".join(f"'{u}'" for u in takers(key))
            raise ScenarioError(
                f"{field}.{key}",
                f"is given but topology = '{cfg.topology}' does not use it; "
                + (f"set topology = {users} to use it, or " if users else "")
                + f"remove {key}",
            )
    if cfg.adjacency is not None:
        _check_adjacency_size(field, cfg.adjacency, n)
    if "weight" in params and cfg.weight <= 0.0 and n > 1:
        raise ScenarioError(
            f"{field}.weight",
            "is 0, so no agent hears any other (the graph has no edges); give a weight > 0, "
            "e.g. 0.5 (errata 12)",
        )
    positions = np.asarray([a.position for a in scn.agents], dtype=float)
    try:
        topology = make_topology(
            cfg.topology,
            cfg.weight if cfg.weight > 0 else 1.0,
            k=cfg.k,
            adjacency=cfg.adjacency,
            options=cfg.options,
            directed=cfg.directed,
        )
        _check_supported(field, cfg.topology, topology)
        adjacency = adjacency_of(topology, positions, cfg.topology)
    except ScenarioError:
        raise
    except QuadmanipInputError as exc:
        head, sep, detail = str(exc).partition(": ")
        sub = head.split("/")[-1].partition(".")[2] if sep else ""
        if sub and sub.partition(".")[0] not in GraphConfig.model_fields and sub in cfg.options:
            sub = f"options.{sub}"  # a built-in's option named as its Python argument
        raise ScenarioError(
            f"{field}.{sub}" if sub else field, detail if sep else str(exc)
        ) from None
    count, labels = connected_components(adjacency, directed=False)
    if count > 1:
        groups = [sorted(np.flatnonzero(labels == c).tolist()) for c in np.unique(labels)]
        shown = " | ".join("{" + ", ".join(map(str, g)) + "}" for g in groups)
        where = (
            "adjacency" if cfg.adjacency is not None else "k" if cfg.k is not None else "topology"
        )
        raise ScenarioError(
            f"{field}.{where}",
            f"the graph is not connected: agents {shown} never exchange information, so "
            "the formation cannot reach consensus (Sec. 2.1); add edges joining the groups",
        )


def _check_adjacency_size(field: str, adj: list[list[float]], n: int) -> None:
    rows = len(adj)
    widths = sorted({len(row) for row in adj})
    if rows != n or widths != [n]:
        size = f"{rows} x {widths[0]}" if len(widths) == 1 else f"{rows} rows of lengths {widths}"
        extra = max([rows, *widths])
        ghost = f": indices {n}..{extra - 1} name agents that don't exist" if extra > n else ""
        raise ScenarioError(
            f"{field}.adjacency",
            f"is {size} but the scenario has {n} agents (0..{n - 1}){ghost}; give an "
            f"{n} x {n} matrix, one row and column per agent",
        )


def _check_supported(field: str, name: str, topology: Any) -> None:
    """What the controllers of today need of a graph: fixed for the run (a directed one
    must reach every agent from a root: scenario/checks_transport.py)."""
    if topology.time_varying:
        raise ScenarioError(
            f"{field}.topology",
            f"the '{name}' topology changes with time, but a run keeps the graph of the "
            "start positions; choose a topology with time_varying = False",
        )


def check_timing(scn: Scenario) -> None:
    dt = scn.output.sample_dt
    if scn.duration < dt:
        raise ScenarioError(
            "duration",
            f"{scn.duration:g} s is shorter than output.sample_dt = {dt:g} s, so nothing "
            "would be logged; make duration >= sample_dt",
        )
