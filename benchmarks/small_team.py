"""Sampled runs of small teams (issue 12, item 1): the C loop against the Python loop.

    .venv/bin/python benchmarks/small_team.py [--repeats 5] [--base REV]

An agent-step is one 1 ms control period of one agent (docs/performance.md): the
controller, the allocation and the plant's RK4 at 1 ms, here the swarm's physical robots
under 1 kHz sampled control, logged at 10 Hz (the swarm scenario; n = 1 is its first
agent alone). In one run:

* n = 1 and 4: µs per agent-step of ``run_sampled_fast`` with the small-team C loop
  (``compiled_loop=True``, quadmanip.sim.fast.teamloop) and with the per-period Python
  loop (``compiled_loop=False``), the stepping loop only (the team built and its kernels
  loaded before), alternating the two, median of ``--repeats``; wall clock and CPU time;
* MuJoCo's ``mj_step`` with RK4 at 1 ms on the same robot (benchmarks/closed_loop.py's
  ``mujoco_anchor``: one agent, the plant only, no controller), from a Python loop and
  from ``rollout`` (a C loop), median of 3;
* n = 1000 (0.5 s, 500 periods): this tree against ``--base`` (default: the commit before
  issue 12, unpacked with ``git archive`` into a temporary folder), each a fresh process
  timing its second ``simulate`` less its build, alternating, median of ``--repeats``;
  its verdict on CPU time (a loaded machine's wall clock times the other load too).

Prints the table, each target with measured value and verdict, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
from io import BytesIO
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests" / "crosscheck"))

#: The commit before issue 12 (the per-period Python loop for every team).
BASE = "68a5331"
DURATION = 2.0  # simulated seconds at n = 1 and 4: 2000 periods
#: n = 1000 may be at most this much slower than before: the machine's noise, no more.
NOISE = 1.05

N1000 = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import quadmanip
s = quadmanip.load_scenario("swarm", agents=1000, overrides={"duration": 0.5})
quadmanip.simulate(s)
r = quadmanip.simulate(s)
t, c = time.perf_counter(), time.process_time()
r = quadmanip.simulate(s)
wall, cpu = time.perf_counter() - t, time.process_time() - c
build = float(r.extra.get("build_time", 0.0))
print(json.dumps({"loop_s": wall - build, "cpu_s": cpu - build, "steps": r.steps,
                  "status": r.status}))
"""


def small_scenario(n: int):
    """The swarm's physical robots, 1 kHz; n = 1: its first agent alone, no graph."""
    from quadmanip.scenario import load_scenario

    if n > 1:
        return load_scenario("swarm", agents=n, overrides={"duration": DURATION})
    two = load_scenario(
        "swarm",
        agents=2,
        overrides={
            "duration": DURATION,
            **{f"{g}.topology": "complete" for g in ("graph", "velocity_graph")},
            **{f"{g}.k": None for g in ("graph", "velocity_graph")},
        },
    )
    return two.model_copy(update={"agents": two.agents[:1]})


def time_loops(n: int, repeats: int) -> dict:
    """µs per agent-step of the C loop and the Python loop, alternating, medians."""
    from quadmanip.scenario.build import run_spec
    from quadmanip.sim.fast.build import build_fast_team
    from quadmanip.sim.fast.record import Recorder
    from quadmanip.sim.fast.run import run_sampled_fast
    from quadmanip.sim.fast.simulate import log_capacity
    from quadmanip.sim.monitor import Monitor

    warnings.simplefilter("ignore")
    run = run_spec(small_scenario(n))

    def once(compiled_loop: bool) -> tuple[float, float, int, str]:
        team, x0, _, _ = build_fast_team(run)
        monitor = Monitor(run.safe_distance, team.n_dof)
        rec = Recorder(
            log_capacity(run.duration, run.rate, run.sample_dt),
            team.n,
            team.width,
            team.n_dof,
            team.p,
            run.safe_distance,
        )
        assert run.rate is not None
        wall, cpu = time.perf_counter(), time.process_time()
        run_sampled_fast(
            team,
            x0,
            run.duration,
            run.rate,
            run.sample_dt,
            monitor,
            rec,
            plant_dt=run.solver.dt,
            use_desired_rate=run.filtered_rate,
            compiled_loop=compiled_loop,
        )
        return time.perf_counter() - wall, time.process_time() - cpu, rec.steps, rec.status

    once(True), once(False)  # kernels loaded, caches warm
    rows: dict[str, list[tuple[float, float]]] = {"c": [], "python": []}
    steps = 0
    for _ in range(repeats):
        for label, flag in (("c", True), ("python", False)):
            wall, cpu, steps, status = once(flag)
            if status != "completed":
                raise SystemExit(f"n = {n}: the run ended {status}")
            rows[label].append((wall, cpu))
    out: dict = {"n": n, "steps": steps}
    for label, values in rows.items():
        per = n * steps / 1e6
        out[f"{label}_us"] = statistics.median(w for w, _ in values) / per
        out[f"{label}_cpu_us"] = statistics.median(c for _, c in values) / per
    out["speedup"] = out["python_us"] / out["c_us"]
    return out


def mujoco(repeats: int = 3, steps: int = 20000) -> dict:
    """mj_step with RK4 at 1 ms on the physical robot (closed_loop.mujoco_anchor's model
    and hold): wall and CPU µs per step from a Python loop, and rollout's wall µs per
    step (closed_loop.mujoco_anchor), medians of ``repeats``."""
    import mujoco as mj
    from builders import mjcf

    from closed_loop import mujoco_anchor
    from quadmanip.model import presets

    xml, overwrite = mjcf(presets.physical_spec())
    model = mj.MjModel.from_xml_string(xml)
    for body_id, moments in overwrite.items():
        model.body_inertia[body_id] = moments
    model.opt.integrator = mj.mjtIntegrator.mjINT_RK4
    model.opt.timestep = 1e-3
    walls, cpus, rollouts = [], [], []
    for _ in range(repeats):
        data = mj.MjData(model)
        data.qpos[2] = 5.0
        mj.mj_forward(model, data)
        data.qfrc_applied[:] = data.qfrc_bias  # hold it up: a constant generalised force
        for _ in range(100):
            mj.mj_step(model, data)
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            mj.mj_step(model, data)
        walls.append((time.perf_counter() - wall) / steps * 1e6)
        cpus.append((time.process_time() - cpu) / steps * 1e6)
        rollouts.append(mujoco_anchor(steps).get("rollout_us", float("nan")))
    return {
        "version": mj.__version__,
        "python_loop_us": statistics.median(walls),
        "python_loop_cpu_us": statistics.median(cpus),
        "rollout_us": statistics.median(rollouts),
    }


def _unpack(rev: str, into: Path) -> Path:
    """``rev``'s src/ in ``into`` (git archive: no worktree, the checkout untouched)."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src"],
        capture_output=True,
        check=True,
    ).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def _n1000(src: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run(
        [sys.executable, "-c", N1000],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=tempfile.gettempdir(),
        timeout=600,
    )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    if row["status"] != "completed":
        raise SystemExit(f"n = 1000 ended {row['status']} in {src}")
    return row


def n1000(base: str, repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"before": _unpack(base, Path(tmp)), "after": ROOT / "src"}
        rows: dict[str, list[dict]] = {"before": [], "after": []}
        for _ in range(repeats):
            for label, src in trees.items():
                rows[label].append(_n1000(src))
    out: dict = {"base": base}
    for label, values in rows.items():
        steps = values[0]["steps"]
        out[f"{label}_us"] = statistics.median(v["loop_s"] for v in values) / (1000 * steps) * 1e6
        out[f"{label}_cpu_us"] = (
            statistics.median(v["cpu_s"] for v in values) / (1000 * steps) * 1e6
        )
    out["ratio"] = out["after_us"] / out["before_us"]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--base", default=BASE, help="the revision n = 1000 is compared to")
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    small = [time_loops(n, args.repeats) for n in (1, 4)]
    mj = mujoco()
    big = n1000(args.base, max(3, args.repeats // 2))
    print(
        f"machine: {os.cpu_count()} CPUs, load average at start {load0:.2f}, "
        f"at end {os.getloadavg()[0]:.2f}"
    )
    print(
        "sampled swarm robots, 1 kHz control, plant RK4 at 1 ms, log 10 Hz; "
        f"median of {args.repeats}"
    )
    print(
        f"{'agents':>6s} {'Python loop us':>15s} {'C loop us':>10s} {'speedup':>8s}"
        f" {'(CPU: Python':>13s} {'C)':>6s}   us per agent-step"
    )
    for row in small:
        print(
            f"{row['n']:6d} {row['python_us']:15.2f} {row['c_us']:10.2f} "
            f"{row['speedup']:7.1f}x {row['python_cpu_us']:13.2f} {row['c_cpu_us']:6.2f}"
        )
    anchor = min(mj["python_loop_us"], mj["rollout_us"])
    print(
        f"MuJoCo {mj['version']} mj_step RK4 at 1 ms, the same robot (plant only): "
        f"{mj['python_loop_us']:.2f} us from a Python loop (CPU "
        f"{mj['python_loop_cpu_us']:.2f}), {mj['rollout_us']:.2f} us in rollout"
    )
    print(
        f"n = 1000 (0.5 s): before ({big['base']}) {big['before_us']:.2f} us, "
        f"now {big['after_us']:.2f} us per agent-step (CPU {big['before_cpu_us']:.2f} / "
        f"{big['after_cpu_us']:.2f}): now/before {big['ratio']:.3f}"
    )
    targets = []
    for row in small:  # wall against MuJoCo's faster wall, CPU against its CPU
        name = f"sampled_n{row['n']}_us_per_agent_step_below_mujoco"
        targets.append((name, anchor, row["c_us"], row["c_us"] < anchor))
        name = f"sampled_n{row['n']}_cpu_us_per_agent_step_below_mujoco"
        cpu = mj["python_loop_cpu_us"]
        targets.append((name, cpu, row["c_cpu_us"], row["c_cpu_us"] < cpu))
    # CPU time: on a shared 2-core machine the wall clock measures the other load too
    ratio = big["after_cpu_us"] / big["before_cpu_us"]
    targets.append(("sampled_n1000_cpu_now_over_before", NOISE, ratio, ratio <= NOISE))
    print()
    for name, target, measured, met in targets:
        print(
            f"target {name:44s} {target:9.3f}  measured {measured:9.3f}  "
            f"{'met' if met else 'NOT met'}"
        )
    print(
        json.dumps(
            {
                "small": small,
                "mujoco": mj,
                "n1000": big,
                "measured": {name: m for name, _, m, _ in targets},
                "met": {name: ok for name, _, _, ok in targets},
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
