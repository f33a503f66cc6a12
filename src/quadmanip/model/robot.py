"""`AerialManipulator`: one robot's dynamics, evaluated for one state or a batch of agents.

Every method takes ``q`` of shape ``(n_dof,)`` or ``(n, n_dof)`` (agents on the leading
axis) and returns arrays with the same leading shape. The CasADi functions are built once
per spec; batches go through ``Function.map`` so no Python loop runs over agents.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.model import presets
from quadmanip.model.actuation import (
    RotorLimits,
    allocate,
    generalized_force,
    mixer_matrix,
)
from quadmanip.model.compiled import compile_function
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import build_symbolic_model

ArrayLike = Any


class _Batched:
    """A CasADi function of column vectors, called on ``(n, k)`` numpy rows.

    CasADi stores matrices column-major, so a C-ordered ``(n, k)`` array is exactly the
    ``(k, n)`` input of ``Function.map(n)``, and an output block of shape ``(r, c)`` per
    agent lands in a C-ordered ``(n, c, r)`` array. CasADi reads and writes those numpy
    buffers directly (``Function.buffer``): no copies or conversions per call.
    """

    def __init__(self, fun: ca.Function) -> None:
        self.fun = fun
        self._buffers: dict[int, tuple[Any, Any]] = {}
        self._shapes = [fun.size_out(k) for k in range(fun.n_out())]

    def _buffer(self, n: int) -> tuple[Any, Any]:
        if n not in self._buffers:
            mapped = self.fun if n == 1 else self.fun.map(n)
            self._buffers[n] = mapped.buffer()
        return self._buffers[n]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        arrays = [np.asarray(a, dtype=float) for a in args]
        single = arrays[0].ndim == 1
        rows = [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in arrays]
        n = rows[0].shape[0]
        buf, trigger = self._buffer(n)
        for k, row in enumerate(rows):
            buf.set_arg(k, memoryview(row))  # type: ignore[arg-type]
        outs = [np.empty((n, c, r)) for (r, c) in self._shapes]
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
            results.append(arr[0] if single else arr)
        return results


class AerialManipulator:
    """A quadrotor with a p-joint arm (and optional component): M, C, G of eqs. (22)-(32).

    ``q = [x, y, z, φ, θ, ψ, α1 … αp]``. Use :meth:`paper` for Table 1's robot.
    """

    def __init__(self, spec: AerialManipulatorSpec) -> None:
        self.spec = spec
        self.n_dof = spec.n_dof
        self.n_joints = spec.n_joints
        self.mixer = mixer_matrix(spec.quadrotor.arm_length, spec.quadrotor.drag_factor)
        self.mixer_pinv = np.linalg.pinv(self.mixer)
        self.rotor_limits = RotorLimits(spec.quadrotor.thrust_min, spec.quadrotor.thrust_max)
        sym = build_symbolic_model(spec)
        self._sym = sym
        q, qd = sym.q, sym.qd
        opts = {"cse": True}
        terms = ca.Function("terms", [q, qd], [sym.mass_matrix, sym.coriolis, sym.gravity], opts)
        self._terms = _Batched(compile_function(terms))
        self._mass = _Batched(ca.Function("mass", [q], [sym.mass_matrix], opts))
        self._gravity = _Batched(ca.Function("gravity", [q], [sym.gravity], opts))
        self._energy = _Batched(ca.Function("energy", [q, qd], [sym.kinetic, sym.potential], opts))
        self._coriolis = _Batched(ca.Function("coriolis", [q, qd], [sym.coriolis], opts))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def paper(cls, component: bool = False, strict: bool = False) -> AerialManipulator:
        """Table 1's robot (warns: its quadrotor inertia is impossible; strict: error)."""
        return cls(presets.paper_spec(component=component, strict=strict))

    @classmethod
    def physical(cls, component: bool = False) -> AerialManipulator:
        """The paper's arm on a physically consistent 1 kg quadrotor, rotors 0..10 N."""
        return cls(presets.physical_spec(component=component))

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
        """q̈ = M⁻¹ (u − C q̇ − G), eq. (22)."""
        m, c, g = self._terms(q, qd)
        rhs = np.asarray(u, dtype=float) - np.einsum("...ij,...j->...i", c, qd) - g
        return np.linalg.solve(m, rhs[..., None])[..., 0]

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """K of eq. (16), summed body by body."""
        return self._energy(q, qd)[0]

    def potential_energy(self, q: ArrayLike) -> np.ndarray:
        """U of eq. (19)."""
        q = np.asarray(q, dtype=float)
        return self._energy(q, np.zeros_like(q))[1]

    # ----------------------------------------------------------------- actuation
    def generalized_force(
        self, q: ArrayLike, rotor_thrusts: ArrayLike, joint_torques: ArrayLike
    ) -> np.ndarray:
        """Eq. (34): u from the four rotor thrusts and the p joint torques."""
        return generalized_force(q, rotor_thrusts, joint_torques, self.mixer)

    def allocate(self, q: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (70): (rotor_thrusts, joint_torques) that realise u as closely as possible."""
        return allocate(q, u, self.mixer_pinv)

    def hover_thrusts(self) -> np.ndarray:
        """Rotor thrusts that hold the robot level with the arm hanging (α = 0)."""
        q = np.zeros(self.n_dof)
        thrusts, _ = self.allocate(q, self.gravity_vector(q))
        return thrusts

    # ----------------------------------------------------------------- blocks
    @cached_property
    def block_slices(self) -> tuple[slice, slice, slice]:
        """Index ranges of p (3), φ (3) and α (p) in q, as in eq. (33)."""
        return slice(0, 3), slice(3, 6), slice(6, self.n_dof)

    def blocks(self, matrix: np.ndarray) -> dict[str, np.ndarray]:
        """Split M or C into M11 … M33 of eq. (33) (keys '11', '12', …)."""
        s = self.block_slices
        return {f"{i + 1}{j + 1}": matrix[..., s[i], s[j]] for i in range(3) for j in range(3)}

    # ----------------------------------------------------------------- geometry
    @cached_property
    def _poses(self) -> _Batched:
        sym = self._sym
        outs = []
        for body in sym.bodies:
            outs += [body.origin, body.com, ca.vec(body.rotation)]
        return _Batched(ca.Function("poses", [sym.q], outs))

    @property
    def body_names(self) -> list[str]:
        return [b.name for b in self._sym.bodies]

    def body_poses(self, q: ArrayLike) -> dict[str, dict[str, np.ndarray]]:
        """World origin, centre of mass and rotation of every body (for figures)."""
        outs = self._poses(q)
        poses = {}
        for k, name in enumerate(self.body_names):
            origin, com, rot = outs[3 * k : 3 * k + 3]
            rot = rot.reshape(rot.shape[:-1] + (3, 3), order="F")
            poses[name] = {"origin": origin, "com": com, "rotation": rot}
        return poses
