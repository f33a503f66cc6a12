"""quadmanip: teams of aerial manipulators that fly into formation, carry and assemble.

Reproduces and extends "Aerial cooperative transporting and assembling control using
multiple quadrotor-manipulator systems" (Sec. 3 model, Sec. 4 control, Sec. 5 examples).
"""

from quadmanip.errors import QuadmanipInputError
from quadmanip.io.results import load_run
from quadmanip.model import AerialManipulator, AerialManipulatorSpec
from quadmanip.runfolder import write_run
from quadmanip.scenario import Scenario, load_scenario
from quadmanip.scenario.build import controller_for, initial_state_for, plant_for, simulate
from quadmanip.sim import Result
from quadmanip.sim.controller import CompiledPlant, TeamController
from quadmanip.sim.interface import Command, ControllerMemory, Plant, TeamState
from quadmanip.version import __version__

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
