"""The reward's terms per agent, batched over every agent of every world (docs/rl.md).

r_i = −Σ_k w_k c_k,i per control step with the weights of
:class:`~quadmanip.envs.options.RewardWeights`; each c_k,i is returned too (the
environments' ``info``), so a learner's effect can be read term by term.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from quadmanip.envs.options import RewardWeights

__all__ = ["TERMS", "TERM_CAP", "RewardTerms"]

#: Each term is capped here (and NaN, a diverged world's, is the cap): one step's cost
#: stays bounded, so a learner's value estimate survives the terminal step.
TERM_CAP = 100.0
#: The terms, in RewardWeights' order.
TERMS = tuple(f.name for f in dataclasses.fields(RewardWeights))


class RewardTerms:
    """The terms for W worlds of one world's graph ``adjacency`` (n × n, A).

    ``hover`` (R,): the rotor thrusts that hold one robot level; ``weight``: their sum (N).
    """

    def __init__(
        self,
        num_worlds: int,
        adjacency: sp.spmatrix,
        hover: np.ndarray,
        weights: RewardWeights,
    ) -> None:
        a = sp.csr_matrix(adjacency)
        sym = sp.triu(((a + a.T) > 0).astype(float), k=1).tocoo()  # the edges i < j
        n = a.shape[0]
        base = (np.arange(num_worlds) * n)[:, None]
        self.ei = (base + sym.row).ravel().astype(np.intp)
        self.ej = (base + sym.col).ravel().astype(np.intp)
        self.n_total = num_worlds * n
        degree = np.bincount(self.ei, minlength=self.n_total) + np.bincount(
            self.ej, minlength=self.n_total
        )
        self.degree = np.maximum(degree, 1)
        self.hover = np.asarray(hover, dtype=float)
        self.weight = float(self.hover.sum())
        self.weights = np.array([getattr(weights, name) for name in TERMS])

    def __call__(
        self,
        x: np.ndarray,
        n_dof: int,
        offsets: np.ndarray,
        joint_targets: np.ndarray,
        collided: np.ndarray,
        push: np.ndarray,
        thrusts: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(reward (W·n,), terms (W·n, len(TERMS))) at the state x after the step, with
        the thrusts held over it and the safety filter's push Σ_j f_ij (W·n, 3) at x."""
        p = x[:, 0:3]
        form = p - offsets
        edge = np.linalg.norm(form[self.ei] - form[self.ej], axis=1)
        formation = (
            np.bincount(self.ei, edge, self.n_total) + np.bincount(self.ej, edge, self.n_total)
        ) / self.degree
        joint = np.linalg.norm(x[:, 6:n_dof] - joint_targets, axis=1)
        safety = np.linalg.norm(push, axis=1) / self.weight
        effort = np.mean((thrusts / self.hover - 1.0) ** 2, axis=1)
        tilt = x[:, 3] ** 2 + x[:, 4] ** 2
        terms = np.stack([formation, joint, collided.astype(float), safety, effort, tilt], axis=1)
        terms = np.clip(np.nan_to_num(terms, nan=TERM_CAP), 0.0, TERM_CAP)
        return -(terms @ self.weights), terms
