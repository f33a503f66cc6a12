"""`simulate_run(run) -> Result`: one closed-loop run of n aerial manipulators, from its
plain parts (:class:`~quadmanip.sim.spec.RunSpec`; ``quadmanip.simulate(scenario)``,
:func:`quadmanip.scenario.build.simulate`, builds them from a Scenario)."""

from __future__ import annotations

from typing import Any

from quadmanip.backends import resolve_backend
from quadmanip.sim.result import Result
from quadmanip.sim.spec import RunSpec
from quadmanip.sim.stepping import Progress


def simulate_run(
    run: RunSpec, progress: Progress | None = None, sink: Any = None, plant: Any = None
) -> Result:
    """Run ``run`` in closed loop and return its log; events stop it cleanly.

    ``progress`` is called with the simulated time after each step (for a progress bar).
    ``run.solver.backend`` picks how the kernels run (:mod:`quadmanip.backends`):
    "compiled" (C, :mod:`quadmanip.sim.fast.native`), "casadi-vm" (CasADi's virtual
    machine, :mod:`quadmanip.sim.fast.vm`) or "auto" (compiled where a C compiler is
    found); the loops are the same (:mod:`quadmanip.sim.fast.run`). ``sink`` (a
    :class:`quadmanip.io.stream.TrajectoryStream`) receives the logged samples chunk by
    chunk, so a long run's memory stays bounded. ``plant``: the sampled loop's
    :class:`~quadmanip.sim.interface.Plant` (None: the compiled one; e.g. MuJoCo's,
    :class:`quadmanip.sim.mujoco_plant.MujocoPlant`).
    """
    from quadmanip.sim.fast.simulate import simulate_fast
    from quadmanip.sim.fast.vm import use_vm

    with use_vm(resolve_backend(run.solver.backend) == "casadi-vm"):
        return simulate_fast(run, progress, sink=sink, plant=plant)
