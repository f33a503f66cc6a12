"""A PD + gravity-compensation baseline: a per-agent control law, written once in CasADi.

A plugin file for quadmanip (docs/extending.md walks through it). Loading it registers the
law "pd-gravity"; a scenario then picks it like the paper's laws::

    plugins = ["pd_gravity.py"]     # relative to the scenario file

    [control]
    law = "pd-gravity"

Each agent cancels its own gravity G(q) and steers with proportional-derivative terms, no
Coriolis or inertia model (the paper's laws (76)-(78) use both):

    u_f = G_f + w_f − K_p ṗ                     w_f: consensus and avoidance, heard
    u_τ = G_τ + K_att (φ_d − φ) − D_att φ̇        φ_d: body z along u_f (errata 7)
    u_α = G_α + K¹_α Λ_α (α_d − α) + K¹_α (α̇_d − α̇) + w_α

with K_p, K¹_α, Λ_α from ``[gains]`` and K_att, D_att the law's own parameters.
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
        "k_att": Parameter(size=3, default=(200.0, 200.0, 200.0),
                           doc="attitude stiffness K_att, N·m/rad"),
        "d_att": Parameter(size=3, default=(30.0, 30.0, 30.0),
                           doc="attitude damping D_att, N·m·s/rad"),
    }

    def build(self, me: AgentSymbols) -> LawOutput:
        g, grav = me.gains, me.terms.gravity
        q, qd, w = me.q, me.qd, me.w
        k = me.n_dof
        u_f = grav[0:3] + w[0:3] - g["k_p"] * qd[0:3]
        euler_d = desired_attitude(u_f, q[5])
        u_tau = grav[3:6] + g["k_att"] * (euler_d - q[3:6]) - g["d_att"] * qd[3:6]
        stiffness = g["k_alpha1"] * g["lambda_alpha"]
        u_alpha = (grav[6:k] + stiffness * (me.alpha_d - q[6:k])
                   + g["k_alpha1"] * (me.alpha_d_rate - qd[6:k]) + w[3:])
        return LawOutput(u=ca.vertcat(u_f, u_tau, u_alpha), euler_desired=euler_d)
