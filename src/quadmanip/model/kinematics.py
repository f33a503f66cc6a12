"""Forward kinematics alone: the world pose of every body of a robot, batched.

:class:`Kinematics` evaluates :func:`quadmanip.model.symbolic.symbolic_bodies` (eqs. 7,
74-75: the frames the Lagrangian is built on) and nothing else, so the clearance of a
run can pose its bodies without building the dynamics (the symbolic M, C, G and their
compiled kernels) that :class:`~quadmanip.model.robot.AerialManipulator` builds. It has
the same ``spec``, ``n_joints``, ``n_dof``, ``body_names`` and ``body_poses`` as the robot,
so :func:`quadmanip.analysis.geometry.skeleton` takes either.
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from quadmanip.model.robot import Batched
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import symbolic_bodies

__all__ = ["Kinematics", "kinematics_for"]


class Kinematics:
    """World origin, centre of mass and rotation of each body of ``spec`` at ``q``."""

    def __init__(self, spec: AerialManipulatorSpec) -> None:
        self.spec = spec
        self.n_dof = spec.n_dof
        self.n_joints = spec.n_joints
        q = ca.SX.sym("q", spec.n_dof)
        self._bodies = symbolic_bodies(spec, q)
        self._q = q

    @cached_property
    def _poses(self) -> Batched:
        outs = []
        for body in self._bodies:
            outs += [body.origin, body.com, ca.vec(body.rotation)]
        return Batched(ca.Function("poses", [self._q], outs), ("q",))

    @property
    def body_names(self) -> list[str]:
        return [b.name for b in self._bodies]

    def body_poses(self, q: ArrayLike) -> dict[str, dict[str, np.ndarray]]:
        """{body: {"origin", "com", "rotation"}} for ``q`` (n_dof,) or (..., n_dof)."""
        outs = self._poses(q)
        poses = {}
        for k, name in enumerate(self.body_names):
            origin, com, rot = outs[3 * k : 3 * k + 3]
            rot = rot.reshape(rot.shape[:-1] + (3, 3), order="F")
            poses[name] = {"origin": origin, "com": com, "rotation": rot}
        return poses


@lru_cache(maxsize=16)
def kinematics_for(spec: AerialManipulatorSpec) -> Kinematics:
    """One :class:`Kinematics` per spec per process."""
    return Kinematics(spec)
