"""`AerialManipulator`: one robot's dynamics, evaluated for one state or a batch of agents.

Every method takes ``q`` of shape ``(n_dof,)`` or ``(n, n_dof)`` (agents on the leading
axis) and returns arrays with the same leading shape; the other arguments (q̇, u, rotor
thrusts, joint torques) likewise, broadcast against ``q`` over the leading axes. The CasADi
functions are built once per spec; batches go through ``Function.map`` so no Python loop
runs over agents.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.model import presets
from quadmanip.model.actuation import (
    RotorLimits,
    allocate,
    allocate_bounded,
    allocation_matrix,
    generalized_force,
    quadrotor_mixer,
)
from quadmanip.model.compiled import compile_function
from quadmanip.model.shapes import broadcast_leading, check_last_axis
from quadmanip.model.spec import AerialManipulatorSpec, Rotor
from quadmanip.model.symbolic import build_symbolic_model
from quadmanip.model.urdf import spec_from_urdf

ArrayLike = Any


class Batched:
    """A CasADi function of column vectors, called on ``(k,)`` or ``(..., k)`` numpy rows.

    CasADi stores matrices column-major, so a C-ordered ``(n, k)`` array is exactly the
    ``(k, n)`` input of ``Function.map(n)``, and an output block of shape ``(r, c)`` per
    agent lands in a C-ordered ``(n, c, r)`` array. CasADi reads and writes those numpy
    buffers directly (``Function.buffer``): no copies or conversions per call. Inputs are
    broadcast over their leading axes (one state against a batch), and every output gets
    the inputs' leading shape. ``names`` name the inputs in shape errors.
    """

    def __init__(self, fun: ca.Function, names: tuple[str, ...] | None = None) -> None:
        self.fun = fun
        self.names = names or tuple(f"argument {k + 1}" for k in range(fun.n_in()))
        self._buffers: dict[int, tuple[Any, Any]] = {}
        self._shapes = [fun.size_out(k) for k in range(fun.n_out())]
        self._sizes = [fun.numel_in(k) for k in range(fun.n_in())]

    def _buffer(self, n: int) -> tuple[Any, Any]:
        if n not in self._buffers:
            mapped = self.fun if n == 1 else self.fun.map(n)
            self._buffers[n] = mapped.buffer()
        return self._buffers[n]

    def _rows(self, args: tuple[Any, ...]) -> tuple[tuple[int, ...], list[np.ndarray]]:
        """The common leading shape and each input as C-ordered ``(n, k)`` rows."""
        arrays = [np.asarray(a, dtype=float) for a in args]
        for name, size, a in zip(self.names, self._sizes, arrays, strict=True):
            check_last_axis(a, size, name)
        leads = [a.shape[:-1] for a in arrays]
        lead = leads[0]
        if any(other != lead for other in leads[1:]):
            lead = broadcast_leading(arrays, self.names)
            arrays = [np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays]
        rows = [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in arrays]
        return lead, rows

    def __call__(self, *args: ArrayLike) -> list[np.ndarray]:
        lead, rows = self._rows(args)
        n = rows[0].shape[0]
        outs = [np.empty((n, c, r)) for (r, c) in self._shapes]
        if n:
            buf, trigger = self._buffer(n)
            for k, row in enumerate(rows):
                buf.set_arg(k, memoryview(row))  # type: ignore[arg-type]
            for k, out in enumerate(outs):
                buf.set_res(k, memoryview(out))  # type: ignore[arg-type]
            trigger()
        results = []
        for (r, c), out in zip(self._shapes, outs, strict=True):
            if c == 1 and r == 1:  # a scalar (K, U): shape () per agent, (n,) for a batch
                arr = out[:, 0, 0]
            elif c == 1:
                arr = out[:, 0, :]
            else:
                arr = out.transpose(0, 2, 1)
            results.append(arr.reshape(lead + arr.shape[1:]))
        return results


class AerialManipulator:
    """A quadrotor with a p-joint arm (and optional component): M, C, G of eqs. (22)-(32).

    ``q = [x, y, z, φ, θ, ψ, α1 … αp]``. Use :meth:`paper` for Table 1's robot.
    """

    def __init__(self, spec: AerialManipulatorSpec) -> None:
        self.spec = spec
        self.n_dof = spec.n_dof
        self.n_joints = spec.n_joints
        self.n_rotors = spec.quadrotor.n_rotors
        self.mixer = quadrotor_mixer(spec.quadrotor)
        self.mixer_pinv = allocation_matrix(spec.quadrotor)
        self.rotor_limits = RotorLimits(spec.quadrotor.thrust_min, spec.quadrotor.thrust_max)
        sym = build_symbolic_model(spec)
        self._sym = sym
        q, qd = sym.q, sym.qd
        opts = {"cse": True}
        terms = ca.Function("terms", [q, qd], [sym.mass_matrix, sym.coriolis, sym.gravity], opts)
        state = ("q", "qd")
        self._terms = Batched(compile_function(terms, robot=spec.name), state)
        self._mass = Batched(ca.Function("mass", [q], [sym.mass_matrix], opts), ("q",))
        self._gravity = Batched(ca.Function("gravity", [q], [sym.gravity], opts), ("q",))
        energy = ca.Function("energy", [q, qd], [sym.kinetic, sym.potential], opts)
        self._energy = Batched(energy, state)
        self._coriolis = Batched(ca.Function("coriolis", [q, qd], [sym.coriolis], opts), state)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def paper(cls, component: bool = False, strict: bool = False) -> AerialManipulator:
        """Table 1's robot (warns: its quadrotor inertia is impossible; strict: error)."""
        return cls(presets.paper_spec(component=component, strict=strict))

    @classmethod
    def physical(cls, component: bool = False) -> AerialManipulator:
        """The paper's arm on a physically consistent 1 kg quadrotor, rotors 0..10 N."""
        return cls(presets.physical_spec(component=component))

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        rotors: str | tuple[Rotor, ...] = "+",
        arm_length: float | None = None,
        drag_factor: float = 0.05,
        component: str | None = None,
        thrust_min: float | None = None,
        thrust_max: float | None = None,
        gravity: float = presets.GRAVITY,
        name: str | None = None,
        physical_inertia: str = "error",
    ) -> AerialManipulator:
        """The robot of a URDF file (root link = the flying base, a chain of revolute
        joints); see :func:`quadmanip.model.urdf.spec_from_urdf` for the arguments.

        Raises :class:`~quadmanip.errors.QuadmanipInputError` naming the element at fault.
        """
        return cls(
            spec_from_urdf(
                path,
                rotors=rotors,
                arm_length=arm_length,
                drag_factor=drag_factor,
                component=component,
                thrust_min=thrust_min,
                thrust_max=thrust_max,
                gravity=gravity,
                name=name,
                physical_inertia=physical_inertia,
            )
        )

    @property
    def joint_names(self) -> list[str]:
        """The arm's joints in chain order (a URDF's joint names; link names otherwise)."""
        return [
            link.joint_name or link.name or f"joint{j + 1}"
            for j, link in enumerate(self.spec.links)
        ]

    def __repr__(self) -> str:
        return f"AerialManipulator({self.spec.name!r}, n_dof={self.n_dof})"

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """M(q) of eq. (23)-(24), from the kinetic energy of every body."""
        return self._mass(q)[0]

    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """C(q, q̇) from the Christoffel symbols of eq. (31)."""
        return self._coriolis(q, qd)[0]

    def gravity_vector(self, q: ArrayLike) -> np.ndarray:
        """G(q) = ∂U/∂q, eq. (32)."""
        return self._gravity(q)[0]

    def dynamics_terms(self, q: ArrayLike, qd: ArrayLike) -> tuple[np.ndarray, ...]:
        """(M, C, G) in one evaluation."""
        m, c, g = self._terms(q, qd)
        return m, c, g

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, u: ArrayLike) -> np.ndarray:
        """q̈ = M⁻¹ (u − C q̇ − G), eq. (22); ``u`` the generalised force of eq. (34)."""
        u = self._vector(u, self.n_dof, "u")
        qd = np.asarray(qd, dtype=float)
        m, c, g = self._terms(q, qd)
        broadcast_leading([g, u], ["q", "u"])
        rhs = u - np.einsum("...ij,...j->...i", c, qd) - g
        return np.linalg.solve(m, rhs[..., None])[..., 0]

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """K of eq. (16), summed body by body."""
        return self._energy(q, qd)[0]

    def potential_energy(self, q: ArrayLike) -> np.ndarray:
        """U of eq. (19)."""
        q = self._vector(q, self.n_dof, "q")
        return self._energy(q, np.zeros_like(q))[1]

    # ----------------------------------------------------------------- actuation
    def generalized_force(
        self, q: ArrayLike, rotor_thrusts: ArrayLike, joint_torques: ArrayLike
    ) -> np.ndarray:
        """Eq. (34): u (shape ``(n_dof,)`` or ``(n, n_dof)``) from the N rotor thrusts
        (N; four for the '+' quadrotor) and the p joint torques (N·m)."""
        return generalized_force(
            self._vector(q, self.n_dof, "q"),
            self._vector(rotor_thrusts, self.n_rotors, "rotor_thrusts"),
            self._vector(joint_torques, self.n_joints, "joint_torques"),
            self.mixer,
        )

    def allocate(self, q: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (70): (rotor_thrusts, joint_torques) that realise u as closely as possible.

        ``u`` is the generalised force of eq. (34) in the coordinates of ``q``: N on x, y,
        z (world frame), N·m conjugate to φ, θ, ψ and to each joint angle.
        """
        q = self._vector(q, self.n_dof, "q")
        return allocate(q, self._vector(u, self.n_dof, "u"), self.mixer_pinv)

    def allocate_bounded(self, q: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (70) within the rotor limits: the bounded least-squares thrusts (scipy's
        ``lsq_linear``); equal to :meth:`allocate` where that is inside the limits."""
        q = self._vector(q, self.n_dof, "q")
        u = self._vector(u, self.n_dof, "u")
        return allocate_bounded(q, u, self.mixer, self.rotor_limits)

    def hover_thrusts(self, q: ArrayLike | None = None) -> np.ndarray:
        """Rotor thrusts (N) that hold the robot still at ``q``: the allocation of u = G(q).

        ``q`` of shape ``(n_dof,)`` or ``(n, n_dof)``; default the level robot with the arm
        hanging (q = 0). Exact at a level attitude (φ = θ = 0, any position, yaw and
        joints: the thrusts also balance the arm's gravity torque on the airframe, while
        the joints hold G_α themselves); for a tilted ``q`` it is the nearest the rotors
        can do, as everywhere in (70).
        """
        q = np.zeros(self.n_dof) if q is None else self._vector(q, self.n_dof, "q")
        thrusts, _ = self.allocate(q, self.gravity_vector(q))
        return thrusts

    @staticmethod
    def _vector(value: ArrayLike, size: int, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        check_last_axis(array, size, name)
        return array

    # ----------------------------------------------------------------- blocks
    @cached_property
    def block_slices(self) -> tuple[slice, slice, slice]:
        """Index ranges of p (3), φ (3) and α (p) in q, as in eq. (33)."""
        return slice(0, 3), slice(3, 6), slice(6, self.n_dof)

    def blocks(self, matrix: ArrayLike) -> dict[str, np.ndarray]:
        """Split M or C (``(n_dof, n_dof)`` or ``(n, n_dof, n_dof)``) into M11 … M33 of
        eq. (33) (keys '11', '12', …)."""
        matrix = np.asarray(matrix, dtype=float)
        if matrix.ndim < 2 or matrix.shape[-2:] != (self.n_dof, self.n_dof):
            raise QuadmanipInputError(
                f"matrix: expected shape ({self.n_dof}, {self.n_dof}) or "
                f"(n, {self.n_dof}, {self.n_dof}) (M or C), got {matrix.shape}"
            )
        s = self.block_slices
        return {f"{i + 1}{j + 1}": matrix[..., s[i], s[j]] for i in range(3) for j in range(3)}

    # ----------------------------------------------------------------- geometry
    @property
    def body_names(self) -> list[str]:
        from quadmanip.model.kinematics import kinematics_for  # it builds on Batched, here

        return kinematics_for(self.spec).body_names

    def body_poses(self, q: ArrayLike) -> dict[str, dict[str, np.ndarray]]:
        """World origin, centre of mass and rotation of every body (for figures), from the
        kinematics alone (:mod:`quadmanip.model.kinematics`)."""
        from quadmanip.model.kinematics import kinematics_for

        return kinematics_for(self.spec).body_poses(q)
