"""The CasADi-VM backend against the compiled one (issue 11): the same CasADi functions,
evaluated by CasADi's virtual machine instead of C, give the same runs.

* sampled: the same steps in the same order, equal to round-off;
* continuous (LSODA, adaptive steps): equal to the solver's tolerance;
* "auto" without a C compiler runs the VM, and summary.json says which backend ran.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadmanip.analysis.metrics import summarize
from quadmanip.scenario import load_scenario
from quadmanip.scenario.build import simulate


def _pair(name: str, overrides: dict, **kwargs):
    runs = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for backend in ("compiled", "casadi-vm"):
            runs[backend] = simulate(
                load_scenario(name, overrides={**overrides, "solver.backend": backend}, **kwargs)
            )
    return runs["compiled"], runs["casadi-vm"]


def test_sampled_swarm_on_the_vm_equals_the_compiled_run() -> None:
    compiled, vm = _pair("swarm", {"duration": 0.3}, agents=6)
    assert compiled.extra["backend"] == "compiled" and vm.extra["backend"] == "casadi-vm"
    assert summarize(vm)["backend"] == "casadi-vm"
    assert compiled.steps == vm.steps == 300
    np.testing.assert_array_equal(compiled.time, vm.time)
    for a, b in [
        (compiled.q, vm.q),
        (compiled.qd, vm.qd),
        (compiled.rotor_thrusts, vm.rotor_thrusts),
        (compiled.joint_torques, vm.joint_torques),
        (compiled.euler_desired, vm.euler_desired),
    ]:
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())


@pytest.mark.parametrize("law", ["simplified", "full"])
def test_short_example1_on_the_vm_equals_the_compiled_run(law: str) -> None:
    tight = {"solver.rtol": 1e-10, "solver.atol": 1e-12, "duration": 0.3, "control.law": law}
    compiled, vm = _pair("example1", tight)
    assert vm.extra["backend"] == "casadi-vm" and vm.status == compiled.status == "completed"
    np.testing.assert_array_equal(compiled.time, vm.time)
    assert np.abs(compiled.q - vm.q).max() < 1e-9
    assert np.abs(compiled.qd - vm.qd).max() < 1e-8


def test_faults_run_on_the_vm() -> None:
    over = {
        "duration": 0.2,
        "faults.wind.velocity": [2.0, 0.0, 0.0],
        "faults.sensing.position_noise": 0.01,
    }
    compiled, vm = _pair("swarm", over, agents=4)
    assert vm.extra["backend"] == "casadi-vm" and vm.status == "completed"
    assert np.abs(compiled.q - vm.q).max() <= 1e-10


def test_auto_without_a_compiler_runs_the_vm(monkeypatch) -> None:
    from quadmanip import controller_for, initial_state_for

    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("swarm", agents=3, overrides={"duration": 0.1})
        assert simulate(scenario).extra["backend"] == "casadi-vm"
        controller = controller_for(scenario)
        start = initial_state_for(scenario)
        command = controller(0.0, start.q, start.qd, controller.initial_memory(start.q, start.qd))
    assert np.isfinite(command.thrusts).all() and command.thrusts.shape == (3, 4)
