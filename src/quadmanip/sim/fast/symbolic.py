"""The per-agent closed loop as CasADi expressions: model terms, a law, actuators, plant.

Everything one agent computes from its own state and the messages it receives is composed
here, symbolically, for one agent: the model terms M, C, G (:func:`lean_terms`) → the
control law chosen by name (:mod:`quadmanip.control.laws`, written once in CasADi; the
paper's simplified law (76)-(78) by default) → the allocation (70) with the rotor and
joint limits → the plant, generalised force (34) and q̈ = M⁻¹(u − C q̇ − G) (22) (its
pieces, and the wind kernels, in :mod:`.plant`). The
cross-agent sums (the Laplacian consensus terms, the avoidance gradient and the K²_α arm
coupling) come in as one input vector ``w`` per agent and are computed outside, sparsely,
for the whole team (:mod:`.team`).

The allocation and plant are those of the numpy test oracle term by term
(``quadmanip.model.actuation.allocate`` (70) with the limits of tests/oracle/plant.py's
``Actuators``, ``generalized_force`` (34)), and the paper's laws those of
tests/oracle/scheme.py: only the evaluation order of floating-point sums differs, so the
two agree to round-off (tests/oracle/test_oracle_properties.py).

Inputs of the functions built here (one agent):

* ``q``, ``qd`` (k = 6 + p each), ``z`` (3): the filter state of φ_d (continuous runs) or
  the previous sample's φ_d (sampled runs); ``m``: the law's memory, when it has one (in
  the state x of continuous runs, an input and an output of sampled ones);
* ``w`` (3 + p): [−Σ_j ∂V_ij/∂p_i − s·(L_A(p − δ))_i − (L_B ṗ)_i ; K²_α ⊙ Σ_j a_ij s_α,j];
* ``ref`` (2p): [α_d(t), α̇_d(t)];
* ``par``: the gains and limits, see :func:`parameter_vector`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from quadmanip.control.laws import (
    COMMON_PARAMETERS,
    AgentLaw,
    AgentSymbols,
    LawOutput,
    make_law,
)
from quadmanip.model.actuation import allocation_matrix
from quadmanip.model.lean import LeanTerms, lean_terms
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import sx_euler_rate_matrix, sx_rotation_body
from quadmanip.registry import PluginError
from quadmanip.sim.fast.plant import (
    applied_force,
    cholesky_solve,
    drag_generalized_force,
    fault_input_size,
    plant_acceleration,
    wind_functions,
)

__all__ = [
    "PARAMETERS",
    "ClosedLoopSymbols",
    "LeanTerms",
    "closed_loop_symbols",
    "continuous_functions",
    "drag_generalized_force",
    "fault_input_size",
    "lean_terms",
    "mass_function",
    "parameter_size",
    "parameter_vector",
    "plant_acceleration",
    "sampled_functions",
    "wind_functions",
]

#: Parameter layout common to every law: name -> length (−1: one per joint, p); a law's
#: own entries (``AgentLaw.parameters``) follow them.
PARAMETERS = COMMON_PARAMETERS

Law = str | AgentLaw


def _law(law: Law) -> AgentLaw:
    return make_law(law) if isinstance(law, str) else law


def _layout(p: int, law: Law | None) -> list[tuple[str, int, object]]:
    """(name, length, default) of every entry of ``par``, in order."""
    out: list[tuple[str, int, object]] = [
        (name, p if size < 0 else size, None) for name, size in PARAMETERS
    ]
    if law is not None:
        for name, extra in _law(law).parameters.items():
            if any(name == have for have, _, _ in out):
                raise PluginError(
                    f"control.law: parameter {name!r} is a common one; choose another name"
                )
            out.append((name, p if extra.size < 0 else extra.size, extra.default))
    return out


def parameter_size(p: int, law: Law | None = None) -> int:
    return sum(length for _, length, _ in _layout(p, law))


def parameter_vector(p: int, law: Law | None = None, **values: object) -> np.ndarray:
    """The ``par`` input from named values (gains as arrays; limits ±inf when absent);
    the law's own entries take their defaults where ``values`` has none."""
    out = []
    for name, length, default in _layout(p, law):
        value = values[name] if name in values or default is None else default
        out.append(np.broadcast_to(np.asarray(value, dtype=float), (length,)))
    return np.concatenate(out) if out else np.zeros(0)


def _split_parameters(par: ca.SX, p: int, law: Law | None = None) -> dict[str, ca.SX]:
    out: dict[str, ca.SX] = {}
    k = 0
    for name, length, _ in _layout(p, law):
        out[name] = par[k : k + length]
        k += length
    return out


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
    memory: ca.SX = field(default_factory=lambda: ca.SX(0, 1))  # the law's memory m
    memory_out: ca.SX = field(default_factory=lambda: ca.SX(0, 1))  # ṁ, or the next m
    memory_start: ca.SX = field(default_factory=lambda: ca.SX(0, 1))  # m at the start
    gains: Mapping[str, ca.SX] | None = None  # par by name


def _checked(out: LawOutput, law: AgentLaw, k: int, n_mem: int, sampled: bool) -> LawOutput:
    """The law's output, its shapes checked (one line naming the law and the field)."""
    where = f"control.law: {type(law).__name__} ({type(law).__module__})"
    if not isinstance(out, LawOutput):
        raise PluginError(f"{where}: build() must return a LawOutput, got {type(out).__name__}")
    memory = out.memory_next if sampled else out.memory_rate
    need: list[tuple[str, ca.SX | None, int]] = [
        ("u", out.u, k),
        ("euler_desired", out.euler_desired, 3),
    ]
    if n_mem:
        need.append(("memory_next" if sampled else "memory_rate", memory, n_mem))
        if out.memory_start is not None:
            need.append(("memory_start", out.memory_start, n_mem))
    for name, value, size in need:
        if value is None or not isinstance(value, ca.SX) or value.shape != (size, 1):
            got = "None" if value is None else getattr(value, "shape", type(value).__name__)
            raise PluginError(
                f"{where}: LawOutput.{name} must be an SX column of {size} entries, got {got}"
            )
    return out


def closed_loop_symbols(
    spec: AerialManipulatorSpec,
    faulty: bool = False,
    sensed: bool = False,
    law: Law = "simplified",
    sampled: bool = False,
) -> ClosedLoopSymbols:
    """One agent's controller (the law ``law``), actuators and plant.

    ``sampled``: the law runs at a fixed rate (its memory steps: ``memory_out`` is its
    next value) rather than continuously (``memory_out`` is ṁ). ``faulty`` adds the input
    ``f`` = [e (9), alive, wind (3 nb), drag (nb)]: the rotor thrusts and joint torques
    are multiplied by ``alive`` (0: a falling agent), and the drag Σ_b J_v,bᵀ k_b (w_b − v_b)
    enters the plant. With ``sensed`` the controller (its model terms, law and allocation)
    sees q + [e_p, e_φ, 0], q̇ + [e_ṗ, 0] and the plant the true state; without, e is not
    used.
    """
    agent_law = _law(law)
    k = spec.n_dof
    p = spec.n_joints
    n_mem = int(agent_law.memory_size(k))
    q_true = ca.SX.sym("q", k)
    qd_true = ca.SX.sym("qd", k)
    z = ca.SX.sym("z", 3)
    w = ca.SX.sym("w", 3 + p)
    ref = ca.SX.sym("ref", 2 * p)
    par = ca.SX.sym("par", parameter_size(p, agent_law))
    memory = ca.SX.sym("m", n_mem)
    f = ca.SX.sym("f", fault_input_size(spec)) if faulty else None
    g = _split_parameters(par, p, agent_law)
    q, qd = q_true, qd_true  # what the controller sees (own symbols when it is sensed)
    if f is not None and sensed:
        q, qd = ca.SX.sym("qc", k), ca.SX.sym("qdc", k)
    terms = lean_terms(spec, q, qd)
    mass, cor, grav = terms.mass, terms.coriolis, terms.gravity

    # the law: u = [u_f; u_τ; u_α], φ_d and its memory
    me = AgentSymbols(
        q=q,
        qd=qd,
        memory=memory,
        w=w,
        ref=ref,
        gains=g,
        terms=terms,
        euler_memory=z,
        sampled=sampled,
        n_joints=p,
    )
    out = _checked(agent_law.build(me), agent_law, k, n_mem, sampled)
    u_f, u_tau, u_alpha = out.u[0:3], out.u[3:6], out.u[6:k]
    euler_d = out.euler_desired
    memory_out = memory_start = ca.SX(0, 1)
    if n_mem:
        chosen = out.memory_next if sampled else out.memory_rate
        assert chosen is not None  # _checked
        memory_out = chosen
        memory_start = out.memory_start if out.memory_start is not None else ca.SX.zeros(n_mem)

    # allocation (70) and limits
    rot = sx_rotation_body(q[3], q[4], q[5])
    qm = sx_euler_rate_matrix(q[3], q[4])
    force_body = rot.T @ u_f
    torque_body = ca.solve(qm.T, u_tau)
    thrust_raw = ca.DM(allocation_matrix(spec.quadrotor)) @ ca.vertcat(force_body, torque_body)
    thrust = ca.fmin(ca.fmax(thrust_raw, g["thrust_low"]), g["thrust_high"])
    torque = ca.fmin(ca.fmax(u_alpha, -g["torque_limit"]), g["torque_limit"])
    if f is None:
        # plant (34), (22)
        u = applied_force(spec, q, thrust, torque)
        qdd = cholesky_solve(mass, u - cor @ qd - grav)
    else:
        nb = (f.shape[0] - 10) // 4
        if sensed:  # the controller's estimate: q + [e_p, e_φ, 0], q̇ + [e_ṗ, 0]
            seen = [
                q_true + ca.vertcat(f[0:6], ca.SX.zeros(p)),
                qd_true + ca.vertcat(f[6:9], ca.SX.zeros(3 + p)),
            ]
            (euler_d, thrust_raw, thrust, u_alpha, torque, u_f, u_tau, memory_out, memory_start) = (
                ca.substitute(
                    [
                        euler_d,
                        thrust_raw,
                        thrust,
                        u_alpha,
                        torque,
                        u_f,
                        u_tau,
                        memory_out,
                        memory_start,
                    ],
                    [q, qd],
                    seen,
                )
            )
        thrust, torque = f[9] * thrust, f[9] * torque  # the actuation mask
        u = applied_force(spec, q_true, thrust, torque) + drag_generalized_force(
            spec, q_true, qd_true, f[10 : 10 + 3 * nb], f[10 + 3 * nb :]
        )
        if sensed:  # the plant moves with its own state, not the controller's estimate
            plant = lean_terms(spec, q_true, qd_true)
            qdd = cholesky_solve(plant.mass, u - plant.bias)
        else:
            qdd = cholesky_solve(mass, u - cor @ qd - grav)
    return ClosedLoopSymbols(
        q_true,
        qd_true,
        z,
        w,
        ref,
        par,
        euler_d,
        thrust_raw,
        thrust,
        u_alpha,
        torque,
        qdd,
        ca.vertcat(u_f, u_tau, u_alpha),
        f,
        memory,
        memory_out,
        memory_start,
        g,
    )


def continuous_functions(
    spec: AerialManipulatorSpec,
    filtered: bool,
    faulty: bool = False,
    sensed: bool = False,
    law: Law = "simplified",
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(rhs, jac, mass) of one agent's continuous closed loop, state x = [q, q̇(, z_φ)(, m)].

    rhs(x, w, ref, par) -> (ẋ, φ_d, thrust, thrust_raw, torque, torque_raw, u(, m_start))
    jac(x, w, ref, par) -> (∂ẋ/∂x, ∂ẋ/∂w), structurally sparse.
    With ``filtered``, ż = (φ_d − z)/τ with τ = par.memory_time; without, z is absent
    and φ̇_d = 0 (rate_on = 0). A law with memory m adds it to the state (ṁ from the
    law) and its start value m_start as a last output (evaluated at the initial state).
    ``faulty`` (and ``sensed``) add the fault input ``f`` of :func:`closed_loop_symbols`
    as a fifth argument (names cl_rhs_F…, cl_jac_F…).
    """
    s = closed_loop_symbols(spec, faulty, sensed, law)
    assert s.gains is not None
    outs = [s.euler_desired, s.thrust, s.thrust_raw, s.torque, s.torque_raw, s.u]
    names_out = ["xdot", "euler_d", "thrust", "thrust_raw", "torque", "torque_raw", "u"]
    if s.memory.numel():
        outs.append(s.memory_start)
        names_out.append("memory_start")
    parts = [s.q, s.qd, s.z, s.memory] if filtered else [s.q, s.qd, s.memory]
    if filtered:
        x = ca.vertcat(s.q, s.qd, s.z, s.memory)
        xdot = ca.vertcat(
            s.qd, s.qdd, (s.euler_desired - s.z) / s.gains["memory_time"], s.memory_out
        )
        outs = [xdot, *outs]
    else:  # no filter state: z = 0 (and rate_on = 0, so φ̇_d = 0)
        x = ca.vertcat(s.q, s.qd, s.memory)
        outs = ca.substitute(
            [ca.vertcat(s.qd, s.qdd, s.memory_out), *outs], [s.z], [ca.SX.zeros(3)]
        )
    opts = {"cse": True}
    tag = "f" if filtered else "z"
    if s.f is not None:
        tag = ("Fs" if sensed else "F") + tag
    args, names = [x, s.w, s.ref, s.par], ["x", "w", "ref", "par"]
    if s.f is not None:
        args, names = [*args, s.f], [*names, "f"]
    rhs = ca.Function(f"cl_rhs_{tag}", args, outs, names, names_out, opts)
    xd = outs[0]
    # ∂ẋ/∂x block by block of the state's parts: CasADi's own choice for the whole x can
    # be far larger (three joints, full law: 196k instructions against 60k), and its C
    # then takes the compiler minutes; where it is not larger it is the same expression
    jx = ca.horzcat(*[ca.jacobian(xd, part) for part in parts if part.numel()])
    jac = ca.Function(
        f"cl_jac_{tag}",
        args,
        [jx, ca.jacobian(xd, s.w)],
        names,
        ["jx", "jw"],
        opts,
    )
    return rhs, jac, mass_function(spec)


def mass_function(spec: AerialManipulatorSpec) -> ca.Function:
    """cl_mass(q) -> M(q), for the sampled-rate check (build.fastest_loop_rate)."""
    q = ca.SX.sym("q", spec.n_dof)
    mass = lean_terms(spec, q, ca.SX.zeros(spec.n_dof)).mass
    return ca.Function("cl_mass", [q], [ca.densify(mass)])


def sampled_functions(
    spec: AerialManipulatorSpec,
    law: Law = "simplified",
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(control, plant_step, mass) for sampled-data control with a zero-order hold.

    control(q, q̇, w, z, ref, par(, m)) -> (thrust, thrust_raw, torque, torque_raw, φ_d, u
    (, m_next, m_start)), z the previous sample's φ_d filter state and m the law's memory
    (a law with memory only); plant_step(x, thrust, torque, h) -> x after one classical
    RK4 step of the plant under held actuator commands (integrate.run_sampled's sub-step).
    """
    s = closed_loop_symbols(spec, law=law, sampled=True)
    opts = {"cse": True}
    args = [s.q, s.qd, s.w, s.z, s.ref, s.par]
    names = ["q", "qd", "w", "z", "ref", "par"]
    outs = [s.thrust, s.thrust_raw, s.torque, s.torque_raw, s.euler_desired, s.u]
    names_out = ["thrust", "thrust_raw", "torque", "torque_raw", "euler_d", "u"]
    if s.memory.numel():
        args, names = [*args, s.memory], [*names, "m"]
        outs, names_out = (
            [*outs, s.memory_out, s.memory_start],
            [*names_out, "memory_next", "memory_start"],
        )
    control = ca.Function("cl_control", args, outs, names, names_out, opts)
    k = spec.n_dof
    p = spec.n_joints
    x = ca.SX.sym("x", 2 * k)
    thrust = ca.SX.sym("thrust", spec.quadrotor.n_rotors)
    torque = ca.SX.sym("torque", p)
    h = ca.SX.sym("h")
    qs, vs = ca.SX.sym("qs", k), ca.SX.sym("vs", k)
    acc = ca.Function(
        "plant_acc",
        [qs, vs, thrust, torque],
        [plant_acceleration(spec, qs, vs, thrust, torque)],
        opts,
    )

    def deriv(y: ca.SX) -> ca.SX:
        return ca.vertcat(y[k:], acc(y[:k], y[k:], thrust, torque))

    k1 = deriv(x)
    k2 = deriv(x + 0.5 * h * k1)
    k3 = deriv(x + 0.5 * h * k2)
    k4 = deriv(x + h * k3)
    x_next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    plant_step = ca.Function(
        "cl_plant_step",
        [x, thrust, torque, h],
        [x_next],
        ["x", "thrust", "torque", "h"],
        ["x_next"],
        opts,
    )
    return control, plant_step, mass_function(spec)
