"""The public controller and plant (issue 11, items 5 and 7): a loop closed here matches
``simulate()``; summary.json says which backend ran.

The loop is written in this file: :class:`~quadmanip.TeamController` from
``controller_for(scenario)`` and a plant, either one written here (RK4 sub-steps over
``AerialManipulator.forward_dynamics`` with the command's thrusts and torques turned into
u by ``generalized_force``, eq. (34)) or the built-in ``CompiledPlant`` through the
``Plant`` protocol. Observed agreement with ``simulate()``'s logged samples (this machine):
the test's plant to ≤ 4.4e-15 m in q after 3 s of the 6-agent swarm and thrusts to 6e-15
relative; the compiled plant bit for bit (the same kernels in the same order).
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import quadmanip
from quadmanip import AerialManipulator, Command, Plant, QuadmanipInputError, TeamState
from quadmanip.analysis.metrics import summarize
from quadmanip.sim.controller import substeps

#: |a − b| ≤ TOL · max(1, |b|): round-off (observed ≤ 6e-15 relative, see above).
TOL = 1e-12


class RK4Plant:
    """The dynamics (22) by classical RK4 sub-steps in numpy, under the held command."""

    def __init__(self, robot: AerialManipulator, plant_dt: float) -> None:
        self.robot = robot
        self.plant_dt = plant_dt

    def step(self, state: TeamState, command: Command, dt: float) -> TeamState:
        count, h = substeps(dt, self.plant_dt)
        k = self.robot.n_dof

        def f(x: np.ndarray) -> np.ndarray:
            q, qd = x[:, :k], x[:, k:]
            u = self.robot.generalized_force(q, command.thrusts, command.joint_torques)
            return np.concatenate([qd, self.robot.forward_dynamics(q, qd, u)], axis=1)

        x = state.as_array()
        for _ in range(count):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return TeamState.from_array(x)


def _close_loop(scenario, controller, plant: Plant) -> dict[str, np.ndarray]:
    """simulate()'s sampling grid, run with the public parts; the logged samples."""
    state = quadmanip.initial_state_for(scenario)
    memory = controller.initial_memory(state.q, state.qd)
    periods = int(np.floor(scenario.duration * controller.rate + 1e-9))
    every = max(1, int(round(scenario.output.sample_dt * controller.rate)))
    log: dict[str, list[np.ndarray]] = {
        k: [] for k in ("q", "qd", "thrusts", "joint_torques", "euler_desired")
    }
    for k in range(periods + 1):
        command = controller(k * controller.period, state.q, state.qd, memory)
        if k % every == 0 or k == periods:
            for name, value in (
                ("q", state.q),
                ("qd", state.qd),
                ("thrusts", command.thrusts),
                ("joint_torques", command.joint_torques),
                ("euler_desired", command.euler_desired),
            ):
                log[name].append(value)
        if k == periods:
            break
        state = plant.step(state, command, controller.period)
        memory = command.memory_next
    return {k: np.array(v) for k, v in log.items()}


def _agree(ours: dict[str, np.ndarray], result, tol: float = TOL) -> None:
    assert result.status == "completed"
    for name, theirs in (
        ("q", result.q),
        ("qd", result.qd),
        ("thrusts", result.rotor_thrusts),
        ("joint_torques", result.joint_torques),
        ("euler_desired", result.euler_desired),
    ):
        assert ours[name].shape == theirs.shape, name
        err = np.abs(ours[name] - theirs).max() if theirs.size else 0.0
        assert err <= tol * max(1.0, float(np.abs(theirs).max(initial=0.0))), (name, err)


#: (name, overrides, agents): the physical robot (k-nearest graphs, 1 kHz); the paper's
#: robot in Example 1 (its impossible inertia needs ~100 kHz, SampledRateWarning at 1 kHz);
#: the full law, whose memory (its q̈ estimate) the loop carries in ControllerMemory.law.
CASES = {
    "swarm-physical": ("swarm", {"duration": 0.5}, 6),
    "example1-paper": (
        "example1",
        {"control.rate": 1e5, "duration": 0.01, "output.sample_dt": 0.002},
        None,
    ),
    "example1-full-law": (
        "example1",
        {"control.rate": 1e5, "duration": 0.01, "output.sample_dt": 0.002, "control.law": "full"},
        None,
    ),
}


def _load(case: str):
    name, overrides, agents = CASES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper robot's inertia
        return quadmanip.load_scenario(name, overrides=overrides, agents=agents)


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple]:
    out = {}
    for case in CASES:
        scenario = _load(case)
        result = quadmanip.simulate(scenario)
        assert result.extra["backend"] == "compiled"
        out[case] = (scenario, result, quadmanip.controller_for(scenario))
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_a_plant_written_here_matches_simulate(runs, case) -> None:
    scenario, result, controller = runs[case]
    plant = RK4Plant(AerialManipulator(controller.spec), scenario.solver.dt)
    assert isinstance(plant, Plant)
    _agree(_close_loop(scenario, controller, plant), result)


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_plant_through_the_protocol_matches_simulate(runs, case) -> None:
    scenario, result, controller = runs[case]
    plant = quadmanip.plant_for(scenario)
    assert isinstance(plant, Plant) and isinstance(plant, quadmanip.CompiledPlant)
    _agree(_close_loop(scenario, controller, plant), result)


def test_the_interface_shapes_and_memory(runs) -> None:
    scenario, _, controller = runs["example1-full-law"]
    n, k, p = 4, 8, 2
    assert (controller.n_agents, controller.n_dof, controller.n_joints) == (n, k, p)
    assert controller.period == pytest.approx(1e-5) and controller.memory_size > 0
    state = quadmanip.initial_state_for(scenario)
    assert state.q.shape == state.qd.shape == (n, k)
    memory = controller.initial_memory(state.q, state.qd)
    assert memory.euler_filter.shape == (n, 3)
    assert memory.law.shape == (n, controller.memory_size)
    command = controller(0.0, state.q, state.qd, memory)
    assert command.thrusts.shape == (n, 4) and command.joint_torques.shape == (n, p)
    assert command.euler_desired.shape == (n, 3) and command.generalized_force.shape == (n, k)
    assert command.saturated.shape == (n, 4) and command.joint_saturated.shape == (n, p)
    # the filter starts at rest on φ_d: one sample later it has not moved
    np.testing.assert_allclose(
        command.memory_next.euler_filter, memory.euler_filter, rtol=0, atol=1e-12
    )
    # the call is pure: the same inputs give the same command, the memory is not mutated
    before = memory.law.copy()
    again = controller(0.0, state.q, state.qd, memory)
    np.testing.assert_array_equal(again.thrusts, command.thrusts)
    np.testing.assert_array_equal(memory.law, before)
    with pytest.raises(ValueError, match="q and qd must be"):
        controller(0.0, state.q[:2], state.qd[:2], memory)
    # a memoryless law carries an empty law memory
    simple = runs["swarm-physical"][2]
    assert simple.initial_memory(*_start(runs["swarm-physical"][0])).law.shape == (6, 0)


def _start(scenario) -> tuple[np.ndarray, np.ndarray]:
    state = quadmanip.initial_state_for(scenario)
    return state.q, state.qd


def test_controller_for_rate_and_refusals(runs) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        continuous = quadmanip.load_scenario(
            "example1", overrides={"duration": 0.01, "output.sample_dt": 0.002}
        )
        with pytest.raises(QuadmanipInputError, match="continuous"):
            quadmanip.controller_for(continuous)
        with pytest.raises(QuadmanipInputError, match="rate must be a number > 0"):
            quadmanip.controller_for(continuous, rate=-5.0)
        # rate= samples a continuous scenario: the same controller as control.rate
        scenario, _, sampled = runs["example1-paper"]
        by_rate = quadmanip.controller_for(continuous, rate=1e5)
        state = quadmanip.initial_state_for(scenario)
        a = sampled(0.0, state.q, state.qd, sampled.initial_memory(state.q, state.qd))
        b = by_rate(0.0, state.q, state.qd, by_rate.initial_memory(state.q, state.qd))
        np.testing.assert_array_equal(a.thrusts, b.thrusts)
        faulty = quadmanip.load_scenario(
            "swarm", agents=3, overrides={"faults.wind.velocity": [1.0, 0.0, 0.0]}
        )
    with pytest.raises(QuadmanipInputError, match="faults"):
        quadmanip.controller_for(faulty)


def test_summary_json_says_which_backend_ran(runs, tmp_path) -> None:
    _, fast, _ = runs["swarm-physical"]
    assert summarize(fast)["backend"] == "compiled"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vm = quadmanip.simulate(
            quadmanip.load_scenario(
                "swarm", agents=3, overrides={"duration": 0.1, "solver.backend": "casadi-vm"}
            )
        )
    assert vm.extra["backend"] == "casadi-vm"
    quadmanip.write_run(vm, tmp_path / "vm", figures=False)
    summary = json.loads((tmp_path / "vm" / "summary.json").read_text("utf-8"))
    assert summary["backend"] == "casadi-vm"
