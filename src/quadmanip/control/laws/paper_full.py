"""The paper's full law (45)/(64)/(72): (76)-(78) plus the inertial couplings M_ij q̈_j.

    u_f = M12 φ̈ + M13 α̈ + (76),   u_τ = M21 p̈ + M23 α̈ + (77),   u_α = M31 p̈ + M32 φ̈ + (78)

q̈ cannot be measured; the law estimates it from q̇ and keeps what it needs as memory m
(n_dof entries), as the numpy test oracle does (tests/oracle/team.py,
tests/oracle/integrate.py):

* continuous runs: m is a first-order low-pass filter of q̇ with the φ̇_d filter's time
  constant τ (``memory_time``), ṁ = (q̇ − m)/τ, and q̈ ≈ (q̇ − m)/τ;
* sampled runs: m is the previous sample's q̇, q̈ ≈ (q̇ − m)/T with T the control period,
  and the next m is this sample's q̇.

Both start at m = q̇(0), so q̈ ≈ 0 at the start (the reference's "no estimate yet").
Under sensing noise the estimate is made, like everything a law computes, from the q̇ the
controller sees; the reference path feeds its filter the true q̇ (which no controller has),
so there the two paths differ by the noise's effect on q̈ (3e-4 of the state after 1 s in
tests/integration/test_fault_stages.py's noise case), and agree under every other fault.
"""

from __future__ import annotations

from quadmanip.control.laws.paper_simplified import paper_forces
from quadmanip.control.laws.protocol import AgentSymbols, BaseLaw, LawOutput
from quadmanip.registry import register

__all__ = ["PaperFull"]


@register("law", "full")
class PaperFull(BaseLaw):
    """(45)/(64)/(72) with q̈ estimated from q̇ (memory: n_dof entries)."""

    def memory_size(self, n_dof: int) -> int:
        return n_dof

    def build(self, me: AgentSymbols) -> LawOutput:
        g, m = me.gains, me.memory
        if me.sampled:
            acc = (me.qd - m) / g["period"]
            u, euler_d = paper_forces(me, acc)
            return LawOutput(u=u, euler_desired=euler_d, memory_next=me.qd, memory_start=me.qd)
        acc = (me.qd - m) / g["memory_time"]
        u, euler_d = paper_forces(me, acc)
        return LawOutput(u=u, euler_desired=euler_d, memory_rate=acc, memory_start=me.qd)
