"""The plant of one agent as CasADi expressions: actuators, generalised force, drag, wind.

The pieces of :mod:`.symbolic`'s closed loop that do not depend on the control law: the
mixer Ω of eq. (35), the generalised force u of eq. (34) from rotor thrusts and joint
torques, q̈ = M⁻¹(u − C q̇ − G) of eq. (22) by an unrolled Cholesky solve, the length of a
faulty kernel's fault input ``f`` and the linear drag Σ_b J_v,bᵀ k_b (w_b − v_b) it drives,
and the wind kernels of the fast path (:func:`wind_functions`: the bodies' centres of
mass, the drag force, the plant under held commands and one RK4 step of it). They are
those of the numpy test oracle term by term (``quadmanip.model.actuation``,
``quadmanip.sim.faults.wind.drag_force``); :mod:`.symbolic` re-exports the public ones.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from quadmanip.model.actuation import quadrotor_mixer
from quadmanip.model.lean import lean_terms
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import (
    sx_euler_rate_matrix,
    sx_rotation_body,
    symbolic_bodies,
)

__all__ = [
    "applied_force",
    "cholesky_solve",
    "drag_generalized_force",
    "fault_input_size",
    "mixer",
    "plant_acceleration",
    "wind_functions",
]


def mixer(spec: AerialManipulatorSpec) -> np.ndarray:
    """Ω of eq. (35) for the spec's rotor layout, as AerialManipulator.mixer."""
    return quadrotor_mixer(spec.quadrotor)


def cholesky_solve(m: ca.SX, b: ca.SX) -> ca.SX:
    """x = M⁻¹ b for a symmetric positive definite M, by an unrolled Cholesky factorisation."""
    n = m.shape[0]
    low = [[ca.SX(0) for _ in range(n)] for _ in range(n)]
    for j in range(n):
        acc = m[j, j]
        for k in range(j):
            acc = acc - low[j][k] * low[j][k]
        low[j][j] = ca.sqrt(acc)
        for i in range(j + 1, n):
            acc = m[i, j]
            for k in range(j):
                acc = acc - low[i][k] * low[j][k]
            low[i][j] = acc / low[j][j]
    y = [ca.SX(0) for _ in range(n)]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc = acc - low[i][k] * y[k]
        y[i] = acc / low[i][i]
    x = [ca.SX(0) for _ in range(n)]
    for i in reversed(range(n)):
        acc = y[i]
        for k in range(i + 1, n):
            acc = acc - low[k][i] * x[k]
        x[i] = acc / low[i][i]
    return ca.vertcat(*x)


def plant_acceleration(
    spec: AerialManipulatorSpec, q: ca.SX, qd: ca.SX, thrust: ca.SX, torque: ca.SX
) -> ca.SX:
    """q̈ of eq. (22) under the rotor thrusts and joint torques actually applied."""
    terms = lean_terms(spec, q, qd)
    return cholesky_solve(terms.mass, applied_force(spec, q, thrust, torque) - terms.bias)


def applied_force(spec: AerialManipulatorSpec, q: ca.SX, thrust: ca.SX, torque: ca.SX) -> ca.SX:
    """u of eq. (34) from rotor thrusts and joint torques (actuation.generalized_force)."""
    rot = sx_rotation_body(q[3], q[4], q[5])
    qm = sx_euler_rate_matrix(q[3], q[4])
    wrench = ca.DM(mixer(spec)) @ thrust
    return ca.vertcat(rot @ wrench[0:3], qm.T @ wrench[3:6], torque)


def fault_input_size(spec: AerialManipulatorSpec) -> int:
    """Length of a faulty kernel's ``f``: noise (9), alive (1), wind (3 nb), drag (nb)."""
    nb = 1 + spec.n_joints + (1 if spec.component is not None else 0)
    return 10 + 4 * nb


def drag_generalized_force(
    spec: AerialManipulatorSpec, q: ca.SX, qd: ca.SX, wind: ca.SX, drag: ca.SX
) -> ca.SX:
    """Σ_b J_v,bᵀ k_b (w_b − J_v,b q̇): linear drag on every body's centre of mass, with
    w_b the wind at that centre (quadmanip.sim.faults.wind.drag_force)."""
    out = ca.SX.zeros(spec.n_dof)
    for b, body in enumerate(symbolic_bodies(spec, q)):
        jv = ca.jacobian(body.com, q)
        out += jv.T @ (drag[b] * (wind[3 * b : 3 * b + 3] - jv @ qd))
    return out


def wind_functions(spec: AerialManipulatorSpec) -> tuple[ca.Function, ...]:
    """(coms, drag, plant, step) for wind in the fast path (nb bodies, k = n_dof):

    cl_coms(q) -> the bodies' centres of mass (3 nb), where the wind is evaluated;
    cl_drag(q, q̇, wind, drag) -> Σ_b J_v,bᵀ k_b (w_b − v_b) (k);
    cl_plant_wind(x, thrust, torque, wind, drag) -> ẋ = [q̇, q̈] of the plant under held
    commands and the drag (a sampled run's RK4 stage, integrate.run_sampled);
    cl_step_wind(x, thrust, torque, h, stages, drag) -> one such RK4 step when the wind is
    the same at every body (no turbulence): ``stages`` = w at t, t + h/2 and t + h (9).
    """
    k, p = spec.n_dof, spec.n_joints
    nb = (fault_input_size(spec) - 10) // 4
    q, qd = ca.SX.sym("q", k), ca.SX.sym("qd", k)
    wind, drag = ca.SX.sym("wind", 3 * nb), ca.SX.sym("drag", nb)
    x = ca.SX.sym("x", 2 * k)
    thrust, torque = ca.SX.sym("thrust", spec.quadrotor.n_rotors), ca.SX.sym("torque", p)
    opts = {"cse": True}
    coms = ca.Function(
        "cl_coms",
        [q],
        [ca.vertcat(*[b.com for b in symbolic_bodies(spec, q)])],
        ["q"],
        ["coms"],
        opts,
    )
    force = ca.Function(
        "cl_drag",
        [q, qd, wind, drag],
        [drag_generalized_force(spec, q, qd, wind, drag)],
        ["q", "qd", "wind", "drag"],
        ["force"],
        opts,
    )
    xq, xv = x[:k], x[k:]
    terms = lean_terms(spec, xq, xv)
    u = applied_force(spec, xq, thrust, torque) + drag_generalized_force(spec, xq, xv, wind, drag)
    plant = ca.Function(
        "cl_plant_wind",
        [x, thrust, torque, wind, drag],
        [ca.vertcat(xv, cholesky_solve(terms.mass, u - terms.bias))],
        ["x", "thrust", "torque", "wind", "drag"],
        ["xdot"],
        opts,
    )
    h, stages = ca.SX.sym("h"), ca.SX.sym("stages", 9)
    at = [ca.repmat(stages[3 * i : 3 * i + 3], nb, 1) for i in range(3)]  # t, t + h/2, t + h
    k1 = plant(x, thrust, torque, at[0], drag)
    k2 = plant(x + 0.5 * h * k1, thrust, torque, at[1], drag)
    k3 = plant(x + 0.5 * h * k2, thrust, torque, at[1], drag)
    k4 = plant(x + h * k3, thrust, torque, at[2], drag)
    step = ca.Function(
        "cl_step_wind",
        [x, thrust, torque, h, stages, drag],
        [x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)],
        ["x", "thrust", "torque", "h", "stages", "drag"],
        ["x_next"],
        opts,
    )
    return coms, force, plant, step
