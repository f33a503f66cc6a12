"""The compiled batch kernels on one thread and on all cores (issue 16).

    .venv/bin/python benchmarks/threads.py [--sizes 64 256 1000 4000] [--repeats 9]

For each batch size n, four kernels of the paper robot with its plate: the plant's RK4
(``batch_rk4``, 10 sub-steps and 1), the sampled law (``cl_control``) and the continuous
closed loop's ẋ (``cl_rhs_f``), each in three thread modes (sim/fast/threads.py) whose
timed blocks alternate, so that the machine's other load falls on all alike: ``serial``
(one thread), ``threaded`` (split over ``OMP_NUM_THREADS`` or all cores from the first
agent, never timed by the library) and ``default`` (what a user gets: threads from
``PARALLEL_MIN_WORK`` agent evaluations on, where the library's own timing says they pay).
Prints µs per call (median of ``--repeats`` blocks), the speed-up over serial, the load
average before and after, then one JSON line. No target: this is where the threshold and
the adaptive choice come from (docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

import numpy as np

#: Seconds of serial calls per timed block (the library's own choice needs some calls).
BLOCK_S = 0.2
#: set_threads' (count, min_work, adaptive) per mode.
MODES = {"serial": (1, 0, False), "threaded": (None, 0, False), "default": (None, None, True)}


def _cases(sampled, continuous, k: int, n: int, rng: np.random.Generator) -> dict:
    """The four kernels' calls at n agents (a state at hover height, random law inputs)."""

    def inputs(lib, name: str) -> list[np.ndarray]:
        sizes = lib[name].nnz_in  # per agent, the last input (the gains) shared
        return [rng.uniform(-1, 1, (n, s)) for s in sizes[:-1]] + [rng.uniform(-1, 1, sizes[-1])]

    x = np.zeros((n, 2 * k))
    x[:, 2] = 5.0
    thrust, torque = np.full((n, 4), 5.0), np.zeros((n, k - 6))
    control, rhs = inputs(sampled, "cl_control"), inputs(continuous, "cl_rhs_f")
    return {
        "rk4 x10": lambda: sampled.rk4(x, thrust, torque, 1e-3, 10),
        "rk4 x1": lambda: sampled.rk4(x, thrust, torque, 1e-3, 1),
        "control": lambda: sampled["cl_control"](n, *control),
        "rhs": lambda: continuous["cl_rhs_f"](n, *rhs),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[64, 256, 1000, 4000])
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the paper robot's inertia
    from quadmanip.model.presets import paper_spec
    from quadmanip.sim.fast import threads
    from quadmanip.sim.fast.team import continuous_library, sampled_library

    spec = paper_spec(component=True)
    sampled, continuous = sampled_library(spec), continuous_library(spec, True)
    rng = np.random.default_rng(0)
    load_start, rows = os.getloadavg(), []
    for n in args.sizes:
        cases = _cases(sampled, continuous, spec.n_dof, n, rng)
        for name, call in cases.items():
            times: dict[str, list[float]] = {m: [] for m in MODES}
            threads.set_threads(1)
            t0 = time.perf_counter()
            call()
            inner = max(3, round(BLOCK_S / (time.perf_counter() - t0)))  # calls per block
            for _ in range(args.repeats):
                for mode, (count, min_work, adaptive) in MODES.items():
                    threads.set_threads(
                        count, threads.PARALLEL_MIN_WORK if min_work is None else 0, adaptive
                    )
                    t0 = time.perf_counter()
                    for _ in range(inner):
                        call()
                    times[mode].append((time.perf_counter() - t0) / inner)
            med = {m: statistics.median(t) for m, t in times.items()}
            rows.append({"n": n, "kernel": name, **{f"{m}_us": 1e6 * v for m, v in med.items()}})
    threads.set_threads()
    load_end = os.getloadavg()
    print(
        f"machine: {os.cpu_count()} CPUs, {threads.thread_count()} threads, openmp "
        f"{sampled.openmp}; load average {load_start[0]:.2f} at start, {load_end[0]:.2f} at end"
    )
    print(f"{'n':>6} {'kernel':<8} {'serial us':>11} {'threaded':>11} {'default':>11}  speed-up")
    for r in rows:
        print(
            f"{r['n']:>6} {r['kernel']:<8} {r['serial_us']:>11.1f} {r['threaded_us']:>11.1f} "
            f"{r['default_us']:>11.1f}  threaded x{r['serial_us'] / r['threaded_us']:.2f}, "
            f"default x{r['serial_us'] / r['default_us']:.2f}"
        )
    print(json.dumps({"load_avg_start": load_start, "load_avg_end": load_end, "rows": rows}))


if __name__ == "__main__":
    main()
