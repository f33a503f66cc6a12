"""The per-agent closed loop as CasADi expressions: model + the three laws + actuators.

Everything one agent computes from its own state and the messages it receives is written
once, symbolically, for one agent; the cross-agent sums (the Laplacian consensus terms,
the avoidance gradient and the K²_α arm coupling) come in as one input vector ``w`` per
agent and are computed outside, sparsely, for the whole team (:mod:`.team`).

The formulas are those of the reference path, term by term and in the same order:
``quadmanip.control.scheme.DistributedController`` (simplified law (76)-(78)),
``quadmanip.model.actuation.allocate`` (70) with the rotor and joint limits of
``quadmanip.sim.plant.Actuators``, ``generalized_force`` (34), and q̈ = M⁻¹(u − C q̇ − G)
(22). Only the evaluation order of floating-point sums differs, so the two paths agree
to round-off (tests/integration/test_fast_path.py).

Inputs of the functions built here (one agent):

* ``q``, ``qd`` (k = 6 + p each), ``z`` (3): the filter state of φ_d (continuous runs) or
  the previous sample's φ_d (sampled runs);
* ``w`` (3 + p): [−Σ_j ∂V_ij/∂p_i − s·(L_A(p − δ))_i − (L_B ṗ)_i ; K²_α ⊙ Σ_j a_ij s_α,j];
* ``ref`` (2p): [α_d(t), α̇_d(t)];
* ``par``: the gains and limits, see :func:`parameter_vector`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from quadmanip.model.actuation import mixer_matrix
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import (
    sx_axis_angle,
    sx_euler_rate_matrix,
    sx_rotation_body,
    symbolic_bodies,
)

#: Parameter layout: name -> length as a function of p (number of joints).
PARAMETERS = (
    ("k_p", 3), ("k_phi", 3), ("lambda_phi", 3), ("k_alpha1", -1), ("lambda_alpha", -1),
    ("feedforward", 1), ("rate_on", 1), ("memory_time", 1),
    ("thrust_low", 1), ("thrust_high", 1), ("torque_limit", 1),
)


def parameter_size(p: int) -> int:
    return sum(p if size < 0 else size for _, size in PARAMETERS)


def parameter_vector(p: int, **values: object) -> np.ndarray:
    """The ``par`` input from named values (gains as arrays; limits ±inf when absent)."""
    out = []
    for name, size in PARAMETERS:
        length = p if size < 0 else size
        value = np.broadcast_to(np.asarray(values[name], dtype=float), (length,))
        out.append(value)
    return np.concatenate(out) if out else np.zeros(0)


def _split_parameters(par: ca.SX, p: int) -> dict[str, ca.SX]:
    out: dict[str, ca.SX] = {}
    k = 0
    for name, size in PARAMETERS:
        length = p if size < 0 else size
        out[name] = par[k : k + length]
        k += length
    return out


def _mixer(spec: AerialManipulatorSpec) -> np.ndarray:
    """Ω of eq. (35), as AerialManipulator.mixer (its pseudo-inverse by np.linalg.pinv too)."""
    return mixer_matrix(spec.quadrotor.arm_length, spec.quadrotor.drag_factor)


def _cholesky_solve(m: ca.SX, b: ca.SX) -> ca.SX:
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


@dataclass
class LeanTerms:
    """M, C (Christoffel, eq. 31), G and the bias C q̇ + G of one agent, as CasADi SX."""

    mass: ca.SX
    coriolis: ca.SX
    gravity: ca.SX
    bias: ca.SX


def lean_terms(spec: AerialManipulatorSpec, q: ca.SX, qd: ca.SX) -> LeanTerms:
    """The same M, C, G as :func:`quadmanip.model.symbolic.build_symbolic_model`, cheaper.

    Mathematically identical, fewer operations (about 3.3k instead of 7.7k for M, C, G):

    * body angular velocities by the chain rule ω_child = R_jointᵀ ω_parent + a α̇ with
      ω_quad = Q φ̇ (eq. 3, errata 2), instead of differentiating R_bᵀ Ṙ_b symbolically;
    * M does not depend on p, and yaw enters only through the rows and columns of p:
      with com_b = p + Rz(ψ) f_b(φ, θ, α), J_v = Rz [Rzᵀ, J⁰] so M = Tᵀ M⁰ T with
      T = blockdiag(Rz(ψ)ᵀ, I) and M⁰ the mass matrix at p = 0, ψ = 0;
    * the Christoffel sums c_ij = ½ Σ_k (∂_k m_ij + ∂_j m_ik − ∂_i m_jk) q̇_k from one
      sparse Jacobian of M, skipping the structural zeros;
    * the bias C q̇ + G by Kane's equations, Σ_b m J_vᵀ(J̇_v q̇ + g e3) + J_ωᵀ(I J̇_ω q̇ +
      ω × I ω), which needs no C at all (used by the plant).
    """
    n = spec.n_dof
    bodies = symbolic_bodies(spec, q)
    qm = sx_euler_rate_matrix(q[3], q[4])
    jac_w = [ca.horzcat(ca.SX.zeros(3, 3), qm, ca.SX.zeros(3, n - 6))]
    for j, link in enumerate(spec.links):
        rj = sx_axis_angle(np.array(link.joint.axis), q[6 + j])
        col = ca.SX.zeros(3, n)
        col[:, 6 + j] = ca.DM(link.joint.axis)
        jac_w.append(rj.T @ jac_w[-1] + col)
    if spec.component is not None:
        jac_w.append(jac_w[-1])  # rigidly held by the last link
    frame = ca.vertcat(q[0], q[1], q[2], q[5])
    mass0 = ca.SX.zeros(n, n)
    potential = ca.SX(0)
    bias = ca.SX.zeros(n)
    gravity_dir = ca.DM([0.0, 0.0, spec.gravity])
    for body, jw in zip(bodies, jac_w, strict=True):
        jv = ca.jacobian(body.com, q)
        jv0 = ca.substitute(jv, frame, ca.DM.zeros(4))
        inertia = ca.DM(body.inertia)
        mass0 += body.mass * (jv0.T @ jv0) + jw.T @ inertia @ jw
        potential += body.mass * spec.gravity * body.com[2]
        vel = jv @ qd
        acc = ca.jtimes(vel, q, qd)
        omega = jw @ qd
        omega_dot = ca.jtimes(omega, q, qd)
        bias += body.mass * (jv.T @ (acc + gravity_dir)) + jw.T @ (
            inertia @ omega_dot + ca.cross(omega, inertia @ omega)
        )
    rz = sx_axis_angle(np.array([0.0, 0.0, 1.0]), q[5])
    t = ca.diagcat(rz.T, ca.SX.eye(n - 3))
    mass = t.T @ mass0 @ t
    dm = ca.jacobian(ca.vec(mass), q)  # dm[i + n j, k] = ∂m_ij/∂q_k
    cor = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            acc_ij = ca.SX(0)
            for k in range(n):
                term = dm[i + n * j, k] + dm[i + n * k, j] - dm[j + n * k, i]
                if not term.is_zero():
                    acc_ij = acc_ij + term * qd[k]
            cor[i, j] = 0.5 * acc_ij
    gravity = ca.gradient(potential, q)
    return LeanTerms(mass, cor, gravity, bias)


@dataclass
class ClosedLoopSymbols:
    """Symbols and expressions of one agent's closed loop."""

    q: ca.SX
    qd: ca.SX
    z: ca.SX
    w: ca.SX
    ref: ca.SX
    par: ca.SX
    euler_desired: ca.SX
    thrust_raw: ca.SX
    thrust: ca.SX
    torque_raw: ca.SX
    torque: ca.SX
    qdd: ca.SX
    u: ca.SX  # desired generalised force [u_f; u_τ; u_α] before allocation
    f: ca.SX | None = None  # a faulty kernel's fault input (closed_loop_symbols)


def _desired_attitude(force: ca.SX, yaw: ca.SX) -> ca.SX:
    """quadmanip.control.attitude.desired_attitude for one agent."""
    ux, uy, uz = force[0], force[1], force[2]
    norm = ca.sqrt(ux * ux + uy * uy + uz * uz)
    cp, sp = ca.cos(yaw), ca.sin(yaw)
    safe = ca.if_else(norm > 0, norm, 1.0)
    theta_d = ca.asin(ca.fmin(ca.fmax((ux * cp + uy * sp) / safe, -1.0), 1.0))
    phi_d = ca.atan2(ux * sp - uy * cp, uz)
    return ca.vertcat(phi_d, theta_d, 0.0)


def plant_acceleration(
    spec: AerialManipulatorSpec, q: ca.SX, qd: ca.SX, thrust: ca.SX, torque: ca.SX
) -> ca.SX:
    """q̈ of eq. (22) under the rotor thrusts and joint torques actually applied."""
    terms = lean_terms(spec, q, qd)
    return _cholesky_solve(terms.mass, _applied_force(spec, q, thrust, torque) - terms.bias)


def _applied_force(spec: AerialManipulatorSpec, q: ca.SX, thrust: ca.SX, torque: ca.SX) -> ca.SX:
    """u of eq. (34) from rotor thrusts and joint torques (actuation.generalized_force)."""
    rot = sx_rotation_body(q[3], q[4], q[5])
    qm = sx_euler_rate_matrix(q[3], q[4])
    wrench = ca.DM(_mixer(spec)) @ thrust
    return ca.vertcat(rot @ wrench[0:3], qm.T @ wrench[3:6], torque)


def fault_input_size(spec: AerialManipulatorSpec) -> int:
    """Length of a faulty kernel's ``f``: noise (9), alive (1), wind (3 nb), drag (nb)."""
    nb = 1 + spec.n_joints + (1 if spec.component is not None else 0)
    return 10 + 4 * nb


def drag_generalized_force(spec: AerialManipulatorSpec, q: ca.SX, qd: ca.SX, wind: ca.SX,
                           drag: ca.SX) -> ca.SX:
    """Σ_b J_v,bᵀ k_b (w_b − J_v,b q̇): linear drag on every body's centre of mass, with
    w_b the wind at that centre (quadmanip.sim.faults.wind.drag_force)."""
    out = ca.SX.zeros(spec.n_dof)
    for b, body in enumerate(symbolic_bodies(spec, q)):
        jv = ca.jacobian(body.com, q)
        out += jv.T @ (drag[b] * (wind[3 * b : 3 * b + 3] - jv @ qd))
    return out


def closed_loop_symbols(spec: AerialManipulatorSpec, faulty: bool = False,
                        sensed: bool = False) -> ClosedLoopSymbols:
    """One agent's controller, actuators and plant (the simplified law (76)-(78)).

    ``faulty`` adds the input ``f`` = [e (9), alive, wind (3 nb), drag (nb)]: the rotor
    thrusts and joint torques are multiplied by ``alive`` (0: a falling agent), and the
    drag Σ_b J_v,bᵀ k_b (w_b − v_b) enters the plant. With ``sensed`` the controller (its
    model terms, laws and allocation) sees q + [e_p, e_φ, 0], q̇ + [e_ṗ, 0] and the plant
    the true state; without, e is not used.
    """
    k = spec.n_dof
    p = spec.n_joints
    q_true = ca.SX.sym("q", k)
    qd_true = ca.SX.sym("qd", k)
    z = ca.SX.sym("z", 3)
    w = ca.SX.sym("w", 3 + p)
    ref = ca.SX.sym("ref", 2 * p)
    par = ca.SX.sym("par", parameter_size(p))
    f = ca.SX.sym("f", fault_input_size(spec)) if faulty else None
    g = _split_parameters(par, p)
    q, qd = q_true, qd_true  # what the controller sees (own symbols when it is sensed)
    if f is not None and sensed:
        q, qd = ca.SX.sym("qc", k), ca.SX.sym("qdc", k)
    terms = lean_terms(spec, q, qd)
    mass, cor, grav = terms.mass, terms.coriolis, terms.gravity
    ps, fs, js = slice(0, 3), slice(3, 6), slice(6, k)

    # position, (76): coupling + G1 − ∇V − consensus − velocity consensus − K_p ṗ
    coupling_f = cor[ps, 3:] @ qd[3:]
    velocities = qd[ps]
    u_f = coupling_f + grav[ps] + w[0:3] - g["k_p"] * velocities

    # attitude, (63)-(64)/(77)
    euler, euler_rate = q[fs], qd[fs]
    euler_d = _desired_attitude(u_f, euler[2])
    euler_d_rate = g["rate_on"] * (euler_d - z) / g["memory_time"]
    ref_rate = -g["lambda_phi"] * (euler - euler_d) + g["feedforward"] * euler_d_rate
    ref_acc = -g["lambda_phi"] * (euler_rate - euler_d_rate)
    s_phi = euler_rate - ref_rate
    coupling_phi = cor[fs, ps] @ qd[ps] + cor[fs, js] @ qd[js]
    u_tau = (
        coupling_phi + grav[fs] + mass[fs, fs] @ ref_acc + cor[fs, fs] @ ref_rate
        - g["k_phi"] * s_phi
    )

    # manipulator, (71)-(72)/(78); the neighbour sum K²_α Σ_j s_α,j is w[3:]
    alpha, alpha_rate = q[js], qd[js]
    alpha_d, alpha_d_rate = ref[0:p], ref[p : 2 * p]
    a_ref_rate = -g["lambda_alpha"] * (alpha - alpha_d) + alpha_d_rate
    a_ref_acc = -g["lambda_alpha"] * (alpha_rate - alpha_d_rate)
    s_alpha = alpha_rate - a_ref_rate
    coupling_a = cor[js, 0:6] @ qd[0:6]
    u_alpha = (
        coupling_a + grav[js] + mass[js, js] @ a_ref_acc + cor[js, js] @ a_ref_rate
        - g["k_alpha1"] * s_alpha + w[3:]
    )

    # allocation (70) and limits
    rot = sx_rotation_body(q[3], q[4], q[5])
    qm = sx_euler_rate_matrix(q[3], q[4])
    force_body = rot.T @ u_f
    torque_body = ca.solve(qm.T, u_tau)
    thrust_raw = ca.DM(np.linalg.pinv(_mixer(spec))) @ ca.vertcat(force_body, torque_body)
    thrust = ca.fmin(ca.fmax(thrust_raw, g["thrust_low"]), g["thrust_high"])
    torque = ca.fmin(ca.fmax(u_alpha, -g["torque_limit"]), g["torque_limit"])
    if f is None:
        # plant (34), (22)
        u = _applied_force(spec, q, thrust, torque)
        qdd = _cholesky_solve(mass, u - cor @ qd - grav)
    else:
        nb = (f.shape[0] - 10) // 4
        if sensed:  # the controller's estimate: q + [e_p, e_φ, 0], q̇ + [e_ṗ, 0]
            seen = [q_true + ca.vertcat(f[0:6], ca.SX.zeros(p)),
                    qd_true + ca.vertcat(f[6:9], ca.SX.zeros(3 + p))]
            euler_d, thrust_raw, thrust, u_alpha, torque, u_f, u_tau = ca.substitute(
                [euler_d, thrust_raw, thrust, u_alpha, torque, u_f, u_tau], [q, qd], seen)
        thrust, torque = f[9] * thrust, f[9] * torque  # the actuation mask
        u = _applied_force(spec, q_true, thrust, torque) + drag_generalized_force(
            spec, q_true, qd_true, f[10 : 10 + 3 * nb], f[10 + 3 * nb :])
        if sensed:  # the plant moves with its own state, not the controller's estimate
            plant = lean_terms(spec, q_true, qd_true)
            qdd = _cholesky_solve(plant.mass, u - plant.bias)
        else:
            qdd = _cholesky_solve(mass, u - cor @ qd - grav)
    return ClosedLoopSymbols(
        q_true, qd_true, z, w, ref, par, euler_d, thrust_raw, thrust, u_alpha, torque, qdd,
        ca.vertcat(u_f, u_tau, u_alpha), f,
    )


def continuous_functions(
    spec: AerialManipulatorSpec, filtered: bool, faulty: bool = False, sensed: bool = False,
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(rhs, jac, mass) of one agent's continuous closed loop, state x = [q, q̇(, z_φ)].

    rhs(x, w, ref, par) -> (ẋ, φ_d, thrust, thrust_raw, torque, torque_raw, u)
    jac(x, w, ref, par) -> (∂ẋ/∂x, ∂ẋ/∂w), structurally sparse.
    With ``filtered``, ż = (φ_d − z)/τ with τ = par.memory_time; without, z is absent
    and φ̇_d = 0 (rate_on = 0). ``faulty`` (and ``sensed``) add the fault input ``f`` of
    :func:`closed_loop_symbols` as a fifth argument (names cl_rhs_F…, cl_jac_F…).
    """
    s = closed_loop_symbols(spec, faulty, sensed)
    g = _split_parameters(s.par, spec.n_joints)
    outs = [s.euler_desired, s.thrust, s.thrust_raw, s.torque, s.torque_raw, s.u]
    if filtered:
        x = ca.vertcat(s.q, s.qd, s.z)
        outs = [ca.vertcat(s.qd, s.qdd, (s.euler_desired - s.z) / g["memory_time"]), *outs]
    else:  # no filter state: z = 0 (and rate_on = 0, so φ̇_d = 0)
        x = ca.vertcat(s.q, s.qd)
        outs = ca.substitute([ca.vertcat(s.qd, s.qdd), *outs], [s.z], [ca.SX.zeros(3)])
    opts = {"cse": True}
    tag = "f" if filtered else "z"
    if s.f is not None:
        tag = ("Fs" if sensed else "F") + tag
    args, names = [x, s.w, s.ref, s.par], ["x", "w", "ref", "par"]
    if s.f is not None:
        args, names = [*args, s.f], [*names, "f"]
    rhs = ca.Function(
        f"cl_rhs_{tag}", args, outs, names,
        ["xdot", "euler_d", "thrust", "thrust_raw", "torque", "torque_raw", "u"], opts,
    )
    xd = outs[0]
    jac = ca.Function(
        f"cl_jac_{tag}", args, [ca.jacobian(xd, x), ca.jacobian(xd, s.w)], names,
        ["jx", "jw"], opts,
    )
    return rhs, jac, mass_function(spec)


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
    thrust, torque = ca.SX.sym("thrust", 4), ca.SX.sym("torque", p)
    opts = {"cse": True}
    coms = ca.Function("cl_coms", [q], [ca.vertcat(*[b.com for b in symbolic_bodies(spec, q)])],
                       ["q"], ["coms"], opts)
    force = ca.Function("cl_drag", [q, qd, wind, drag],
                        [drag_generalized_force(spec, q, qd, wind, drag)],
                        ["q", "qd", "wind", "drag"], ["force"], opts)
    xq, xv = x[:k], x[k:]
    terms = lean_terms(spec, xq, xv)
    u = _applied_force(spec, xq, thrust, torque) + drag_generalized_force(
        spec, xq, xv, wind, drag)
    plant = ca.Function(
        "cl_plant_wind", [x, thrust, torque, wind, drag],
        [ca.vertcat(xv, _cholesky_solve(terms.mass, u - terms.bias))],
        ["x", "thrust", "torque", "wind", "drag"], ["xdot"], opts,
    )
    h, stages = ca.SX.sym("h"), ca.SX.sym("stages", 9)
    at = [ca.repmat(stages[3 * i : 3 * i + 3], nb, 1) for i in range(3)]  # t, t + h/2, t + h
    k1 = plant(x, thrust, torque, at[0], drag)
    k2 = plant(x + 0.5 * h * k1, thrust, torque, at[1], drag)
    k3 = plant(x + 0.5 * h * k2, thrust, torque, at[1], drag)
    k4 = plant(x + h * k3, thrust, torque, at[2], drag)
    step = ca.Function(
        "cl_step_wind", [x, thrust, torque, h, stages, drag],
        [x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)],
        ["x", "thrust", "torque", "h", "stages", "drag"], ["x_next"], opts,
    )
    return coms, force, plant, step


def mass_function(spec: AerialManipulatorSpec) -> ca.Function:
    """cl_mass(q) -> M(q), for the sampled-rate check (build.fastest_loop_rate)."""
    q = ca.SX.sym("q", spec.n_dof)
    mass = lean_terms(spec, q, ca.SX.zeros(spec.n_dof)).mass
    return ca.Function("cl_mass", [q], [ca.densify(mass)])


def sampled_functions(
    spec: AerialManipulatorSpec,
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(control, plant_step, mass) for sampled-data control with a zero-order hold.

    control(q, q̇, w, z, ref, par) -> (thrust, thrust_raw, torque, torque_raw, φ_d, u), z the
    previous sample's φ_d; plant_step(x, thrust, torque, h) -> x after one classical RK4
    step of the plant under held actuator commands (integrate.run_sampled's sub-step).
    """
    s = closed_loop_symbols(spec)
    opts = {"cse": True}
    control = ca.Function(
        "cl_control", [s.q, s.qd, s.w, s.z, s.ref, s.par],
        [s.thrust, s.thrust_raw, s.torque, s.torque_raw, s.euler_desired, s.u],
        ["q", "qd", "w", "z", "ref", "par"],
        ["thrust", "thrust_raw", "torque", "torque_raw", "euler_d", "u"], opts,
    )
    k = spec.n_dof
    p = spec.n_joints
    x = ca.SX.sym("x", 2 * k)
    thrust = ca.SX.sym("thrust", 4)
    torque = ca.SX.sym("torque", p)
    h = ca.SX.sym("h")
    qs, vs = ca.SX.sym("qs", k), ca.SX.sym("vs", k)
    acc = ca.Function(
        "plant_acc", [qs, vs, thrust, torque],
        [plant_acceleration(spec, qs, vs, thrust, torque)], opts,
    )

    def deriv(y: ca.SX) -> ca.SX:
        return ca.vertcat(y[k:], acc(y[:k], y[k:], thrust, torque))

    k1 = deriv(x)
    k2 = deriv(x + 0.5 * h * k1)
    k3 = deriv(x + 0.5 * h * k2)
    k4 = deriv(x + h * k3)
    x_next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    plant_step = ca.Function(
        "cl_plant_step", [x, thrust, torque, h], [x_next],
        ["x", "thrust", "torque", "h"], ["x_next"], opts,
    )
    return control, plant_step, mass_function(spec)
