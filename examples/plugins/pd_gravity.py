"""A PD + gravity-compensation baseline, the law "pd-gravity", written once in CasADi.

Each agent cancels its own gravity G(q) and steers with PD terms, no Coriolis or inertia:

    u_f = G_f + w_f − K_p ṗ                     w_f: consensus and avoidance, heard
    u_τ = G_τ + K_att (φ_d − φ) − D_att φ̇        φ_d: body z along u_f (errata 7)
    u_α = G_α + K¹_α Λ_α (α_d − α) + K¹_α (α̇_d − α̇) + w_α

K_p, K¹_α, Λ_α from ``[gains]``, K_att and D_att its own parameters. A plugin file
(docs/extending.md); pd_gravity.toml uses it.
"""

from __future__ import annotations

import casadi as ca

from quadmanip.control.laws import AgentSymbols, BaseLaw, LawOutput, Parameter
from quadmanip.control.laws.paper_simplified import desired_attitude
from quadmanip.registry import register


@register("law", "pd-gravity")
class PDGravity(BaseLaw):
    """Gravity compensation + PD on attitude and joints; the formation force as heard."""

    parameters = {
        "k_att": Parameter(
            size=3, default=(200.0, 200.0, 200.0), doc="attitude stiffness K_att, N·m/rad"
        ),
        "d_att": Parameter(
            size=3, default=(30.0, 30.0, 30.0), doc="attitude damping D_att, N·m·s/rad"
        ),
    }

    def build(self, me: AgentSymbols) -> LawOutput:
        g, grav = me.gains, me.terms.gravity
        q, qd, w = me.q, me.qd, me.w
        k = me.n_dof
        u_f = grav[0:3] + w[0:3] - g["k_p"] * qd[0:3]
        euler_d = desired_attitude(u_f, q[5])
        u_tau = grav[3:6] + g["k_att"] * (euler_d - q[3:6]) - g["d_att"] * qd[3:6]
        stiffness = g["k_alpha1"] * g["lambda_alpha"]
        u_alpha = (
            grav[6:k]
            + stiffness * (me.alpha_d - q[6:k])
            + g["k_alpha1"] * (me.alpha_d_rate - qd[6:k])
            + w[3:]
        )
        return LawOutput(u=ca.vertcat(u_f, u_tau, u_alpha), euler_desired=euler_d)
