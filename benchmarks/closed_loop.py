"""Closed-loop speed and scale (issue 4): the swarm, Example 1, and the anchors.

    .venv/bin/python benchmarks/closed_loop.py [--quick] [--sizes 4 100 1000 10000]

* **swarm**: agent-steps per second (one step = one 1 ms control period of one agent:
  the controller, the allocation and the plant's RK4 at 1 ms, the scenario's
  integrator) at n = 4, 100, 1000, 10,000, each size in its own process so the peak
  memory (ru_maxrss) is that size's; the best of three runs of the stepping loop (wall,
  with the median beside it) and its CPU time, which another load on the machine does
  not inflate. From n = 256 on, the batch kernels split over threads (issue 16,
  sim/fast/threads.py): those sizes also run serially (``set_threads(1)``), alternating
  with the default in the same process, and the ratio of the medians is printed.
* **memory**: ``quadmanip run swarm --agents 1000`` (60 s simulated, summary and
  trajectories.nc written) in a subprocess: its peak resident memory.
* **Example 1** (4 paper robots, 60 s, stiff): the scenario's own tolerances (LSODA,
  rtol 1e-6) end to end, against a tight run (rtol 1e-11): the time, and the final-state
  error max |x − x_tight|; in-process after the one-time compilation, and in a fresh
  process (import, build and run).
* **anchors**, in the same run: MuJoCo's ``mj_step`` with RK4 at 1 ms on the same
  multibody (one agent, the plant only), and the plain scipy baseline of Example 1
  (``benchmarks/_baseline_scipy.py``) at the same tolerances, as the ratio.

Prints a table, then one JSON line. ``--quick`` skips the 60 s memory run and the
baseline (minutes on a 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests" / "crosscheck"))

SIZES = (4, 100, 1000, 10000)
#: Simulated seconds per size: enough periods for a stable rate, a few seconds of wall.
DURATION = {4: 2.0, 100: 1.0, 1000: 1.0, 10000: 0.2}
REPEATS = 3
TARGETS = {
    "example1_end_to_end_s": 2.0,
    "example1_speedup_vs_scipy": 20.0,
    "agent_steps_per_s_n1000": 200_000,
    "cost_ratio_n10000_over_n100": 1.5,
    "memory_1000_agents_60s_gb": 2.0,
}


# ---------------------------------------------------------------- one swarm size
def swarm_size(n: int, duration: float) -> dict:
    """Run in a subprocess: the swarm at n agents, timing the stepping loop only."""
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate
    from quadmanip.sim.fast import threads

    warnings.simplefilter("ignore")
    scenario = load_scenario("swarm", agents=n, overrides={"duration": duration})
    simulate(scenario.model_copy(update={"duration": 0.005}))  # libraries loaded, caches warm
    modes = {"threads": None, **({"serial": 1} if n >= threads.PARALLEL_MIN_WORK else {})}
    by_mode: dict[str, list] = {mode: [] for mode in modes}
    for _ in range(REPEATS):  # best of REPEATS: a shared machine's other load only slows
        for mode, count in modes.items():  # alternating: the same load for both
            threads.set_threads(count)
            wall0, cpu0 = time.perf_counter(), time.process_time()
            result = simulate(scenario)
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
            build = float(result.extra.get("build_time", 0.0))
            by_mode[mode].append((wall - build, cpu, build, wall))
    threads.set_threads()
    runs = by_mode["threads"]
    loop_wall, cpu, build, wall = min(runs)
    steps = int(result.steps)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    medians = {m: sorted(r[0] for r in rs)[len(rs) // 2] for m, rs in by_mode.items()}
    serial = {}
    if "serial" in by_mode:
        cpu_serial = sorted(r[1] - r[2] for r in by_mode["serial"])[REPEATS // 2]
        serial = {
            "serial_agent_steps_per_s_median": n * steps / medians["serial"],
            "serial_agent_steps_per_cpu_s": n * steps / max(cpu_serial, 1e-9),
            "threads_over_serial_median": medians["serial"] / medians["threads"],
            "threads": threads.thread_count(),
        }
    return {
        **serial,
        "n": n,
        "steps": steps,
        "status": result.status,
        "backend": result.extra["backend"],
        "wall_s": wall,
        "loop_wall_s": loop_wall,
        "cpu_s": cpu,
        "build_s": build,
        "agent_steps_per_s": n * steps / loop_wall,
        "agent_steps_per_s_median": n * steps / sorted(r[0] for r in runs)[len(runs) // 2],
        "agent_steps_per_cpu_s": n * steps / max(cpu - build, 1e-9),
        "us_per_agent_step": loop_wall / (n * steps) * 1e6,
        "peak_rss_mb": peak_kb / 1024.0,
    }


def _subprocess(args: list[str], timeout: float) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )
    if out.returncode != 0:
        raise RuntimeError(f"{args}: {out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- memory, 1000 × 60 s
def memory_run(n: int, tmp: Path) -> dict:
    """``quadmanip run swarm --agents n`` in a subprocess; its peak RSS and summary."""
    out_dir = tmp / f"swarm{n}"
    code = (
        "import resource, sys\n"
        "from quadmanip.cli import main\n"
        f"rc = main(['run', 'swarm', '--agents', '{n}', '--out', {str(out_dir)!r}, "
        "'--overwrite', '--quiet'])\n"
        "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
        "sys.exit(rc)\n"
    )
    start = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=3600
    )
    wall = time.perf_counter() - start
    if res.returncode != 0:
        raise RuntimeError(f"memory run failed: {res.stderr.strip()[-2000:]}")
    peak_kb = int(res.stdout.split("PEAK_KB")[1].split()[0])
    summary = json.loads((out_dir / "summary.json").read_text())
    return {
        "n": n,
        "wall_s": wall,
        "peak_rss_mb": peak_kb / 1024.0,
        "agent_steps_per_s_end_to_end": n * 60_000 / wall,
        "status": summary["status"],
        "collisions": summary["collisions"],
        "min_pair_distance": summary["min_pair_distance"],
        "rotor_thrust_min": summary["rotor_thrust_min"],
        "rotor_thrust_max": summary["rotor_thrust_max"],
        "formation_error_final": summary["formation_error_final"],
        "nc_mb": (out_dir / "trajectories.nc").stat().st_size / 2**20,
    }


# ---------------------------------------------------------------- Example 1
def _final_state(result) -> np.ndarray:
    return np.concatenate([np.asarray(result.q[-1]), np.asarray(result.qd[-1])], axis=1)


def example1(baseline: bool) -> dict:
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate

    warnings.simplefilter("ignore")
    scenario = load_scenario("example1")
    simulate(scenario.model_copy(update={"duration": 0.1}))  # one-time build, warm caches
    tight = load_scenario("example1", overrides={"solver.rtol": 1e-11, "solver.atol": 1e-13})
    t0 = time.perf_counter()
    ref = simulate(tight)
    tight_wall = time.perf_counter() - t0
    x_ref = _final_state(ref)

    rows = []
    for rtol, atol in [(1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10)]:
        sc = load_scenario("example1", overrides={"solver.rtol": rtol, "solver.atol": atol})
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            res = simulate(sc)
            walls.append(time.perf_counter() - t0)
        err = float(np.abs(_final_state(res) - x_ref).max())
        rows.append(
            {
                "rtol": rtol,
                "atol": atol,
                "wall_s": min(walls),
                "error": err,
                "steps": res.steps,
                "rhs": res.rhs_evaluations,
                "jacobians": res.extra.get("jacobian_evaluations"),
                "status": res.status,
                "backend": res.extra["backend"],
            }
        )
    chosen = next((r for r in rows if r["error"] <= 1e-6), rows[-1])

    # a fresh process: import, load, build (libraries from the disk cache) and run
    code = (
        "import time; t = time.perf_counter()\n"
        "import warnings; warnings.simplefilter('ignore')\n"
        "from quadmanip.scenario import load_scenario\n"
        "from quadmanip.scenario.build import simulate\n"
        f"r = simulate(load_scenario('example1', overrides={{'solver.rtol': {chosen['rtol']}, "
        f"'solver.atol': {chosen['atol']}}}))\n"
        "print(time.perf_counter() - t)\n"
    )
    fresh = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    fresh_wall = float(fresh.stdout.strip().splitlines()[-1])

    out = {
        "tight_wall_s": tight_wall,
        "runs": rows,
        "chosen": chosen,
        "fresh_process_s": fresh_wall,
    }
    if baseline:
        import _baseline_scipy

        base = _baseline_scipy.run(scenario, "LSODA", chosen["rtol"], chosen["atol"])
        out["baseline"] = {
            "wall_s": base["wall"],
            "nfev": base["nfev"],
            "status": base["status"],
            "error": float(np.abs(base["final"][:, :16] - x_ref).max()),
            "method": "LSODA",
            "rtol": chosen["rtol"],
            "atol": chosen["atol"],
        }
        out["speedup_vs_scipy"] = base["wall"] / chosen["wall_s"]
    return out


# ---------------------------------------------------------------- MuJoCo anchor
def mujoco_anchor(steps: int = 20000) -> dict:
    import mujoco
    from builders import mjcf

    from quadmanip.model import presets

    xml, overwrite = mjcf(presets.physical_spec())
    model = mujoco.MjModel.from_xml_string(xml)
    for body_id, moments in overwrite.items():
        model.body_inertia[body_id] = moments
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = 1e-3
    data = mujoco.MjData(model)
    data.qpos[2] = 5.0
    mujoco.mj_forward(model, data)
    data.qfrc_applied[:] = data.qfrc_bias  # hold it up: a constant generalised force
    for _ in range(100):
        mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    loop = (time.perf_counter() - t0) / steps
    out = {
        "mj_step_python_loop_us": loop * 1e6,
        "mj_step_agent_steps_per_s": 1.0 / loop,
        "mujoco_version": mujoco.__version__,
    }
    try:
        from mujoco import rollout

        state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        rollout.rollout(model, data, state[None], nstep=100)
        t0 = time.perf_counter()
        rollout.rollout(model, data, state[None], nstep=steps)
        per = (time.perf_counter() - t0) / steps
        out["rollout_us"] = per * 1e6
        out["rollout_agent_steps_per_s"] = 1.0 / per
    except Exception as exc:  # pragma: no cover - older MuJoCo
        out["rollout_error"] = str(exc)
    return out


def kernel_costs(n: int = 1000) -> dict:
    """The compiled per-agent kernels alone (no Python per period): µs per agent."""
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import build_fast_team
    from quadmanip.sim.fast import threads

    warnings.simplefilter("ignore")
    threads.set_threads(1)  # CPU time of one core (threads would add up theirs)
    team, x0, _, _ = build_fast_team(load_scenario("swarm", agents=n))
    par = team.sampled_parameters(0.05, True)
    pairs = team.pairs(np.ascontiguousarray(x0[:, 0:3]))
    z = np.zeros((n, 3))
    sig = team.control(0.0, x0, z, par, pairs)
    reps = 50
    t0 = time.process_time()
    for _ in range(reps):
        team.plant_step(x0, sig.actuation, 1e-3, 1)
    rk4 = (time.process_time() - t0) / reps / n
    q, qd = np.ascontiguousarray(x0[:, :8]), np.ascontiguousarray(x0[:, 8:])
    w = np.zeros((n, 5))
    ref = team.reference(0.0)[2]
    t0 = time.process_time()
    for _ in range(reps):
        team._control(n, q, qd, w, z, ref, par)
    ctl = (time.process_time() - t0) / reps / n
    threads.set_threads()
    return {
        "plant_rk4_us": rk4 * 1e6,
        "control_us": ctl * 1e6,
        "kernel_agent_steps_per_s": 1.0 / (rk4 + ctl),
    }


# ---------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="skip the 60 s memory run and the scipy baseline"
    )
    parser.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    parser.add_argument("--_size", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args._size is not None:  # the per-size subprocess
        print(json.dumps(swarm_size(args._size, DURATION.get(args._size, 0.5))))
        return

    import tempfile

    report: dict = {"machine": {"cpus": os.cpu_count(), "load_avg_start": os.getloadavg()}}
    sizes = []
    for n in args.sizes:
        sizes.append(_subprocess(["--_size", str(n)], timeout=3600))
    report["swarm"] = sizes
    report["kernels"] = kernel_costs()
    report["mujoco"] = mujoco_anchor()
    report["example1"] = example1(baseline=not args.quick)
    if not args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            report["memory"] = memory_run(1000, Path(tmp))
    report["machine"]["load_avg_end"] = os.getloadavg()

    by_n = {s["n"]: s for s in sizes}
    checks = {}
    e1 = report["example1"]
    checks["example1_end_to_end_s"] = e1["chosen"]["wall_s"]
    if "speedup_vs_scipy" in e1:
        checks["example1_speedup_vs_scipy"] = e1["speedup_vs_scipy"]
    if 1000 in by_n:
        checks["agent_steps_per_s_n1000"] = by_n[1000]["agent_steps_per_s"]
    if 100 in by_n and 10000 in by_n:
        checks["cost_ratio_n10000_over_n100"] = (
            by_n[10000]["us_per_agent_step"] / by_n[100]["us_per_agent_step"]
        )
    if "memory" in report:
        checks["memory_1000_agents_60s_gb"] = report["memory"]["peak_rss_mb"] / 1024.0
    report["targets"] = TARGETS
    report["measured"] = checks
    report["met"] = {
        k: (
            v <= TARGETS[k]
            if k
            in ("example1_end_to_end_s", "cost_ratio_n10000_over_n100", "memory_1000_agents_60s_gb")
            else v >= TARGETS[k]
        )
        for k, v in checks.items()
    }

    print(
        f"machine: {report['machine']['cpus']} CPUs, load average at start "
        f"{report['machine']['load_avg_start'][0]:.2f}, at end "
        f"{report['machine']['load_avg_end'][0]:.2f}"
    )
    print()
    print("swarm (physical robots, 1 kHz sampled control, plant RK4 at 1 ms)")
    print(
        f"{'agents':>7} {'steps':>6} {'agent-steps/s':>14} {'(median)':>10} "
        f"{'per CPU s':>12} {'us/agent-step':>14} {'peak RSS MB':>12}"
    )
    for s in sizes:
        print(
            f"{s['n']:>7} {s['steps']:>6} {s['agent_steps_per_s']:>14,.0f} "
            f"{s['agent_steps_per_s_median']:>10,.0f} "
            f"{s['agent_steps_per_cpu_s']:>12,.0f} {s['us_per_agent_step']:>14.2f} "
            f"{s['peak_rss_mb']:>12.0f}"
        )
    for s in (s for s in sizes if "serial_agent_steps_per_s_median" in s):
        print(
            f"n = {s['n']}: {s['threads']} threads {s['agent_steps_per_s_median']:,.0f} "
            f"agent-steps/s (median), serial {s['serial_agent_steps_per_s_median']:,.0f} "
            f"(per CPU s {s['serial_agent_steps_per_cpu_s']:,.0f}): "
            f"x{s['threads_over_serial_median']:.2f}"
        )
    k = report["kernels"]
    print(
        f"compiled kernels alone: control {k['control_us']:.2f} us + plant RK4 "
        f"{k['plant_rk4_us']:.2f} us per agent-step = "
        f"{k['kernel_agent_steps_per_s']:,.0f} agent-steps/s (one core)"
    )
    m = report["mujoco"]
    print(
        f"MuJoCo {m['mujoco_version']} mj_step RK4, one agent, plant only: "
        f"{m['mj_step_agent_steps_per_s']:,.0f} agent-steps/s from a Python loop"
        + (
            f", {m['rollout_agent_steps_per_s']:,.0f} in rollout (C loop)"
            if "rollout_agent_steps_per_s" in m
            else ""
        )
    )
    print()
    print(f"Example 1 (60 s): tight run (rtol 1e-11) {e1['tight_wall_s']:.2f} s")
    print(f"{'rtol':>8} {'wall s':>8} {'final err':>10} {'steps':>6} {'rhs':>6} {'jac':>5}")
    for r in e1["runs"]:
        print(
            f"{r['rtol']:>8.0e} {r['wall_s']:>8.3f} {r['error']:>10.2e} {r['steps']:>6} "
            f"{r['rhs']:>6} {r['jacobians']!s:>5}"
        )
    print(
        f"fresh process (import + build + run at rtol {e1['chosen']['rtol']:.0e}): "
        f"{e1['fresh_process_s']:.2f} s"
    )
    if "baseline" in e1:
        b = e1["baseline"]
        print(
            f"plain scipy baseline (LSODA, rtol {b['rtol']:.0e}): {b['wall_s']:.2f} s, "
            f"{b['nfev']} evaluations, final err {b['error']:.2e}; speedup "
            f"{e1['speedup_vs_scipy']:.1f}x"
        )
    if "memory" in report:
        mm = report["memory"]
        print(
            f"quadmanip run swarm --agents 1000 (60 s): {mm['wall_s']:.0f} s wall "
            f"({mm['agent_steps_per_s_end_to_end']:,.0f} agent-steps/s end to end), peak RSS "
            f"{mm['peak_rss_mb']:.0f} MB, {mm['status']}, {mm['collisions']} collisions, "
            f"min distance {mm['min_pair_distance']:.3f} m, thrusts "
            f"[{mm['rotor_thrust_min']:.2f}, {mm['rotor_thrust_max']:.2f}] N"
        )
    print()
    for key, value in checks.items():
        print(
            f"target {key:32s} {TARGETS[key]:>12,.6g}  measured {value:>12,.6g}  "
            f"{'met' if report['met'][key] else 'MISSED'}"
        )
    print(json.dumps(report, default=float))


if __name__ == "__main__":
    main()
