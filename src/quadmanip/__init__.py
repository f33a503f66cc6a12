"""quadmanip: teams of aerial manipulators that fly into formation, carry and assemble.

Reproduces and extends "Aerial cooperative transporting and assembling control using
multiple quadrotor-manipulator systems" (Sec. 3 model, Sec. 4 control, Sec. 5 examples).
"""

from quadmanip.errors import QuadmanipInputError
from quadmanip.model import AerialManipulator, AerialManipulatorSpec

__version__ = "0.1.0"

__all__ = ["AerialManipulator", "AerialManipulatorSpec", "QuadmanipInputError", "__version__"]
