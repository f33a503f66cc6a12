"""The paper's simplified law (76)-(78): position, attitude and arm, for one agent.

    u_f = C12 φ̇ + C13 α̇ + G1 + w_f − K_p ṗ                                       (76)
    u_τ = C21 ṗ + C23 α̇ + G2 + M22 φ̈_r + C22 φ̇_r − K_φ s_φ                         (77)
    u_α = C31 ṗ + C32 φ̇ + G3 + M33 α̈_r + C33 α̇_r − K¹_α s_α + K²_α Σ_j a_ij s_α,j    (78)

with w_f = −Σ_j ∂V_ij/∂p_i − s(t)(L_A(p − δ))_i − (L_B ṗ)_i heard from the team, the
sliding references of (63)/(71) (φ̇_r = −Λ_φ(φ − φ_d) [+ φ̇_d], s = ẋ − ẋ_r) and φ_d from
u_f (errata 7). The full law (45)/(64)/(72) adds the inertial couplings M_ij q̈_j to each
row (:func:`paper_forces` with ``acc``; :mod:`.paper_full`). The same terms, in the same
order, as the numpy oracle (tests/oracle/scheme.py's ``DistributedController``).
"""

from __future__ import annotations

import casadi as ca

from quadmanip.control.laws.protocol import AgentSymbols, BaseLaw, LawOutput
from quadmanip.registry import register

__all__ = ["PaperSimplified", "desired_attitude", "paper_forces"]


def desired_attitude(force: ca.SX, yaw: ca.SX) -> ca.SX:
    """[φ_d, θ_d, 0] whose body z axis points along ``force`` at the current yaw (errata 7):
    θ_d = asin((u_x cos ψ + u_y sin ψ)/‖u_f‖), φ_d = atan2(u_x sin ψ − u_y cos ψ, u_z)."""
    ux, uy, uz = force[0], force[1], force[2]
    norm = ca.sqrt(ux * ux + uy * uy + uz * uz)
    cp, sp = ca.cos(yaw), ca.sin(yaw)
    safe = ca.if_else(norm > 0, norm, 1.0)
    theta_d = ca.asin(ca.fmin(ca.fmax((ux * cp + uy * sp) / safe, -1.0), 1.0))
    phi_d = ca.atan2(ux * sp - uy * cp, uz)
    return ca.vertcat(phi_d, theta_d, 0.0)


def paper_forces(me: AgentSymbols, acc: ca.SX | None = None) -> tuple[ca.SX, ca.SX]:
    """(u, φ_d) of (76)-(78); with ``acc`` (an estimate of q̈) those of (45)/(64)/(72)."""
    k, p = me.n_dof, me.n_joints
    g = me.gains
    mass, cor, grav = me.terms.mass, me.terms.coriolis, me.terms.gravity
    q, qd, w = me.q, me.qd, me.w
    ps, fs, js = slice(0, 3), slice(3, 6), slice(6, k)

    # position, (45)/(76): coupling + G1 − ∇V − consensus − velocity consensus − K_p ṗ
    coupling_f = cor[ps, 3:] @ qd[3:]
    if acc is not None:
        coupling_f = coupling_f + mass[ps, 3:] @ acc[3:]
    velocities = qd[ps]
    u_f = coupling_f + grav[ps] + w[0:3] - g["k_p"] * velocities

    # attitude, (63)-(64)/(77)
    euler, euler_rate = q[fs], qd[fs]
    euler_d = desired_attitude(u_f, euler[2])
    euler_d_rate = me.euler_desired_rate(euler_d)
    ref_rate = -g["lambda_phi"] * (euler - euler_d) + g["feedforward"] * euler_d_rate
    ref_acc = -g["lambda_phi"] * (euler_rate - euler_d_rate)
    s_phi = euler_rate - ref_rate
    coupling_phi = cor[fs, ps] @ qd[ps] + cor[fs, js] @ qd[js]
    if acc is not None:
        coupling_phi = coupling_phi + mass[fs, ps] @ acc[ps] + mass[fs, js] @ acc[js]
    u_tau = (
        coupling_phi
        + grav[fs]
        + mass[fs, fs] @ ref_acc
        + cor[fs, fs] @ ref_rate
        - g["k_phi"] * s_phi
    )

    # manipulator, (71)-(72)/(78); the neighbour sum K²_α Σ_j s_α,j is w[3:]
    alpha, alpha_rate = q[js], qd[js]
    alpha_d, alpha_d_rate = me.ref[0:p], me.ref[p : 2 * p]
    a_ref_rate = -g["lambda_alpha"] * (alpha - alpha_d) + alpha_d_rate
    a_ref_acc = -g["lambda_alpha"] * (alpha_rate - alpha_d_rate)
    s_alpha = alpha_rate - a_ref_rate
    coupling_a = cor[js, 0:6] @ qd[0:6]
    if acc is not None:
        coupling_a = coupling_a + mass[js, 0:6] @ acc[0:6]
    u_alpha = (
        coupling_a
        + grav[js]
        + mass[js, js] @ a_ref_acc
        + cor[js, js] @ a_ref_rate
        - g["k_alpha1"] * s_alpha
        + w[3:]
    )
    return ca.vertcat(u_f, u_tau, u_alpha), euler_d


@register("law", "simplified")
class PaperSimplified(BaseLaw):
    """(76)-(78), which the paper's examples use: no q̈ terms, no memory."""

    def build(self, me: AgentSymbols) -> LawOutput:
        u, euler_d = paper_forces(me)
        return LawOutput(u=u, euler_desired=euler_d)
