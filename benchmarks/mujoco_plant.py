"""MuJoCo as the plant costs no more than 2× MuJoCo's own ``mj_step`` (issue 15, target).

For teams of the paper's robot with its plate (the robot of ``example2-smooth``), RK4 at
1e-4 s, one control period of 1 ms (10 steps): per agent-step (one agent, one 1e-4 s
step), alternating in one process, medians of ``--repeats`` blocks of ``--periods``:

* ``mj_step``: MuJoCo alone, ``mujoco.mj_step(model, data, nstep=10)`` on the plant's
  own compiled model (the strictest baseline: one call per period, no Python per step);
* ``mj_step_loop``: ten ``mj_step`` calls from Python (how a MuJoCo user steps);
* ``plant``: :meth:`MujocoPlant.step` as the sampled loop drives it (the command into
  ``ctrl``, the ten steps, the state back to Euler angles and rates);
* ``plant_fresh``: the same with a state the plant has not seen (written in each time).

The target: ``plant`` ≤ 2 × ``mj_step``. Prints each size's numbers, the target and the
verdict, then one JSON line. Run: ``.venv/bin/python benchmarks/mujoco_plant.py``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings

import numpy as np

from quadmanip.model import presets
from quadmanip.sim.interface import Command, ControllerMemory, TeamState
from quadmanip.sim.mujoco_plant import MujocoPlant, mujoco_module

TARGET = 2.0


def hover_command(spec, n: int) -> Command:
    """Each rotor a quarter of the team's weight: the team hovers (nothing diverges)."""
    p, rotors = spec.n_joints, spec.quadrotor.n_rotors
    z = np.zeros((n, 0))
    return Command(
        thrusts=np.full((n, rotors), spec.total_mass * spec.gravity / rotors),
        joint_torques=np.zeros((n, p)),
        euler_desired=np.zeros((n, 3)),
        memory_next=ControllerMemory(z, z),
        generalized_force=np.zeros((n, 6 + p)),
        joint_targets=np.zeros((n, p)),
        saturated=np.zeros((n, rotors), bool),
        joint_saturated=np.zeros((n, p), bool),
    )


def measure(n: int, periods: int, repeats: int, period: float = 1e-3) -> dict[str, float]:
    """µs per agent-step of each way, medians over alternating blocks."""
    mujoco = mujoco_module()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = presets.paper_spec(component=True)
    q0 = np.zeros((n, spec.n_dof))
    q0[:, 0] = 3.0 * np.arange(n)
    q0[:, 2] = 5.0
    state0 = TeamState(q0, np.zeros_like(q0))
    plant = MujocoPlant(spec, n, 1e-4, q0=q0)
    command = hover_command(spec, n)
    sub = int(round(period / 1e-4))
    model, data = plant.model, plant.data
    data.ctrl[:] = np.concatenate([command.thrusts, command.joint_torques], axis=1).ravel()
    per = periods * sub * n / 1e6  # agent-steps per block, in µs

    def raw() -> float:
        plant.set_state(state0)
        t0 = time.perf_counter()
        for _ in range(periods):
            mujoco.mj_step(model, data, nstep=sub)
        return (time.perf_counter() - t0) / per

    def raw_loop() -> float:
        plant.set_state(state0)
        t0 = time.perf_counter()
        for _ in range(periods * sub):
            mujoco.mj_step(model, data)
        return (time.perf_counter() - t0) / per

    def driven() -> float:
        state = state0
        t0 = time.perf_counter()
        for k in range(periods):
            state = plant.step(state, command, period, t=k * period)
        return (time.perf_counter() - t0) / per

    def fresh() -> float:
        state = state0
        t0 = time.perf_counter()
        for k in range(periods):
            state = plant.step(TeamState(state.q, state.qd), command, period, t=k * period)
        return (time.perf_counter() - t0) / per

    ways = {"mj_step": raw, "mj_step_loop": raw_loop, "plant": driven, "plant_fresh": fresh}
    times: dict[str, list[float]] = {name: [] for name in ways}
    for way in ways.values():  # warm-up
        way()
    for _ in range(repeats):
        for name, way in ways.items():
            times[name].append(way())
    return {f"{name}_us": statistics.median(v) for name, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[4, 32])
    parser.add_argument("--periods", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    rows = []
    ok = True
    for n in args.agents:
        row = {"agents": n, **measure(n, args.periods, args.repeats)}
        row["ratio"] = row["plant_us"] / row["mj_step_us"]
        row["ratio_fresh"] = row["plant_fresh_us"] / row["mj_step_us"]
        rows.append(row)
        verdict = row["ratio"] <= TARGET
        ok = ok and verdict
        print(
            f"{n:4d} agents: mj_step {row['mj_step_us']:.3f} µs/agent-step "
            f"(from a Python loop {row['mj_step_loop_us']:.3f}), MujocoPlant.step "
            f"{row['plant_us']:.3f} (fresh state {row['plant_fresh_us']:.3f}): "
            f"{row['ratio']:.2f}× mj_step (fresh {row['ratio_fresh']:.2f}×), target ≤ "
            f"{TARGET:g}× -> {'PASS' if verdict else 'FAIL'}"
        )
    print(f"verdict: {'PASS' if ok else 'FAIL'}")
    print(json.dumps({"target": TARGET, "rows": rows, "pass": ok}))


if __name__ == "__main__":
    main()
