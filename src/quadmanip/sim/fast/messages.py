"""What each agent hears: the cross-agent input w of the per-agent kernel, for the team.

w_i = [−∇_i V − s(t)(L_A(p − δ))_i − (L_B ṗ)_i ; K²_α ⊙ Σ_j a_ij s_α,j] (−∇_i V: the
push Σ_j f_ij of the team's safety filter, the potential by default), computed outside
the kernel from the states the agents exchange: sparse products for large teams, one
dense product W(t) x + c(t) for small ones. :class:`MessageTerms` is that part of
:class:`~quadmanip.sim.fast.team.FastTeam`; :meth:`MessageTerms.set_graphs` swaps the
graphs in force (edge losses and failed agents change them during a run).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.control.references import SoftStart
from quadmanip.sim.fast.graphs import laplacian
from quadmanip.sim.fast.pairs import Pairs
from quadmanip.sim.layout import JOINTS, POSITION


def linear_blocks(
    lap_a: sp.spmatrix,
    lap_b: sp.spmatrix,
    arm: sp.spmatrix,
    n_dof: int,
    width: int,
    k2: np.ndarray,
    lambda_alpha: np.ndarray,
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """(W_pos, W_rest) = (−L_A ⊗ (f ← p), −L_B ⊗ (f ← ṗ) + K²_α A ⊗ (arm ← Λ_α α + α̇)).

    The part of w linear in x is (s(t) W_pos + W_rest) x + c(t); the same blocks, built
    from other matrices, give the Jacobian's corrections for stale messages.
    """
    k, p = n_dof, n_dof - 6
    m = 3 + p

    def block(rows: list[int], cols: list[int], values: np.ndarray) -> sp.csr_matrix:
        return sp.coo_matrix((values, (rows, cols)), shape=(m, width)).tocsr()

    ones = np.ones(3)
    arm_rows = [3 + j for j in range(p)]
    w_pos = sp.kron(-lap_a, block([0, 1, 2], [0, 1, 2], ones), format="csr")
    rest = sp.kron(-lap_b, block([0, 1, 2], [k, k + 1, k + 2], ones), format="csr")
    if p:
        rest = rest + sp.kron(
            arm,
            block(arm_rows, [6 + j for j in range(p)], k2 * lambda_alpha),
            format="csr",
        )
        rest = rest + sp.kron(arm, block(arm_rows, [k + 6 + j for j in range(p)], k2), format="csr")
    return w_pos.tocsr(), rest.tocsr()


class MessageTerms:
    """The team's graphs and messages (mixed into FastTeam, which sets the fields)."""

    n: int
    m: int
    n_dof: int
    width: int
    small: bool
    dense_graphs: bool
    offsets: np.ndarray
    soft_start: SoftStart
    avoidance: tuple[float, float] | None
    k2: np.ndarray
    lambda_alpha: np.ndarray
    # from PairTerms: (positions, pairs, t, velocities) -> −Σ_j f_ij of the safety filter
    avoidance_gradient: Callable[..., np.ndarray]

    def set_graphs(
        self, adjacency_a: sp.spmatrix, adjacency_b: sp.spmatrix, key: Any = None
    ) -> None:
        """Make A and B the graphs in force (the arm coupling follows A); ``key`` names
        the pair for a cache, so that returning to an edge set costs nothing."""
        cache: dict[Any, tuple] = self.__dict__.setdefault("_graph_cache", {})
        if key is not None and key in cache:
            self.__dict__.update(cache[key][1])
            return
        self.adjacency_a = adjacency_a.tocsr()
        self.adjacency_b = adjacency_b.tocsr()
        self.lap_a = laplacian(self.adjacency_a)
        self.lap_b = laplacian(self.adjacency_b)
        arm = self.adjacency_a.copy()
        arm.data = (arm.data > 0).astype(float)
        arm.eliminate_zeros()
        self.arm = arm
        dense = self.dense_graphs
        self._lap_a: Any = self.lap_a.toarray() if dense else self.lap_a
        self._lap_b: Any = self.lap_b.toarray() if dense else self.lap_b
        self._arm: Any = self.arm.toarray() if dense else self.arm
        self._w_pos, self._w_rest = linear_blocks(
            self.lap_a, self.lap_b, self.arm, self.n_dof, self.width, self.k2, self.lambda_alpha
        )
        if self.small:
            self._w_pos_dense = self._w_pos.toarray()
            self._w_rest_dense = self._w_rest.toarray()
        self._linear_cache: dict[Any, tuple[np.ndarray, np.ndarray]] = {}
        if key is not None:
            names = (
                "adjacency_a",
                "adjacency_b",
                "lap_a",
                "lap_b",
                "arm",
                "_lap_a",
                "_lap_b",
                "_arm",
                "_w_pos",
                "_w_rest",
                "_w_pos_dense",
                "_w_rest_dense",
                "_linear_cache",
            )
            cache[key] = (key, {k: self.__dict__[k] for k in names if k in self.__dict__})

    def messages(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        alpha_d: np.ndarray,
        alpha_d_rate: np.ndarray,
        pairs: Pairs,
        x: np.ndarray | None = None,
    ) -> np.ndarray:
        """w (n, 3 + p): what each agent hears from its neighbours and senses within R.

        A small team given its state ``x`` (C-contiguous, [q, q̇, …] per agent) takes the
        linear part as one dense product W(t) x + c(t): the same terms, summed in another
        order (equal to round-off).
        """
        scale = self.soft_start(t)
        if x is not None and self.small:
            w_mat, const = self._linear_part(scale, alpha_d, alpha_d_rate)
            w = (w_mat @ x.reshape(-1) + const).reshape(self.n, self.m)
            if self.avoidance is not None:
                w[:, 0:3] -= self.avoidance_gradient(q[:, POSITION], pairs, t, qd[:, POSITION])
            return w
        return self._explicit_messages(scale, q, qd, alpha_d, alpha_d_rate, pairs, t)

    def _explicit_messages(
        self,
        scale: float,
        q: np.ndarray,
        qd: np.ndarray,
        alpha_d: np.ndarray,
        alpha_d_rate: np.ndarray,
        pairs: Pairs | None,
        t: float = 0.0,
    ) -> np.ndarray:
        """w term by term, as control.position/manipulator write them (sparse for large n)."""
        positions, velocities = q[:, POSITION], qd[:, POSITION]
        w = np.empty((self.n, self.m))
        consensus = self._lap_a @ (positions - self.offsets)
        grad = (
            self.avoidance_gradient(positions, pairs, t, velocities) if pairs is not None else 0.0
        )
        w[:, 0:3] = -grad - scale * consensus - self._lap_b @ velocities
        ref_rate = -self.lambda_alpha * (q[:, JOINTS] - alpha_d) + alpha_d_rate
        w[:, 3:] = self.k2 * (self._arm @ (qd[:, JOINTS] - ref_rate))
        return w

    def _linear_part(
        self, scale: float, alpha_d: np.ndarray, alpha_d_rate: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(W(t), c(t)) of a small team, dense; cached while s(t) and α_d(t) stay put."""
        key = (scale, id(alpha_d), id(alpha_d_rate))
        hit = self._linear_cache.get(key)
        if hit is not None:
            return hit
        w_mat = scale * self._w_pos_dense + self._w_rest_dense
        zeros = np.zeros((self.n, self.n_dof))
        const = self._explicit_messages(scale, zeros, zeros, alpha_d, alpha_d_rate, None)
        out = (w_mat, const.ravel())
        if not alpha_d.flags.writeable:  # a cached (constant) reference: safe to keep
            if len(self._linear_cache) > 8:
                self._linear_cache.clear()
            self._linear_cache[key] = out
        return out
