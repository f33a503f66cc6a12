"""Throughput of the RL environments (issue 16): agent physics-steps per second.

    .venv/bin/python benchmarks/rl.py [--worlds 1000] [--steps 20] [--repeats 3]

One agent physics-step is one RK4 sub-step of one agent's plant (with its share of the
law, the pairs, the observations and the rewards). Random actions in [−1, 1], residual
mode (the default), Example 2 with smooth references (``example2-smooth``, the paper's
robot), physics at 1 kHz:

* ``vector_env`` of W = 1000 worlds (4000 agents) at 100 Hz control: target ≥ 800,000;
* one 4-agent ``parallel_env`` (PettingZoo's dict API) at 100 Hz: target ≥ 20,000;
* both again at 250 Hz control (the environments' default: at 100 Hz the paper's law with
  Example 2's gains is unstable under a zero-order hold and the worlds diverge and reset,
  docs/rl.md), and the vector env's RK4 kernel alone (the floor of the step's cost).

The vector env runs in three thread modes of the compiled kernels (issue 16,
sim/fast/threads.py), their timed blocks alternating so that the machine's other load falls
on all three alike: ``default`` (threads where timing says they pay: what a user gets, and
the verdict), ``serial`` (``set_threads(1)``: the one-core "before") and ``threaded``
(always split, never timed). Each figure is the median over ``--repeats`` timed blocks of
``--steps`` env steps, in one run (wall time; the CPU time of all threads beside it; the
load average at start and end). Prints a table with verdicts, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

import numpy as np

TARGETS = {"vector_100hz": 800_000, "parallel_100hz": 20_000}
#: The kernels' thread modes: set_threads' (count, adaptive); "default" first.
MODES = {"default": (None, True), "serial": (1, True), "threaded": (None, False)}


def _timed(step, steps: int, repeats: int, modes: dict | None = None) -> dict:
    """{mode: (median wall s, median CPU s)} of ``steps`` calls of step(), over
    ``repeats`` blocks per mode, the modes' blocks alternating."""
    from quadmanip.sim.fast import threads

    modes = modes or {"default": (None, True)}
    walls: dict = {m: [] for m in modes}
    cpus: dict = {m: [] for m in modes}
    for _ in range(repeats):
        for mode, (count, adaptive) in modes.items():
            threads.set_threads(count, adaptive=adaptive)
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(steps):
                step()
            walls[mode].append(time.perf_counter() - w0)
            cpus[mode].append(time.process_time() - c0)
    threads.set_threads()
    return {m: (statistics.median(walls[m]), statistics.median(cpus[m])) for m in modes}


def vector(worlds: int, rate: float, steps: int, repeats: int) -> dict:
    import quadmanip.envs as qe
    from quadmanip.sim.fast import threads

    env = qe.vector_env("example2-smooth", num_worlds=worlds, control_rate=rate, physics_dt=1e-3)
    w = env.worlds
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    ended = [0]

    def step() -> None:
        out = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
        ended[0] += int(out[2].sum() + out[3].sum())

    for _ in range(3 * len(MODES)):
        step()
    ended[0] = 0
    timed = _timed(step, steps, repeats, MODES)
    wall, cpu = timed["default"]
    work = w.num_worlds * w.n * w.sub * steps
    act = w.actuator(w.x, None, np.zeros((w.x.shape[0], w.action_size))) if not w.uses_law else None
    if act is None:
        sig = w.team.law_step(w._t(), w.x, w.z, w.par_on, w.pairs, None)[0]
        act = sig.actuation
    x = w.x.copy()
    kernel = _timed(lambda: w.team.plant_step(x, act, w.h, w.sub), steps, repeats, MODES)
    return {
        "threads": threads.thread_count(),
        **{f"{m}_agent_steps_per_s": work / timed[m][0] for m in MODES},
        **{f"{m}_cpu_agent_steps_per_s": work / timed[m][1] for m in MODES},
        **{f"{m}_rk4_only_agent_steps_per_s": work / kernel[m][0] for m in MODES},
        "agents": w.num_worlds * w.n,
        "rate": rate,
        "substeps": w.sub,
        "ms_per_step": 1e3 * wall / steps,
        "agent_steps_per_s": work / wall,
        "cpu_agent_steps_per_s": work / cpu,
        "rk4_only_agent_steps_per_s": work / kernel["default"][0],
        "worlds_reset_per_step": ended[0] / (steps * repeats * len(MODES) * w.num_worlds),
    }


def parallel(rate: float, steps: int, repeats: int) -> dict:
    import quadmanip.envs as qe

    env = qe.parallel_env("example2-smooth", control_rate=rate, physics_dt=1e-3, duration=1e4)
    w = env.worlds
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    resets = [0]

    def step() -> None:
        if not env.agents:
            env.reset()
            resets[0] += 1
        actions = {a: rng.uniform(-1.0, 1.0, 8).astype(np.float32) for a in env.agents}
        env.step(actions)

    for _ in range(20):
        step()
    resets[0] = 0
    count = steps * 50
    wall, cpu = _timed(step, count, repeats)["default"]
    work = w.n * w.sub * count
    return {
        "agents": w.n,
        "rate": rate,
        "substeps": w.sub,
        "ms_per_step": 1e3 * wall / count,
        "agent_steps_per_s": work / wall,
        "cpu_agent_steps_per_s": work / cpu,
        "episodes_reset": resets[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the paper robot's inertia; SampledRateWarning at 100 Hz
    load_start = os.getloadavg()
    rows = {
        "vector_100hz": vector(args.worlds, 100.0, args.steps, args.repeats),
        "parallel_100hz": parallel(100.0, args.steps, args.repeats),
        "vector_250hz": vector(args.worlds, 250.0, args.steps, args.repeats),
        "parallel_250hz": parallel(250.0, args.steps, args.repeats),
    }
    load_end = os.getloadavg()
    print("RL environments, example2-smooth, physics 1 kHz, random residual actions")
    print(
        f"machine: {os.cpu_count()} CPUs, {rows['vector_100hz']['threads']} kernel threads, "
        f"load average {load_start[0]:.2f} at start, {load_end[0]:.2f} at end"
    )
    print(f"{'case':<16}{'agents':>7}{'ms/step':>9}{'agent-steps/s':>15}{'(CPU)':>12}  verdict")
    for name, row in rows.items():
        target = TARGETS.get(name)
        verdict = ""
        if target is not None:
            ok = row["agent_steps_per_s"] >= target
            verdict = f"{'PASS' if ok else 'FAIL'} (target >= {target:,})"
        print(
            f"{name:<16}{row['agents']:>7}{row['ms_per_step']:>9.2f}"
            f"{row['agent_steps_per_s']:>15,.0f}{row['cpu_agent_steps_per_s']:>12,.0f}  {verdict}"
        )
    for name in ("vector_100hz", "vector_250hz"):
        row = rows[name]
        print(f"{name}: worlds reset per step {row['worlds_reset_per_step']:.3f}; by thread mode:")
        for m in MODES:
            print(
                f"  {m:<9} step {row[f'{m}_agent_steps_per_s']:>11,.0f} agent-steps/s "
                f"(CPU {row[f'{m}_cpu_agent_steps_per_s']:>11,.0f}), RK4 kernel alone "
                f"{row[f'{m}_rk4_only_agent_steps_per_s']:>11,.0f}"
            )
        ratio = row["default_agent_steps_per_s"] / row["serial_agent_steps_per_s"]
        print(f"  default / serial: x{ratio:.2f}")
    print(json.dumps({"load_avg_start": load_start, "load_avg_end": load_end, **rows}))


if __name__ == "__main__":
    main()
