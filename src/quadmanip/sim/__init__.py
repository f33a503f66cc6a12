"""The closed loop of n agents: build, integrate (continuous or sampled), events, log.

It takes plain typed parts (:mod:`quadmanip.sim.spec`); ``quadmanip.simulate(scenario)``
(:func:`quadmanip.scenario.build.simulate`) builds them from a Scenario.

The names below are imported on first use (PEP 562 module ``__getattr__``): importing a
submodule such as :mod:`quadmanip.sim.faults` (which ``quadmanip check`` needs) then
loads neither the integrator nor SciPy's ``integrate``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what mypy and editors see; at run time each comes from _LAZY
    from quadmanip.sim.result import Event, Result
    from quadmanip.sim.simulate import simulate_run
    from quadmanip.sim.spec import FaultSettings, RunSpec, SolverSettings

#: Public name -> the module that defines it (imported on first access).
_LAZY = {
    "Event": "quadmanip.sim.result",
    "Result": "quadmanip.sim.result",
    "simulate_run": "quadmanip.sim.simulate",
    "FaultSettings": "quadmanip.sim.spec",
    "RunSpec": "quadmanip.sim.spec",
    "SolverSettings": "quadmanip.sim.spec",
}

__all__ = ["Event", "FaultSettings", "Result", "RunSpec", "SolverSettings", "simulate_run"]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access and cache the name here."""
    module = _LAZY.get(name)
    if module is None:  # a submodule not yet imported, or a typo
        raise AttributeError(f"module 'quadmanip.sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
