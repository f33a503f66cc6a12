"""The lean CasADi form of one robot's M, C, G and bias C q̇ + G (the kernels' model).

Mathematically the model of :mod:`quadmanip.model.symbolic`, with far fewer operations
(docs/performance.md, "A cheaper, identical model"): the compiled closed-loop kernels
(:mod:`quadmanip.sim.fast.symbolic`) and the per-agent laws (:mod:`quadmanip.control.laws`,
which see M, C, G as :class:`LeanTerms`) are built on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.symbolic import sx_axis_angle, sx_euler_rate_matrix, symbolic_bodies

__all__ = ["LeanTerms", "lean_terms"]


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
        if link.joint.turned:  # R_child = R_parent R₀ R(a, α), as in symbolic_bodies
            rj = ca.DM(link.joint.rotation) @ rj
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
