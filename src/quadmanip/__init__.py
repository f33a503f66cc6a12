"""quadmanip: teams of aerial manipulators that fly into formation, carry and assemble.

Reproduces and extends "Aerial cooperative transporting and assembling control using
multiple quadrotor-manipulator systems" (Sec. 3 model, Sec. 4 control, Sec. 5 examples).
"""

from quadmanip.errors import QuadmanipInputError
from quadmanip.io.results import load_run
from quadmanip.model import AerialManipulator, AerialManipulatorSpec
from quadmanip.runfolder import write_run
from quadmanip.scenario import Scenario, load_scenario
from quadmanip.sim import Result, simulate
from quadmanip.version import __version__

__all__ = [
    "AerialManipulator",
    "AerialManipulatorSpec",
    "QuadmanipInputError",
    "Result",
    "Scenario",
    "__version__",
    "load_run",
    "load_scenario",
    "simulate",
    "write_run",
]
