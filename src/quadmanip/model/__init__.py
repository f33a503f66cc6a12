"""One aerial manipulator: spec, kinematics, dynamics (Sec. 3) and actuation (34)-(35), (70)."""

from quadmanip.model.actuation import RotorLimits, mixer_matrix
from quadmanip.model.robot import AerialManipulator
from quadmanip.model.spec import (
    AerialManipulatorSpec,
    Joint,
    Link,
    Quadrotor,
    RigidBody,
    solid_cylinder,
    thin_square_plate,
)

__all__ = [
    "AerialManipulator",
    "AerialManipulatorSpec",
    "Joint",
    "Link",
    "Quadrotor",
    "RigidBody",
    "RotorLimits",
    "mixer_matrix",
    "solid_cylinder",
    "thin_square_plate",
]
