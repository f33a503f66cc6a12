"""What faults cost on the compiled fast path (issue 11): the same runs with and without.

    .venv/bin/python benchmarks/faults.py [--quick]

* **Example 1** (60 s, LSODA at the scenario's rtol 1e-6) without faults and with
  ``faults.message_delay = 0.05`` (a delay differential equation, method of steps);
* **Example 2 with smooth references** (``example2-smooth``, 50 s) without faults and
  with ``faults.sensing.position_noise = 0.01`` (1 cm of seeded smooth noise);
* **swarm**, 1000 agents, 2 s of 1 kHz sampled control, without faults and with sensing
  noise (1 cm, 1 cm/s), 20 % message drops and a 3 m/s wind with its drag, as
  agent-steps per second (one step: one control period of one agent).

Each number is the median of three whole ``simulate()`` calls in this process, after a
warm-up run of each configuration that compiles (or loads) its kernels. Prints a table,
the ratios against their targets (at most 2x the fault-free time for the first two, at
least 50 % of the fault-free throughput for the swarm), on the wall clock and on the
process's CPU time (``time.process_time``: what a machine shared with other work does
not inflate), and one JSON line. ``--quick``
runs shorter durations (Example 1 10 s, Example 2 10 s, the swarm 0.5 s).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

REPEATS = 3
SWARM_AGENTS = 1000
SWARM_FAULTS = {
    "faults.sensing.position_noise": 0.01,
    "faults.sensing.velocity_noise": 0.01,
    "faults.drop_probability": 0.2,
    "faults.wind.velocity": [3.0, 0.0, 0.0],
}
TARGETS = {
    "example1_delay_ratio": 2.0,
    "example2_noise_ratio": 2.0,
    "swarm_faults_throughput_fraction": 0.5,
}


def _scenario(name: str, overrides: dict, agents: int | None = None):
    from quadmanip.scenario import load_scenario

    return load_scenario(name, overrides=overrides, agents=agents)


def _run(name: str, overrides: dict, agents: int | None = None):
    from quadmanip.scenario.build import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper preset's inertia, said once is enough
        scenario = _scenario(name, overrides, agents)
        start, cpu = time.perf_counter(), time.process_time()
        result = simulate(scenario)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return wall, cpu, result


def timed(name: str, overrides: dict, agents: int | None = None) -> dict:
    """Warm-up (short), then the median of REPEATS whole runs."""
    _run(name, {**overrides, "duration": 0.2}, agents)  # compiles or loads the kernels
    walls, cpus, result = [], [], None
    for _ in range(REPEATS):
        wall, cpu, result = _run(name, overrides, agents)
        walls.append(wall)
        cpus.append(cpu)
    assert result is not None
    return {
        "wall_s": statistics.median(walls),
        "cpu_s": statistics.median(cpus),
        "walls": walls,
        "status": result.status,
        "backend": result.extra.get("backend"),
        "steps": result.steps,
        "rhs": result.rhs_evaluations,
        "n": result.n_agents,
    }


def ratios(rows: dict[str, dict], time_key: str, rate_key: str) -> dict[str, float]:
    """The three targets' measured values on one clock (wall or CPU)."""
    return {
        "example1_delay_ratio": rows["example1_delay"][time_key] / rows["example1"][time_key],
        "example2_noise_ratio": rows["example2_noise"][time_key] / rows["example2"][time_key],
        "swarm_faults_throughput_fraction": (
            rows["swarm_faults"][rate_key] / rows["swarm"][rate_key]
        ),
    }


def verdicts(measured: dict[str, float]) -> dict[str, bool]:
    return {
        key: value <= TARGETS[key] if key.endswith("ratio") else value >= TARGETS[key]
        for key, value in measured.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    d1, d2, ds = (10.0, 10.0, 0.5) if args.quick else (60.0, 50.0, 2.0)
    load0 = os.getloadavg()[0]
    rows: dict[str, dict] = {}
    rows["example1"] = timed("example1", {"duration": d1})
    rows["example1_delay"] = timed("example1", {"duration": d1, "faults.message_delay": 0.05})
    rows["example2"] = timed("example2-smooth", {"duration": d2})
    rows["example2_noise"] = timed(
        "example2-smooth", {"duration": d2, "faults.sensing.position_noise": 0.01}
    )
    rows["swarm"] = timed("swarm", {"duration": ds}, agents=SWARM_AGENTS)
    rows["swarm_faults"] = timed("swarm", {"duration": ds, **SWARM_FAULTS}, agents=SWARM_AGENTS)
    for key in ("swarm", "swarm_faults"):
        r = rows[key]
        r["agent_steps_per_s"] = r["n"] * r["steps"] / r["wall_s"]
        r["agent_steps_per_cpu_s"] = r["n"] * r["steps"] / r["cpu_s"]
    load1 = os.getloadavg()[0]

    print(f"machine: {os.cpu_count()} CPUs, load average at start {load0:.2f}, at end {load1:.2f}")
    print(
        f"{'run':<18} {'backend':<8} {'status':<10} {'steps':>7} {'rhs':>8} "
        f"{'median s':>9} {'CPU s':>8}  runs (s)"
    )
    for key, r in rows.items():
        runs = ", ".join(f"{w:.2f}" for w in r["walls"])
        print(
            f"{key:<18} {r['backend']:<8} {r['status']:<10} {r['steps']:>7} {r['rhs']:>8} "
            f"{r['wall_s']:>9.3f} {r['cpu_s']:>8.3f}  {runs}"
        )
    for key in ("swarm", "swarm_faults"):
        print(
            f"{key:<18} {rows[key]['agent_steps_per_s']:,.0f} agent-steps/s, "
            f"{rows[key]['agent_steps_per_cpu_s']:,.0f} per CPU s ({SWARM_AGENTS} agents, {ds:g} s)"
        )
    measured = ratios(rows, "wall_s", "agent_steps_per_s")
    measured_cpu = ratios(rows, "cpu_s", "agent_steps_per_cpu_s")
    met = verdicts(measured)
    met_cpu = verdicts(measured_cpu)
    print()
    for clock, values, verdict in (("wall", measured, met), ("CPU", measured_cpu, met_cpu)):
        for key, value in values.items():
            bound = "<=" if key.endswith("ratio") else ">="
            print(
                f"target {key:<34} {bound} {TARGETS[key]:<4g} {clock:>4} measured {value:8.3f}  "
                f"{'met' if verdict[key] else 'NOT met'}"
            )
    print(
        json.dumps(
            {
                "measured": measured,
                "met": met,
                "measured_cpu": measured_cpu,
                "met_cpu": met_cpu,
                "quick": args.quick,
                "load_average": [load0, load1],
                "runs": {
                    k: {kk: v for kk, v in r.items() if kk != "walls"} for k, r in rows.items()
                },
            }
        )
    )


if __name__ == "__main__":
    main()
