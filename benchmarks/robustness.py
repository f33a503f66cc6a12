"""Robustness study (issue 6): Examples 1 and 2 under every fault at a few strengths.

    .venv/bin/python benchmarks/robustness.py [--quick] [--workers 2] [--json FILE]
                                              [--only SUBSTRING ...]

Runs Example 1 (60 s) and Example 2 with smooth references (``example2-smooth``, 50 s;
the paper's step references ask for ±600 N rotor thrusts and > 100 N·m joint torques,
errata 19 and 21, so actuator limits make no sense for them) under each fault of
``[faults]`` and prints one table per example: formation reached (and when), the final
formation error, the closest approach against r, collisions, and the fraction of rotor
(and joint) samples at a limit.

* Every run uses the BDF integrator (``solver.method = "BDF"``): on these stiff loops it
  needs 4× fewer right-hand sides than the examples' LSODA, and restarts better at the
  discontinuities that edge losses, failures, gusts and dropped messages put in the loop
  (the nominal rows agree with LSODA: Example 1 forms at 41.56 s either way).
* "drift" is how far the centroid of the agents still flying moved over the run.
* Noise knots are 10 Hz apart and continuous runs send messages at 10 Hz (the defaults
  are 50 Hz): both are smooth/piecewise signals the stiff solver must resolve, and 10 Hz
  keeps a 60 s run within minutes.
* "Formation" is judged on the agents still flying (a failed agent is left out) over the
  original ring's edges between them, with 5 cm tolerance for Example 1 and 15 cm for
  Example 2, whose square settles ~0.105 m too large even without faults (errata 20:
  R = 1.5 m > √2 m, the side of the square).
* ``--quick`` shortens every run to 12 s (a smoke test of the table, not the study).

Runs go to a process pool (``--workers``, default 2); the study takes a few tens of
minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

EXAMPLES = {
    "Example 1": {"scenario": "example1", "tolerance": 0.05},
    "Example 2 (smooth)": {"scenario": "example2-smooth", "tolerance": 0.15},
}
COMMON = {"solver.method": "BDF"}


def _cases() -> list[tuple[str, str, str, dict[str, Any]]]:
    """(example, fault, strength, overrides) for every run of the study."""
    out: list[tuple[str, str, str, dict[str, Any]]] = []
    for ex in EXAMPLES:
        one = ex == "Example 1"
        R = 8.0 if one else 1.5

        def add(fault: str, strength: str, overrides: dict[str, Any], ex: str = ex) -> None:
            out.append((ex, fault, strength, overrides))

        add("none", "-", {})
        add("edge loss", "(0,1) at 5 s", {"faults.edge_loss": [{"edge": [0, 1], "time": 5.0}]})
        add(
            "edge loss",
            "(0,1),(2,3) at 5 s",
            {"faults.edge_loss": [{"edge": [0, 1], "time": 5.0}, {"edge": [2, 3], "time": 5.0}]},
        )
        for tau in (0.1, 0.3, 1.0):
            add("message delay", f"{tau:g} s", {"faults.message_delay": tau})
        for p in (0.2, 0.5, 0.8):
            add(
                "message drop",
                f"p = {p:g}",
                {"faults.drop_probability": p, "faults.message_rate": 10.0},
            )
        for mode in ("hover", "fall"):
            add(
                "agent failure",
                f"0 {mode}s at 10 s",
                {"faults.agent_failure": [{"agent": 0, "time": 10.0, "mode": mode}]},
            )
        for sp, sv, sa in ((0.05, 0.02, 0.005), (0.2, 0.1, 0.02), (0.5, 0.25, 0.05)):
            add(
                "sensing noise",
                f"σp {sp:g} m, σv {sv:g}, σφ {sa:g}",
                {
                    "faults.sensing.position_noise": sp,
                    "faults.sensing.velocity_noise": sv,
                    "faults.sensing.attitude_noise": sa,
                    "faults.sensing.noise_rate": 10.0,
                },
            )
        for frac in (0.75, 0.5, 0.3):
            rng = round(frac * R, 3)
            add("sensing range", f"{rng:g} m (R = {R:g})", {"faults.sensing.range": rng})
        for w in (2.0, 5.0, 10.0):
            add("wind", f"{w:g} m/s constant", {"faults.wind.velocity": [w, 0.0, 0.0]})
        add(
            "wind",
            "gust 10 m/s, 2 s at 20 s",
            {"faults.wind.gusts": [{"time": 20.0, "duration": 2.0, "velocity": [0.0, 10.0, 0.0]}]},
        )
        for sigma in (1.0, 3.0):
            add(
                "wind",
                f"turbulence σ {sigma:g} m/s",
                {
                    "faults.wind.turbulence.intensity": sigma,
                    "faults.wind.turbulence.correlation_length": 10.0 if one else 2.0,
                },
            )
        if one:
            add(
                "actuators",
                "F ∈ [0, 20] N",
                {"faults.actuators.thrust_min": 0.0, "faults.actuators.thrust_max": 20.0},
            )
            add(
                "actuators",
                "F ∈ [0, 10] N",
                {"faults.actuators.thrust_min": 0.0, "faults.actuators.thrust_max": 10.0},
            )
            add("actuators", "joints ±1 N·m", {"faults.actuators.joint_torque_limit": 1.0})
        else:
            add(
                "actuators",
                "F ∈ [0, 8] N",
                {"faults.actuators.thrust_min": 0.0, "faults.actuators.thrust_max": 8.0},
            )
            add(
                "actuators",
                "F ∈ [0, 6] N",
                {"faults.actuators.thrust_min": 0.0, "faults.actuators.thrust_max": 6.0},
            )
            add("actuators", "joints ±2 N·m", {"faults.actuators.joint_torque_limit": 2.0})
            add("actuators", "joints ±0.5 N·m", {"faults.actuators.joint_torque_limit": 0.5})
    return out


def run_case(case: tuple[str, str, str, dict[str, Any]], duration: float | None) -> dict:
    """One run: the table's numbers (in a worker process)."""
    import numpy as np

    from quadmanip.analysis.faults import _surviving_formation
    from quadmanip.analysis.metrics import settling_time, summarize
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate

    ex, fault, strength, overrides = case
    spec = EXAMPLES[ex]
    over = {**COMMON, **overrides}
    if duration is not None:
        over["duration"] = duration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario(spec["scenario"], overrides=over)
        start = time.perf_counter()
        result = simulate(scenario)
    wall = time.perf_counter() - start
    s = summarize(result)
    failed = {
        f["agent"]
        for f in s["faults"].get("active", [])
        if f["type"] == "agent_failure" and f.get("applied")
    }
    err, _ = _surviving_formation(result, failed)
    reached = settling_time(result.time, err, spec["tolerance"])
    flying = [i for i in range(result.n_agents) if i not in failed]
    centroid = np.asarray(result.positions)[:, flying].mean(axis=1)
    drift = float(np.linalg.norm(centroid[-1] - centroid[0]))
    return {
        "example": ex,
        "fault": fault,
        "strength": strength,
        "overrides": overrides,
        "status": s["status"],
        "sim_time": s["sim_time"],
        "wall_time": wall,
        "formation_time": reached,
        "formation_tolerance": spec["tolerance"],
        "formation_error_final": float(err[-1]) if np.isfinite(err[-1]) else None,
        "min_pair_distance": s["min_pair_distance"],
        "safe_distance": s["safe_distance"],
        "collisions": s["collisions"],
        "saturated_fraction": s["saturated_fraction"],
        "joint_saturated_fraction": s["joint_saturated_fraction"],
        "max_tilt_deg": s["max_tilt_deg"],
        "centroid_drift": drift,
        "joint_error_final": s["joint_error_final"],
        "events": [f"{e['kind']} at {e['time']:.2f} s" for e in s["events"]],
        "fault_summary": s["faults"],
    }


def _fmt(v: float | None, spec: str = ".3g") -> str:
    return "-" if v is None else format(v, spec)


def table(rows: list[dict]) -> str:
    lines = []
    for ex in EXAMPLES:
        sub = [r for r in rows if r["example"] == ex]
        if not sub:
            continue
        tol = sub[0]["formation_tolerance"]
        lines += [
            f"### {ex} (formation tolerance {tol:g} m)",
            "",
            "| fault | strength | status | formation | e_final (m) | min d (m) vs r "
            "| collisions | rotor sat. | joint sat. | α err (rad) | drift (m) | wall (s) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sub:
            ft = r["formation_time"]
            formed = f"yes, {ft:.1f} s" if ft is not None else "no"
            d, rr = r["min_pair_distance"], r["safe_distance"]
            dist = "-" if d is None else f"{d:.2f} vs {rr:g}" + (" ✗" if d <= rr else "")
            status = (
                r["status"]
                if r["status"] == "completed"
                else (f"**{r['status']}** at {r['sim_time']:.2f} s")
            )
            lines.append(
                f"| {r['fault']} | {r['strength']} | {status} | {formed} | "
                f"{_fmt(r['formation_error_final'])} | {dist} | {r['collisions']} | "
                f"{_fmt(r['saturated_fraction'], '.1%')} | "
                f"{_fmt(r['joint_saturated_fraction'], '.1%')} | "
                f"{_fmt(r['joint_error_final'], '.2g')} | "
                f"{_fmt(r['centroid_drift'], '.3g')} | {r['wall_time']:.0f} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="12 s runs (smoke test)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="also write every run's numbers to this file")
    parser.add_argument(
        "--only",
        nargs="*",
        default=None,
        help="run only cases whose example/fault/strength contains one of these",
    )
    args = parser.parse_args(argv)
    cases = _cases()
    if args.only:
        cases = [c for c in cases if any(o in f"{c[0]} {c[1]} {c[2]}" for o in args.only)]
    duration = 12.0 if args.quick else None
    order = {id(c): k for k, c in enumerate(cases)}
    rows: list[tuple[int, dict]] = []
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(run_case, c, duration): c for c in cases}
        for fut in as_completed(futures):
            c = futures[fut]
            row = fut.result()
            rows.append((order[id(c)], row))
            print(
                f"[{len(rows):2d}/{len(cases)}] {row['example']}: {row['fault']} "
                f"{row['strength']}: {row['status']} in {row['wall_time']:.0f} s",
                file=sys.stderr,
                flush=True,
            )
    ordered = [r for _, r in sorted(rows, key=lambda kr: kr[0])]
    print(table(ordered))
    print(
        f"{len(ordered)} runs in {time.perf_counter() - start:.0f} s wall "
        f"with {args.workers} workers"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(ordered, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
