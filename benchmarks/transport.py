"""A 100-agent swarm carried along a path by a leader (issue 14), on the fast path.

    .venv/bin/python benchmarks/transport.py [--agents N] [--duration S]

The swarm of ``quadmanip run swarm`` (physical robots, k-nearest graph, 1 kHz sampled
control), started in its grid formation (so the run is transport, not rearrangement), with
a leader that moves the formation's centre 30 m along x, turns and climbs 10 m, at up to
2 m/s per segment; every tenth agent is pinned, the rest hear the reference relayed over
the k-nearest graph. Prints the tracking and formation errors, the closest pair, the wall
time and the throughput in agent-steps per second (one step: one control period of one
agent), and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np


def scenario(n: int, duration: float) -> object:
    import quadmanip
    from quadmanip.scenario.generated import swarm

    offsets = np.array([a["offset"] for a in swarm(n)["agents"]], dtype=float)
    centre = np.array([0.0, 0.0, 20.0])
    over: dict[str, object] = {
        f"agents.{i}.position": [float(v) for v in centre + o] for i, o in enumerate(offsets)
    }
    over.update(
        {
            "name": f"transport-swarm-{n}",
            "duration": duration,
            "control.consensus_soft_start": 0.0,
            "reference": {
                "kind": "waypoints",
                "waypoints": [[0.0, 0.0, 20.0], [30.0, 0.0, 20.0], [30.0, 20.0, 30.0]],
                "speed": 2.0,
                "start_time": 1.0,
                "pinned": list(range(0, n, 10)),
                "gain": 0.3,
                "velocity_gain": 0.6,
            },
        }
    )
    return quadmanip.load_scenario("swarm", agents=n, overrides=over)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=100)
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    import quadmanip
    from quadmanip.analysis.metrics import summarize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = scenario(args.agents, args.duration)
        quadmanip.simulate(scenario(args.agents, 0.2))  # compile or load the kernels
        start = time.perf_counter()
        result = quadmanip.simulate(scn)
        wall = time.perf_counter() - start
    s = summarize(result)
    steps = args.agents * round(args.duration * 1000.0)
    out = {
        "agents": args.agents,
        "duration_s": args.duration,
        "status": s["status"],
        "collisions": s["collisions"],
        "tracking_error_final_m": s["tracking_error_final"],
        "tracking_error_rms_m": s["tracking_error_rms"],
        "formation_error_final_m": s["formation_error_final"],
        "min_pair_distance_m": s["min_pair_distance"],
        "wall_s": wall,
        "agent_steps_per_s": steps / wall,
    }
    width = max(len(k) for k in out)
    for key, value in out.items():
        shown = f"{value:.4g}" if isinstance(value, float) else value
        print(f"{key:<{width}}  {shown}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
