"""quadmanip: teams of aerial manipulators that fly into formation, carry and assemble.

Reproduces and extends "Aerial cooperative transporting and assembling control using
multiple quadrotor-manipulator systems" (Sec. 3 model, Sec. 4 control, Sec. 5 examples).

The names below are imported on first use (PEP 562 module ``__getattr__``), so
``import quadmanip`` and the command line's ``--help`` load none of CasADi, SciPy,
matplotlib or xarray; ``from quadmanip import simulate`` imports what ``simulate`` needs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from quadmanip.errors import QuadmanipInputError
from quadmanip.version import __version__

if TYPE_CHECKING:  # what mypy and editors see; at run time each comes from _LAZY
    from quadmanip.io.results import load_run
    from quadmanip.model import AerialManipulator, AerialManipulatorSpec
    from quadmanip.runfolder import write_run
    from quadmanip.scenario import Scenario, load_scenario
    from quadmanip.scenario.build import controller_for, initial_state_for, plant_for, simulate
    from quadmanip.sim import Result
    from quadmanip.sim.controller import CompiledPlant, TeamController
    from quadmanip.sim.interface import Command, ControllerMemory, Plant, TeamState

#: Public name -> the module that defines it (imported on first access).
_LAZY = {
    "load_run": "quadmanip.io.results",
    "AerialManipulator": "quadmanip.model",
    "AerialManipulatorSpec": "quadmanip.model",
    "write_run": "quadmanip.runfolder",
    "Scenario": "quadmanip.scenario",
    "load_scenario": "quadmanip.scenario",
    "controller_for": "quadmanip.scenario.build",
    "initial_state_for": "quadmanip.scenario.build",
    "plant_for": "quadmanip.scenario.build",
    "simulate": "quadmanip.scenario.build",
    "Result": "quadmanip.sim",
    "CompiledPlant": "quadmanip.sim.controller",
    "TeamController": "quadmanip.sim.controller",
    "Command": "quadmanip.sim.interface",
    "ControllerMemory": "quadmanip.sim.interface",
    "Plant": "quadmanip.sim.interface",
    "TeamState": "quadmanip.sim.interface",
}

__all__ = [
    "AerialManipulator",
    "AerialManipulatorSpec",
    "Command",
    "CompiledPlant",
    "ControllerMemory",
    "Plant",
    "QuadmanipInputError",
    "Result",
    "Scenario",
    "TeamController",
    "TeamState",
    "__version__",
    "controller_for",
    "initial_state_for",
    "load_run",
    "load_scenario",
    "plant_for",
    "simulate",
    "write_run",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access and cache the name here."""
    module = _LAZY.get(name)
    if module is None:  # a submodule (``from quadmanip import registry``) or a typo
        raise AttributeError(f"module 'quadmanip' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
