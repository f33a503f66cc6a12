"""Symbolic kinematics and Lagrangian of one aerial manipulator, in CasADi.

The model is derived from the kinetic and potential energy of each body (eqs. 16-21),
never from the paper's printed blocks (26)-(30) (errata 3). CasADi's algorithmic
differentiation gives M = ∂²K/∂q̇², the Christoffel matrix C of eq. (31) and G = ∂U/∂q
(eq. 32) exactly, for any number of joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from quadmanip.model.spec import AerialManipulatorSpec


def sx_rotation_body(phi: ca.SX, theta: ca.SX, psi: ca.SX) -> ca.SX:
    """R_b = Rz(ψ)·Rx(φ)·Ry(θ), eq. (2)."""
    return sx_axis_angle(np.array([0.0, 0.0, 1.0]), psi) @ (
        sx_axis_angle(np.array([1.0, 0.0, 0.0]), phi)
        @ sx_axis_angle(np.array([0.0, 1.0, 0.0]), theta)
    )


def sx_euler_rate_matrix(phi: ca.SX, theta: ca.SX) -> ca.SX:
    """Q of eq. (3), body-frame angular velocity ω_b = Q φ̇."""
    cf, sf, ct, st = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(ct, 0, -cf * st),
        ca.horzcat(0, 1, sf),
        ca.horzcat(st, 0, cf * ct),
    )


def sx_axis_angle(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues' rotation about a constant unit axis."""
    k = ca.DM([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


@dataclass
class SymbolicBody:
    """One rigid body in world coordinates, as functions of the symbol q."""

    name: str
    mass: float
    inertia: np.ndarray  # about the centre of mass, in the body's own frame
    rotation: ca.SX  # world <- body
    com: ca.SX  # centre of mass in the world frame
    origin: ca.SX  # the body frame's origin (joint point) in the world frame


def symbolic_bodies(spec: AerialManipulatorSpec, q: ca.SX) -> list[SymbolicBody]:
    """The quadrotor, each link and the component, placed by q = [p; φ; α] (eqs. 7, 13).

    A joint's fixed rotation R₀ (URDF's rpy) sits between its origin and its turn:
    R_link = R_parent R₀ R(a, α) (eq. 13 with R₀ = I in the paper).
    """
    p = q[0:3]
    rot = sx_rotation_body(q[3], q[4], q[5])
    quad = spec.quadrotor
    bodies = [SymbolicBody("quadrotor", quad.mass, np.array(quad.inertia), rot, p, p)]
    frame_rot, frame_org = rot, p
    for j, link in enumerate(spec.links):
        frame_org = frame_org + frame_rot @ ca.DM(link.joint.origin)
        if link.joint.turned:  # URDF's rpy; the identity (every preset) adds nothing
            frame_rot = frame_rot @ ca.DM(link.joint.rotation)
        frame_rot = frame_rot @ sx_axis_angle(np.array(link.joint.axis), q[6 + j])
        com = frame_org + frame_rot @ ca.DM(link.body.com)
        bodies.append(
            SymbolicBody(
                link.name or f"link{j + 1}",
                link.body.mass,
                np.array(link.body.inertia),
                frame_rot,
                com,
                frame_org,
            )
        )
    if spec.component is not None:
        comp = spec.component
        com = frame_org + frame_rot @ ca.DM(comp.com)
        bodies.append(
            SymbolicBody("component", comp.mass, np.array(comp.inertia), frame_rot, com, com)
        )
    return bodies


def body_angular_velocity(rotation: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """ω in the body's own frame, from R^T Ṙ = S(ω), with Ṙ by exact differentiation."""
    rdot = ca.reshape(ca.jtimes(ca.vec(rotation), q, qd), 3, 3)
    w = rotation.T @ rdot
    return ca.vertcat(w[2, 1], w[0, 2], w[1, 0])


@dataclass
class SymbolicModel:
    """The Lagrangian pieces as CasADi expressions of the symbols ``q`` and ``qd``."""

    q: ca.SX
    qd: ca.SX
    kinetic: ca.SX
    potential: ca.SX
    mass_matrix: ca.SX
    coriolis: ca.SX
    gravity: ca.SX
    bodies: list[SymbolicBody]


def build_symbolic_model(spec: AerialManipulatorSpec) -> SymbolicModel:
    """K, U (eqs. 16-21), M (eq. 23), Christoffel C (eq. 31) and G (eq. 32).

    M = Σ_b m_b J_vᵀ J_v + J_ωᵀ I_b J_ω over the bodies b, so ½ q̇ᵀ M q̇ is the kinetic
    energy body by body (eq. 23); it is symmetric by construction.
    """
    n = spec.n_dof
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    bodies = symbolic_bodies(spec, q)
    kinetic = ca.SX(0)
    potential = ca.SX(0)
    mass = ca.SX.zeros(n, n)
    for body in bodies:
        # Body Jacobians: centre-of-mass velocity (world) and angular velocity (own frame).
        jac_v = ca.jacobian(body.com, q)
        jac_w = ca.jacobian(body_angular_velocity(body.rotation, q, qd), qd)
        inertia = ca.DM(body.inertia)
        mass += body.mass * (jac_v.T @ jac_v) + jac_w.T @ inertia @ jac_w
        v, w = jac_v @ qd, jac_w @ qd
        kinetic += 0.5 * body.mass * ca.dot(v, v) + 0.5 * ca.dot(w, inertia @ w)
        potential += body.mass * spec.gravity * body.com[2]
    # Christoffel symbols of the first kind, eq. (31):
    #   c_ij = ½ Σ_k (∂_k m_ij + ∂_j m_ik − ∂_i m_jk) q̇_k = ½ (Ṁ + A − Aᵀ)_ij,
    # with Ṁ = Σ_k ∂_k M q̇_k and A_ij = ∂(M q̇)_i / ∂q_j.
    mass_dot = ca.reshape(ca.jtimes(ca.vec(mass), q, qd), n, n)
    a = ca.jacobian(mass @ qd, q)
    coriolis = 0.5 * (mass_dot + a - a.T)
    gravity = ca.gradient(potential, q)
    return SymbolicModel(q, qd, kinetic, potential, mass, coriolis, gravity, bodies)
