"""The 11-DOF Hextilt team's compiled kernels (issue 15 follow-up): compile time and run time.

    .venv/bin/python benchmarks/large_kernels.py

``hexarotor-team`` (three URDF hexarotors with 5-DOF arms, 6 s, LSODA) on the compiled
backend from an empty kernel cache (a fresh ``QUADMANIP_CACHE``: generating the C and
compiling it, its 190k-instruction Jacobian at -O1, model/compiled.py), then once more
from that cache, and on CasADi's VM, each a whole ``simulate()`` in a child process so
that no in-process cache helps. The cached and VM runs are the median of three. Prints
the numbers, the targets (a cold compiled run within 180 s; a cached compiled run faster
than the VM's) with their verdicts, and one JSON line.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

REPEATS = 3
TARGETS = {"cold_compiled_s": 180.0, "cached_over_vm": 1.0}

CHILD = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate
scn = load_scenario("hexarotor-team", overrides={"solver.backend": sys.argv[1]})
start = time.perf_counter()
result = simulate(scn)
print(json.dumps({"s": time.perf_counter() - start, "status": result.status,
                  "backend": result.extra.get("backend")}))
"""


def _run(backend: str, cache: str) -> dict:
    env = {**os.environ, "QUADMANIP_CACHE": cache}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, backend],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        cold = _run("compiled", cache)
        cold_total = time.perf_counter() - start
        cached = [_run("compiled", cache)["s"] for _ in range(REPEATS)]
        vm = [_run("casadi-vm", cache)["s"] for _ in range(REPEATS)]
    values = {
        "cold_compiled_s": cold["s"],
        "cold_process_s": cold_total,
        "cached_compiled_s": statistics.median(cached),
        "vm_s": statistics.median(vm),
    }
    values["cached_over_vm"] = values["cached_compiled_s"] / values["vm_s"]
    print(f"{'':28s} {'measured':>10s} {'target':>10s}  verdict")
    print(
        f"{'cold compiled run [s]':28s} {values['cold_compiled_s']:10.1f} "
        f"{TARGETS['cold_compiled_s']:10.0f}  "
        f"{'ok' if values['cold_compiled_s'] <= TARGETS['cold_compiled_s'] else 'MISSED'}"
    )
    print(f"{'cached compiled run [s]':28s} {values['cached_compiled_s']:10.2f}")
    print(f"{'CasADi VM run [s]':28s} {values['vm_s']:10.2f}")
    print(
        f"{'cached / VM':28s} {values['cached_over_vm']:10.2f} "
        f"{'< ' + str(TARGETS['cached_over_vm']):>10s}  "
        f"{'ok' if values['cached_over_vm'] < TARGETS['cached_over_vm'] else 'MISSED'}"
    )
    print(json.dumps({"benchmark": "large_kernels", **values, "targets": TARGETS}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
