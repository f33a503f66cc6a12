"""Time one full dynamics evaluation per agent, ours against Pinocchio's.

Ours: (M, C, G) from ``AerialManipulator.dynamics_terms`` on n agents at once, then
q̈ = M⁻¹(u − C q̇ − G) by one batched ``np.linalg.solve``; n = 1, 100 and 1000.
Pinocchio: ``crba`` + ``nle`` + ``computeCoriolisMatrix`` on the same multibody (built by
``tests/crosscheck/builders.py``), one state at a time over 1000 random states.
Each time is the median of several repeats, divided by the number of agents.

    .venv/bin/python benchmarks/dynamics.py [--robot paper] [--repeats 7]

Prints a table, then one JSON line. The issue's target: within 3x of Pinocchio per agent
at n = 1000.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "crosscheck"))

from builders import SPECS, PinocchioRobot, random_state, robot_and_spec  # noqa: E402

SIZES = (1, 100, 1000)


def median_time(fun: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean wall time of ``calls`` calls, in seconds."""
    fun()  # warm-up (CasADi map creation, caches)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fun()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def states(n: int, n_dof: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pairs = [random_state(rng, n_dof) for _ in range(n)]
    q = np.array([p[0] for p in pairs])
    qd = np.array([p[1] for p in pairs])
    return q, qd, rng.uniform(-5.0, 5.0, (n, n_dof))


def time_ours(name: str, n: int, repeats: int) -> dict[str, float]:
    robot, spec = robot_and_spec(name)
    q, qd, u = states(n, spec.n_dof)
    if n == 1:  # the single-agent call path: (n_dof,) arrays
        q, qd, u = q[0], qd[0], u[0]

    def terms() -> object:
        return robot.dynamics_terms(q, qd)

    def full() -> np.ndarray:
        m, c, g = robot.dynamics_terms(q, qd)
        rhs = u - np.einsum("...ij,...j->...i", c, qd) - g
        return np.linalg.solve(m, rhs[..., None])[..., 0]

    calls = max(1, 2000 // n)
    return {
        "terms": median_time(terms, calls, repeats) / n,
        "full": median_time(full, calls, repeats) / n,
    }


def time_pinocchio(name: str, n: int, repeats: int) -> float:
    import pinocchio as pin

    _, spec = robot_and_spec(name)
    engine = PinocchioRobot(spec)
    model, data = engine.model, engine.data
    q, qd, _ = states(n, spec.n_dof)
    configs = [engine.configuration(q[i]) for i in range(n)]
    vels = [engine.velocity(q[i], qd[i]) for i in range(n)]

    def loop() -> None:
        for qp, v in zip(configs, vels, strict=True):
            pin.crba(model, data, qp)
            pin.nle(model, data, qp, v)
            pin.computeCoriolisMatrix(model, data, qp, v)

    return median_time(loop, 1, repeats) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="paper", choices=sorted(SPECS))
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    ours = {n: time_ours(args.robot, n, args.repeats) for n in SIZES}
    try:
        pin_time: float | None = time_pinocchio(args.robot, 1000, args.repeats)
    except ImportError:
        pin_time = None

    _, spec = robot_and_spec(args.robot)
    print(
        f"robot {args.robot!r}, {spec.n_dof} dof; microseconds per agent (median of {args.repeats})"
    )
    print(f"{'agents':>8} {'M,C,G':>10} {'M,C,G + solve':>15}")
    for n in SIZES:
        print(f"{n:>8} {ours[n]['terms'] * 1e6:>10.2f} {ours[n]['full'] * 1e6:>15.2f}")
    ratio = None
    if pin_time is not None:
        ratio = ours[1000]["full"] / pin_time
        print(
            f"pinocchio crba + nle + computeCoriolisMatrix, 1000 states: "
            f"{pin_time * 1e6:.2f} us per agent"
        )
        print(f"ours / pinocchio at n = 1000: {ratio:.2f} (target <= 3)")
    print(
        json.dumps(
            {
                "robot": args.robot,
                "n_dof": spec.n_dof,
                "us_per_agent": {str(n): round(ours[n]["full"] * 1e6, 3) for n in SIZES},
                "us_per_agent_terms_only": {
                    str(n): round(ours[n]["terms"] * 1e6, 3) for n in SIZES
                },
                "pinocchio_us_per_agent": None if pin_time is None else round(pin_time * 1e6, 3),
                "ratio_ours_over_pinocchio_n1000": None if ratio is None else round(ratio, 3),
                "target_ratio": 3.0,
            }
        )
    )


if __name__ == "__main__":
    main()
