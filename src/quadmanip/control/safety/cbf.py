"""A distributed control-barrier-function safety filter, "cbf" (docs/safety.md).

For a sensed pair, h_ij = ‖p_i − p_j‖² − r² has relative degree two in the accelerations.
The high-order CBF with linear class-K functions α1 h, α2 ψ,

    ψ1 = ḣ + α1 h,   ψ2 = ψ̇1 + α2 ψ1 = ḧ + (α1 + α2) ḣ + α1 α2 h ≥ 0,

with ḣ = 2 Δpᵀ Δv and ḧ = 2 ‖Δv‖² + 2 Δpᵀ (p̈_i − p̈_j) (Δp = p_i − p_j, Δv = v_i − v_j),
is affine in the two agents' accelerations. As in the decentralised barrier certificates
of the Robotarium (2-D single integrators), the pair's budget is split in halves, each
agent keeping its own from what it senses:

    agent i:   2 Δpᵀ p̈_i ≥ −c_ij / 2,      agent j:   −2 Δpᵀ p̈_j ≥ −c_ij / 2,
    c_ij = 2 ‖Δv‖² + (α1 + α2) ḣ + α1 α2 h,

so that both halves together give ψ2 ≥ 0. With p̈_i = a_i + Δw_i/m (:mod:`.agent`: a_i the
nominal acceleration of the paper's law, Δw_i the correction of its formation force),
each agent solves min ‖Δw_i‖² s.t. its constraints (3 unknowns, one row per sensed
agent) with :func:`.qp.least_correction`; nothing violated: Δw_i = 0. Options:
``alpha1``, ``alpha2`` (1/s, > 0) and ``max_force`` (N, the largest ‖Δw_i‖ the rotors
are asked for; beyond it the correction is scaled back and the agent reported).
"""

from __future__ import annotations

import math

import numpy as np

from quadmanip.control.avoidance import check_radii
from quadmanip.control.safety.agent import AgentCorrection, AgentFilterBase, AgentView
from quadmanip.control.safety.qp import least_correction
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register

__all__ = ["FADE", "BarrierFilter", "fade_in", "pair_constraints"]

#: The outer fraction of the sensing radius over which a pair's constraint fades in.
FADE = 0.1


def _positive(name: str, value: object, unit: str, what: str) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = float("nan")
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0.0):
        raise QuadmanipInputError(
            f"avoidance.options.{name}: must be a finite number > 0 ({unit}, {what}), got {value!r}"
        )
    return number


def pair_constraints(
    view: AgentView, r2: float, alpha1: float, alpha2: float, radius2: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each sensed pair's two half constraints n·Δw ≥ b: (agent (2P,), n (2P, 3), b (2P,)).

    n is the unit normal ±Δp/d of the agent's half, b in newtons (the half of ψ2 ≥ 0
    divided by 2d/m), times :func:`fade_in` of d. Pairs beyond ``radius2`` (squared) or on
    top of each other drop out.
    """
    pv = view.pairs
    keep = (pv.d2 <= radius2) & (pv.d2 > 0.0)
    i, j, diff, d2 = pv.i[keep], pv.j[keep], pv.diff[keep], pv.d2[keep]
    dv = pv.dv[keep] if pv.dv is not None else np.zeros_like(diff)
    d = np.sqrt(d2)
    h = d2 - r2
    h_rate = 2.0 * np.einsum("pk,pk->p", diff, dv)
    c = 2.0 * np.einsum("pk,pk->p", dv, dv) + (alpha1 + alpha2) * h_rate + alpha1 * alpha2 * h
    acc = view.acceleration
    push_i = 2.0 * np.einsum("pk,pk->p", diff, acc[i])  # 2 Δpᵀ a_i
    push_j = 2.0 * np.einsum("pk,pk->p", diff, acc[j])
    scale = view.mass / (2.0 * d)
    unit = diff / d[:, None]
    # sensed with full weight up to (1 − FADE) R, faded in (C¹) over the rest: no jump of
    # the command when a pair enters the sensing range
    onset = fade_in(d, math.sqrt(radius2))
    agent = np.concatenate([i, j])
    normal = np.concatenate([unit, -unit])
    rhs = np.concatenate([(-0.5 * c - push_i) * scale, (-0.5 * c + push_j) * scale])
    return agent, normal, rhs * np.concatenate([onset, onset])


def fade_in(d: np.ndarray, radius: float) -> np.ndarray:
    """1 for d ≤ (1 − FADE) R, 0 at d ≥ R, a cubic smoothstep between (C¹)."""
    s = np.clip((radius - d) / (FADE * radius), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@register("safety", "cbf")
class BarrierFilter(AgentFilterBase):
    """Per-agent HOCBF-QP on h = ‖p_i − p_j‖² − r², the pair's budget split in halves."""

    def __init__(
        self,
        detection_radius: float,
        safe_distance: float,
        alpha1: float = 3.0,
        alpha2: float = 3.0,
        max_force: float | None = None,
    ) -> None:
        R, r = check_radii(detection_radius, safe_distance)
        self.radius = R
        self.safe_distance = r
        self.alpha1 = _positive("alpha1", alpha1, "1/s", "the class-K gain of ψ1 = ḣ + α1 h")
        self.alpha2 = _positive("alpha2", alpha2, "1/s", "the class-K gain of ψ2 = ψ̇1 + α2 ψ1")
        self.max_force = (
            math.inf
            if max_force is None
            else _positive("max_force", max_force, "N", "the largest correction of u_f")
        )

    def __repr__(self) -> str:
        return (
            f"BarrierFilter(detection_radius={self.radius!r}, safe_distance="
            f"{self.safe_distance!r}, alpha1={self.alpha1!r}, alpha2={self.alpha2!r}, "
            f"max_force={self.max_force!r})"
        )

    def agent_correction(self, view: AgentView) -> AgentCorrection:
        n = view.positions.shape[0]
        force = np.zeros((n, 3))
        active = np.zeros(n, dtype=bool)
        infeasible = np.zeros(n, dtype=bool)
        r2, big_r2 = self.safe_distance**2, min(self.radius, view.radius) ** 2
        agent, normal, rhs = pair_constraints(view, r2, self.alpha1, self.alpha2, big_r2)
        tol = 1e-9 * max(1.0, view.mass)
        at_risk = np.zeros(n, dtype=bool)
        at_risk[agent[rhs > tol]] = True
        if not at_risk.any():
            return AgentCorrection(force, active, infeasible)
        sel = at_risk[agent]
        agent, normal, rhs = agent[sel], normal[sel], rhs[sel]
        order = np.argsort(agent, kind="stable")
        agent, normal, rhs = agent[order], normal[order], rhs[order]
        per_agent = np.bincount(agent, minlength=n)
        who = np.flatnonzero(per_agent)
        count = per_agent[who]
        row = np.repeat(np.arange(who.size), count)
        slot = np.arange(agent.size) - np.repeat(np.cumsum(count) - count, count)
        width = int(count.max())
        a = np.zeros((who.size, width, 3))
        b = np.zeros((who.size, width))
        valid = np.zeros((who.size, width), dtype=bool)
        a[row, slot] = normal
        b[row, slot] = rhs
        valid[row, slot] = True
        sol = least_correction(a, b, valid, tol=1e-9)
        x = sol.x
        size = np.sqrt(np.einsum("mk,mk->m", x, x))
        over = size > self.max_force
        if over.any():
            x = x * np.where(over, self.max_force / np.where(over, size, 1.0), 1.0)[:, None]
        force[who] = x
        active[who] = size > 0.0
        infeasible[who] = ~sol.feasible | over
        return AgentCorrection(force, active, infeasible)
