"""`simulate(scenario) -> Result`: one closed-loop run of n aerial manipulators."""

from __future__ import annotations

from typing import Any

from quadmanip.backends import fast_path_obstacle, resolve_backend
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import load_plugin
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.result import Result
from quadmanip.sim.stepping import Progress


def simulate(scenario: Scenario, progress: Progress | None = None, sink: Any = None) -> Result:
    """Run ``scenario`` in closed loop and return its log; events stop it cleanly.

    ``progress`` is called with the simulated time after each step (for a progress bar).
    ``solver.backend`` picks how the kernels run (:mod:`quadmanip.backends`): "compiled"
    (C, :mod:`quadmanip.sim.fast.native`), "casadi-vm" (CasADi's virtual machine,
    :mod:`quadmanip.sim.fast.vm`) or "auto" (compiled where a C compiler is found); the
    loops are the same (:mod:`quadmanip.sim.fast.run`). ``sink`` (a
    :class:`quadmanip.io.stream.TrajectoryStream`) receives the logged samples chunk by
    chunk, so a long run's memory stays bounded.
    """
    from quadmanip.sim.fast.simulate import simulate_fast
    from quadmanip.sim.fast.vm import use_vm

    for path in scenario.plugins:  # a scenario loaded elsewhere (a pickle): its parts' files
        load_plugin(path)
    backend = scenario.solver.backend
    reason = fast_path_obstacle(scenario.control.law, backend)
    if reason is not None:  # the words of the loader's check (scenario.runnable)
        if not reason.startswith(f"'{backend}'"):
            reason = f"'{backend}' cannot run this scenario: {reason}"
        raise QuadmanipInputError(f"solver.backend: {reason}")
    with use_vm(resolve_backend(backend) == "casadi-vm"):
        return simulate_fast(scenario, progress, sink=sink)
