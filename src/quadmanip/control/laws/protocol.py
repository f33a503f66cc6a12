"""The per-agent law protocol: one agent's controller, written once in CasADi.

A law maps what one agent's controller sees (:class:`AgentSymbols`: its own state and
model terms, its memory, what it hears from the others, its joint reference and its
gains) to what it asks for (:class:`LawOutput`: the generalised force u = [u_f; u_τ; u_α]
of eq. (34), the desired attitude φ_d, and how its memory moves on). The simulator's
kernels (:mod:`quadmanip.sim.fast.symbolic`) compose it with the allocation (70), the
rotor and joint limits and the plant (22), compile it to C and run it for every agent;
a law never sees the kernel, the loop or the other agents' states.

Writing one (a whole law fits in one file)::

    import casadi as ca
    from quadmanip.control.laws import AgentSymbols, BaseLaw, LawOutput, Parameter
    from quadmanip.registry import register

    @register("law", "damped-gravity")
    class DampedGravity(BaseLaw):
        # u = G(q) + [w_f; 0; 0] − k_d q̇: gravity compensation, consensus, damping

        parameters = {"k_d": Parameter(size=1, default=2.0, doc="damping, N·s/m")}

        def build(self, me: AgentSymbols) -> LawOutput:
            heard = ca.vertcat(me.w[0:3], ca.SX.zeros(me.n_dof - 3))
            u = me.terms.gravity + heard - me.gains["k_d"] * me.qd
            return LawOutput(u=u, euler_desired=ca.SX.zeros(3))

and ``control.law = "damped-gravity"`` in a scenario (with the file among its plugins).
A law with memory also says how long it is (``memory_size``) and how it moves on
(``LawOutput.memory_rate`` / ``memory_next``): :mod:`.paper_full` keeps its q̈ estimate so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import casadi as ca

from quadmanip.model.lean import LeanTerms

__all__ = [
    "COMMON_PARAMETERS",
    "AgentLaw",
    "AgentSymbols",
    "BaseLaw",
    "LawOutput",
    "Parameter",
]

#: The entries of the kernel's parameter vector every law can read from ``me.gains``:
#: name -> length (−1: one per joint). The paper's gains (Sec. 5.1; K²_α is applied to the
#: neighbours' sliding variables outside, in w); ``feedforward`` 1 adds φ̇_d to φ̇_r
#: (errata 13); ``rate_on``, ``memory_time`` the φ̇_d filter (:meth:`AgentSymbols.
#: euler_desired_rate`); ``period`` the control period T of sampled runs (0 in
#: continuous ones); the rotor thrust limits and the joint torque limit (±inf: none).
COMMON_PARAMETERS: tuple[tuple[str, int], ...] = (
    ("k_p", 3),
    ("k_phi", 3),
    ("lambda_phi", 3),
    ("k_alpha1", -1),
    ("lambda_alpha", -1),
    ("feedforward", 1),
    ("rate_on", 1),
    ("memory_time", 1),
    ("period", 1),
    ("thrust_low", 1),
    ("thrust_high", 1),
    ("torque_limit", 1),
)


@dataclass(frozen=True)
class Parameter:
    """An entry a law adds to the parameter vector (after the common ones).

    ``size`` is its length (−1: one per joint); ``default`` its value (a number for every
    entry, or one per entry) where the run gives none.
    """

    size: int = 1
    default: float | tuple[float, ...] = 0.0
    doc: str = ""


@dataclass(frozen=True)
class AgentSymbols:
    """What one agent's controller sees, as CasADi SX symbols and expressions.

    ``q``, ``qd`` (n_dof = 6 + p each, ``[x, y, z, φ, θ, ψ, α1 … αp]``): the state as the
    controller knows it (its estimate under sensing noise). ``memory``: the law's own state
    (``memory_size`` entries). ``w`` (3 + p): what it hears and senses, computed outside
    for the whole team: ``w[0:3]`` = −Σ_j ∂V_ij/∂p_i − s(t)(L_A(p − δ))_i − (L_B ṗ)_i and
    ``w[3:]`` = K²_α ⊙ Σ_j a_ij s_α,j (the neighbours' arm sliding variables). ``ref`` (2p):
    [α_d(t), α̇_d(t)]. ``gains``: every entry of the parameter vector by name
    (:data:`COMMON_PARAMETERS` and the law's own). ``terms``: M, C, G (and the bias
    C q̇ + G) at (q, q̇). ``euler_memory`` (3): the φ_d filter state the loop keeps.
    ``sampled``: the law runs at a fixed rate (its memory steps) or continuously (its
    memory flows).
    """

    q: ca.SX
    qd: ca.SX
    memory: ca.SX
    w: ca.SX
    ref: ca.SX
    gains: Mapping[str, ca.SX]
    terms: LeanTerms
    euler_memory: ca.SX
    sampled: bool
    n_joints: int

    @property
    def n_dof(self) -> int:
        return 6 + self.n_joints

    @property
    def alpha_d(self) -> ca.SX:
        """α_d(t), the joint reference (p)."""
        return self.ref[0 : self.n_joints]

    @property
    def alpha_d_rate(self) -> ca.SX:
        """α̇_d(t) (p)."""
        return self.ref[self.n_joints : 2 * self.n_joints]

    def euler_desired_rate(self, euler_desired: ca.SX) -> ca.SX:
        """φ̇_d as the loop estimates it for (64) (errata 9): (φ_d − z)/τ with z the first-
        order filter state of φ_d and τ = ``memory_time`` ("dirty derivative"; continuous
        runs integrate z, sampled runs discretise it exactly); 0 when ``rate_on`` is 0."""
        g = self.gains
        return g["rate_on"] * (euler_desired - self.euler_memory) / g["memory_time"]


@dataclass(frozen=True)
class LawOutput:
    """What one agent's law asks for.

    ``u`` (n_dof): the desired generalised force [u_f; u_τ; u_α] of eq. (34), before the
    allocation (70) and the actuator limits. ``euler_desired`` (3): φ_d, logged, and the
    input of the φ̇_d filter. For a law with memory: ``memory_rate`` its time derivative
    (continuous runs), ``memory_next`` its value at the next sample (sampled runs; the
    law sees which in ``me.sampled`` and need give only that one), and ``memory_start``
    its value at the run's start, an expression of ``me.q``, ``me.qd`` (None: zeros).
    """

    u: ca.SX
    euler_desired: ca.SX
    memory_rate: ca.SX | None = None
    memory_next: ca.SX | None = None
    memory_start: ca.SX | None = None


@runtime_checkable
class AgentLaw(Protocol):
    """One agent's control law (registered with ``@register("law", NAME)``).

    ``parameters``: the entries it adds to the parameter vector (name -> :class:`Parameter`),
    read from ``me.gains`` like the common ones. ``memory_size(n_dof)``: the length of its
    memory. ``build(me)``: its expressions, once, for one agent of any team.
    """

    parameters: Mapping[str, Parameter]

    def memory_size(self, n_dof: int) -> int: ...

    def build(self, me: AgentSymbols) -> LawOutput: ...


class BaseLaw:
    """Defaults for a law: no extra parameters, no memory; subclasses write ``build``."""

    parameters: ClassVar[Mapping[str, Parameter]] = {}

    def memory_size(self, n_dof: int) -> int:
        return 0

    def build(self, me: AgentSymbols) -> LawOutput:
        raise NotImplementedError
