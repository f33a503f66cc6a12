"""Plain, immutable descriptions of an aerial manipulator (Sec. 3 of the paper).

A spec holds only what never changes: masses, inertias, joint axes and origins. The
dynamics are built from it once (see :mod:`quadmanip.model.dynamics`); nothing in the spec
is special-cased for a particular number of joints.

Frames
------
* The quadrotor body frame Σ_b sits at the quadrotor's centre of mass (eq. 7).
* Link ``j``'s frame is its parent's frame (Σ_b for ``j = 1``), translated by
  ``joint.origin``, turned by the fixed ``joint.rotation`` (URDF's joint-origin ``rpy``;
  the identity by default, when ``origin`` and ``axis`` are both in the parent frame) and
  then rotated by ``α_j`` about ``joint.axis`` (in the turned frame). A link's centre of
  mass and inertia are given in its own frame.
* The rotors (:class:`Rotor`) sit at positions in Σ_b; ``Quadrotor.rotors`` empty is the
  paper's '+' quadrotor of eq. (35) (:func:`quadmanip.model.rotors.rotor_layout`).
* A grasped component is a rigid body fixed to the last link's frame (Remark 3.1).
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np

from quadmanip.errors import ModelError, PhysicalConsistencyWarning

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def _vec3(value: object, name: str) -> Vec3:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{name}: expected 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _mat3(value: object, name: str) -> Mat3:
    arr = np.asarray(value, dtype=float)
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{name}: expected a 3x3 matrix or 3 diagonal entries, got {value!r}")
    return (
        (float(arr[0, 0]), float(arr[0, 1]), float(arr[0, 2])),
        (float(arr[1, 0]), float(arr[1, 1]), float(arr[1, 2])),
        (float(arr[2, 0]), float(arr[2, 1]), float(arr[2, 2])),
    )


def inertia_problem(inertia: np.ndarray) -> str | None:
    """Say what is wrong with an inertia tensor, or ``None`` if a rigid body can have it.

    Checks symmetry, positive definiteness, and the triangle inequality of the principal
    moments (I_a + I_b >= I_c for every permutation), which every rigid body satisfies.
    """
    inertia = np.asarray(inertia, dtype=float)
    if not np.allclose(inertia, inertia.T, atol=1e-12):
        return "is not symmetric"
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 0.0:
        return f"is not positive definite (principal moments {np.round(eig, 6).tolist()})"
    a, b, c = np.sort(eig)
    if a + b < c * (1.0 - 1e-9):
        return (
            f"breaks the triangle inequality: principal moments {np.round(eig, 6).tolist()} "
            f"have {a:g} + {b:g} < {c:g}, which no rigid body can have"
        )
    return None


@dataclass(frozen=True)
class RigidBody:
    """Mass, centre of mass (in the owning frame) and inertia about the centre of mass."""

    mass: float
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        object.__setattr__(self, "com", _vec3(self.com, "com"))
        object.__setattr__(self, "inertia", _mat3(self.inertia, "inertia"))
        if not math.isfinite(self.mass) or self.mass <= 0.0:
            raise ModelError(f"mass: must be a positive number of kg, got {self.mass!r}")

    @property
    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia)


IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def rotation_problem(rotation: np.ndarray) -> str | None:
    """Say why a 3x3 matrix is not a rotation (RᵀR = I, det R = +1), or ``None``."""
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9):
        return "is not orthonormal (RᵀR ≠ I)"
    if np.linalg.det(rotation) <= 0.0:
        return "is a reflection (det R = −1), not a rotation"
    return None


@dataclass(frozen=True)
class Joint:
    """A revolute joint: ``origin`` in the parent frame, then the fixed ``rotation``
    (parent ← joint frame, URDF's ``rpy``), then the unit ``axis`` in the joint frame."""

    axis: Vec3
    origin: Vec3 = (0.0, 0.0, 0.0)
    rotation: Mat3 = IDENTITY

    def __post_init__(self) -> None:
        axis = np.array(_vec3(self.axis, "axis"))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise ModelError("axis: a joint axis must be a non-zero vector")
        object.__setattr__(self, "axis", _vec3(axis / norm, "axis"))
        object.__setattr__(self, "origin", _vec3(self.origin, "origin"))
        rotation = _mat3(self.rotation, "rotation")
        problem = rotation_problem(np.array(rotation))
        if problem is not None:
            raise ModelError(f"rotation: {problem}")
        object.__setattr__(self, "rotation", rotation)

    @property
    def turned(self) -> bool:
        """Whether the joint has a fixed rotation (the identity adds no operation)."""
        return self.rotation != IDENTITY


@dataclass(frozen=True)
class Rotor:
    """One rotor (eq. 35, generalised): hub ``position`` in Σ_b, unit thrust ``axis`` in
    Σ_b, ``spin`` the sign of its drag (reaction) torque about ``axis`` and ``drag`` the
    torque per newton of thrust (c), so it adds F·axis and F·(position × axis + spin·c·axis)."""

    position: Vec3
    axis: Vec3 = (0.0, 0.0, 1.0)
    spin: int = 1
    drag: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "rotor.position"))
        axis = np.array(_vec3(self.axis, "rotor.axis"))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise ModelError("rotor.axis: a thrust axis must be a non-zero vector")
        object.__setattr__(self, "axis", _vec3(axis / norm, "rotor.axis"))
        if self.spin not in (1, -1):
            raise ModelError(f"rotor.spin: must be +1 or -1, got {self.spin!r}")
        if not math.isfinite(self.drag) or self.drag < 0.0:
            raise ModelError(f"rotor.drag: must be a non-negative number, got {self.drag!r}")


@dataclass(frozen=True)
class Link:
    """One arm link: the joint that moves it and its rigid body (in the link frame)."""

    joint: Joint
    body: RigidBody
    length: float = 0.0  # for drawing only; the dynamics use ``body``
    name: str = ""
    joint_name: str = field(default="", compare=False)  # a URDF's (``joint_names``)


@dataclass(frozen=True)
class Quadrotor:
    """The flying base: rigid body at Σ_b's origin plus its rotor geometry (eq. 35).

    ``arm_length`` is d (rotor to centre of mass), ``drag_factor`` is c (yaw torque per
    newton of thrust). Thrust limits are per rotor, in newtons; ``None`` means unlimited.
    ``rotors`` gives any layout (:mod:`quadmanip.model.rotors`); empty is the '+' of (35)
    from d and c.
    """

    mass: float
    inertia: Mat3
    arm_length: float
    drag_factor: float = 0.05
    thrust_min: float | None = None
    thrust_max: float | None = None
    rotors: tuple[Rotor, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia", _mat3(self.inertia, "quadrotor.inertia"))
        object.__setattr__(self, "rotors", tuple(self.rotors))
        if not math.isfinite(self.mass) or self.mass <= 0.0:
            raise ModelError(f"quadrotor.mass: must be a positive number of kg, got {self.mass!r}")
        if not math.isfinite(self.arm_length) or self.arm_length <= 0.0:
            raise ModelError(
                f"quadrotor.arm_length: must be a positive length in m, got {self.arm_length!r}"
            )
        if not math.isfinite(self.drag_factor) or self.drag_factor <= 0.0:
            raise ModelError(f"quadrotor.drag_factor: must be positive, got {self.drag_factor!r}")
        lo, hi = self.thrust_min, self.thrust_max
        if lo is not None and hi is not None and lo >= hi:
            raise ModelError(
                f"quadrotor.thrust_min/thrust_max: need thrust_min < thrust_max, got {lo} and {hi}"
            )

    @property
    def body(self) -> RigidBody:
        return RigidBody(self.mass, (0.0, 0.0, 0.0), self.inertia)

    @property
    def n_rotors(self) -> int:
        """How many rotors: len(rotors), or the '+' quadrotor's four."""
        return len(self.rotors) or 4


@dataclass(frozen=True)
class AerialManipulatorSpec:
    """A quadrotor, a serial arm of ``len(links)`` revolute joints and an optional component.

    ``physical_inertia`` decides what happens when an inertia breaks the triangle
    inequality: ``"warn"`` (the paper's preset) or ``"error"`` (strict).
    """

    quadrotor: Quadrotor
    links: tuple[Link, ...]
    component: RigidBody | None = None
    gravity: float = 9.81
    name: str = "custom"
    physical_inertia: str = field(default="error", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        if not math.isfinite(self.gravity) or self.gravity < 0.0:
            raise ModelError(f"gravity: must be a non-negative number, got {self.gravity!r}")
        if self.component is not None and not self.links:
            raise ModelError("component: a component needs at least one link to hold it")
        if self.physical_inertia not in ("warn", "error"):
            raise ModelError("physical_inertia: must be 'warn' or 'error'")
        self.check_inertias()

    def check_inertias(self, strict: bool | None = None) -> None:
        """Raise (or warn, for a non-strict spec) on an inertia no rigid body can have."""
        strict = self.physical_inertia == "error" if strict is None else strict
        named = [("quadrotor.inertia", self.quadrotor.inertia)]
        named += [(f"links[{i}].inertia", link.body.inertia) for i, link in enumerate(self.links)]
        if self.component is not None:
            named.append(("component.inertia", self.component.inertia))
        for name, inertia in named:
            problem = inertia_problem(np.array(inertia))
            if problem is None:
                continue
            if "triangle" in problem and not strict:
                warnings.warn(
                    f"{self.name}: {name} {problem}; kept only to reproduce the paper "
                    "(use AerialManipulator.physical() for a real airframe; strict=True "
                    "makes this an error)",
                    PhysicalConsistencyWarning,
                    stacklevel=_caller_stacklevel(),
                )
            else:
                raise ModelError(f"{name}: {problem}")

    @property
    def n_joints(self) -> int:
        return len(self.links)

    @property
    def n_dof(self) -> int:
        return 6 + len(self.links)

    @property
    def total_mass(self) -> float:
        extra = self.component.mass if self.component is not None else 0.0
        return self.quadrotor.mass + sum(link.body.mass for link in self.links) + extra


_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


def _caller_stacklevel() -> int:
    """The ``stacklevel`` of the nearest caller outside quadmanip, for its caller's warn.

    Frames inside the package and generated code (a dataclass ``__init__`` is
    ``<string>``) are skipped, so the warning names the user's file and line whatever
    path (``AerialManipulator.paper()``, ``presets.paper_spec()``, …) led to it.
    """
    frame = sys._getframe(2)  # the frame of the function that calls warnings.warn's caller
    level = 2
    while frame.f_back is not None:
        code = frame.f_code
        generated = code.co_filename == "<string>" and code.co_name == "__init__"
        if not (code.co_filename.startswith(_PACKAGE_DIR) or generated):
            break
        frame = frame.f_back
        level += 1
    return level


def solid_cylinder(mass: float, length: float, radius: float, com: Vec3) -> RigidBody:
    """A solid cylinder along its frame's z axis: m(3r²+L²)/12 across, m r²/2 along."""
    across = mass * (3.0 * radius**2 + length**2) / 12.0
    along = mass * radius**2 / 2.0
    return RigidBody(mass, com, ((across, 0.0, 0.0), (0.0, across, 0.0), (0.0, 0.0, along)))


def thin_square_plate(mass: float, side: float, normal_axis: int, com: Vec3) -> RigidBody:
    """A thin square plate: m a²/6 about its normal, m a²/12 about in-plane axes."""
    moments = [mass * side**2 / 12.0] * 3
    moments[normal_axis] = mass * side**2 / 6.0
    return RigidBody(mass, com, tuple(np.diag(moments).tolist()))  # type: ignore[arg-type]
