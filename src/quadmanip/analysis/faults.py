"""The summary's ``faults`` entry: every active fault, what it did, and the outcome.

Built from a Result alone (its scenario, its logged series and ``extra["faults"]``, the
record the simulator keeps of what the faults did), whichever path computed it.
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

import numpy as np

from quadmanip.analysis.metrics import FORMATION_TOLERANCE, settling_time
from quadmanip.io.derived import plain_float

_EPS = 1e-9


def _surviving_formation(result: Any, failed: set[int]) -> tuple[np.ndarray, list]:
    """Formation error over the original position-graph edges between agents still flying."""
    adj = np.asarray(result.position_adjacency, dtype=float)
    n = adj.shape[0]
    edges = [
        (i, j)
        for i, j in combinations(range(n), 2)
        if (adj[i, j] > 0 or adj[j, i] > 0) and i not in failed and j not in failed
    ]
    p = np.asarray(result.positions, dtype=float)
    off = np.asarray(result.offsets, dtype=float)
    if not edges or p.shape[0] == 0:
        return np.full(p.shape[0], np.nan), edges
    i, j = np.array(edges).T
    err = np.linalg.norm((p[:, i] - p[:, j]) - (off[i] - off[j]), axis=-1)
    return err.max(axis=1), edges


def fault_summary(result: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The summary's ``faults`` entry: every active fault, what it did, and the outcome."""
    scenario = result.scenario
    cfg = getattr(scenario, "faults", None)
    if cfg is None or not cfg.any_active:
        return {"active": []}
    extra = result.extra.get("faults", {}) if isinstance(result.extra, dict) else {}
    events = extra.get("events", [])
    n = result.n_agents
    time = np.asarray(result.time, dtype=float)
    t_end = float(time[-1]) if time.size else 0.0
    positions = np.asarray(result.positions, dtype=float)
    active: list[dict[str, Any]] = []

    def happened(prefix: str) -> list[dict[str, Any]]:
        return [e for e in events if e["fault"] == prefix]

    for k, loss in enumerate(cfg.edge_loss):
        hits = happened(f"edge_loss.{k}")
        active.append(
            {
                "type": "edge_loss",
                "edge": list(loss.edge),
                "time": loss.time,
                "graphs": loss.graphs,
                "applied": bool(hits),
                "what": "; ".join(h["what"] for h in hits)
                or f"not reached (run ended at {t_end:g} s)",
            }
        )
    if cfg.message_delay > 0.0:
        active.append(
            {
                "type": "message_delay",
                "delay": cfg.message_delay,
                "what": f"neighbours' p, ṗ and s_α arrive {cfg.message_delay:g} s late",
            }
        )
    if cfg.drop_probability > 0.0:
        entry: dict[str, Any] = {"type": "message_drop", "probability": cfg.drop_probability}
        entry.update(extra.get("messages", {}))
        active.append(entry)
    failed: set[int] = set()
    for k, failure in enumerate(cfg.agent_failure):
        hits = happened(f"agent_failure.{k}")
        entry = {
            "type": "agent_failure",
            "agent": failure.agent,
            "time": failure.time,
            "mode": failure.mode,
            "applied": bool(hits),
        }
        if hits and time.size:
            failed.add(failure.agent)
            i = failure.agent
            after = time >= failure.time - _EPS
            if n > 1 and after.any():
                others = [j for j in range(n) if j != i]
                d = np.linalg.norm(positions[after][:, others] - positions[after][:, [i]], axis=-1)
                entry["min_distance_to_others"] = plain_float(d.min())
                entry["closest_agent"] = int(others[int(np.argmin(d.min(axis=0)))])
            start = np.asarray(
                extra.get("failed", {}).get(str(i), {}).get("position", positions[after][0, i])
            )
            entry["position_at_failure"] = [float(v) for v in start]
            entry["final_position"] = [float(v) for v in positions[-1, i]]
            entry["displacement_since_failure"] = plain_float(
                np.linalg.norm(positions[-1, i] - start)
            )
        entry["what"] = hits[0]["what"] if hits else f"not reached (run ended at {t_end:g} s)"
        active.append(entry)
    s = cfg.sensing
    if cfg.noise_active:
        active.append(
            {
                "type": "sensing_noise",
                "position_sigma": s.position_noise,
                "velocity_sigma": s.velocity_noise,
                "attitude_sigma": s.attitude_noise,
                "rate_hz": s.noise_rate,
                "seed": extra.get("seed"),
            }
        )
    if s.range is not None:
        active.append(
            {
                "type": "sensing_range",
                "range": s.range,
                "detection_radius": plain_float(result.detection_radius),
                "what": (
                    "avoidance senses agents within "
                    f"{min(s.range, float(result.detection_radius)):g} m"
                ),
            }
        )
    if cfg.wind.active:
        w = cfg.wind
        entry = {
            "type": "wind",
            "velocity": list(w.velocity),
            "gusts": [g.model_dump() for g in w.gusts],
            "turbulence": w.turbulence.model_dump(),
            "drag": w.drag.model_dump(),
            "centroid_drift": summary.get("formation_centroid_drift"),
        }
        entry.update(extra.get("wind", {}))
        active.append(entry)
    if cfg.disturbance.kind != "wind":  # a registered disturbance of a plugin's
        d = cfg.disturbance
        entry = {
            "type": "disturbance",
            "kind": d.kind,
            "options": dict(d.options),
            "drag": cfg.wind.drag.model_dump(),
            "centroid_drift": summary.get("formation_centroid_drift"),
        }
        entry.update(extra.get("disturbance", {}))
        active.append(entry)
    if cfg.actuators.active:
        a = cfg.actuators
        active.append(
            {
                "type": "actuator_limits",
                "thrust_min": a.thrust_min,
                "thrust_max": a.thrust_max,
                "joint_torque_limit": a.joint_torque_limit,
                "rotor_saturated_fraction": summary.get("saturated_fraction"),
                "joint_saturated_fraction": summary.get("joint_saturated_fraction"),
            }
        )

    err, edges = _surviving_formation(result, failed)
    ftime = settling_time(time, err, FORMATION_TOLERANCE) if time.size else None
    min_d = summary.get("min_pair_distance")
    r = summary.get("safe_distance")
    outcome = {
        "status": summary.get("status"),
        "collisions": summary.get("collisions"),
        "formation_agents": [i for i in range(n) if i not in failed],
        "formation_edges": [list(e) for e in edges],
        "formation_reached": ftime is not None,
        "formation_time": ftime,
        "formation_error_final": plain_float(err[-1]) if err.size else None,
        "formation_tolerance": FORMATION_TOLERANCE,
        "min_pair_distance": min_d,
        "safe_distance": r,
        "min_distance_margin": (min_d - r) if min_d is not None and r is not None else None,
    }
    return {"active": active, "outcome": outcome}
