"""What each agent observes: its own state, arm and targets, and its neighbours, padded.

An agent's observation (float32, fixed length; docs/rl.md) is

* own: q_i = [p, φ, θ, ψ, α] (6 + p), q̇_i (6 + p), its offset δ_i (3), its joint
  targets α_d,i(t) (p), and the elapsed fraction of the episode (1);
* per neighbour slot (K of them): p_j − p_i (3), ṗ_j − ṗ_i (3), the formation error of
  the pair (p_j − δ_j) − (p_i − δ_i) (3) and 1 where the slot holds an agent (1); empty
  slots are zeros.

Neighbours are those of the communication graph A (what the paper's agent hears, eq. 45),
or with an ``observation_radius`` the agents of its own world within that range, nearest
first. Every array has the W·n agents of all worlds on its leading axis (world-major).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["SLOT", "Observer", "OBS_BOUND"]

#: Length of one neighbour slot.
SLOT = 10
#: Observations are clipped to ±OBS_BOUND and NaN becomes +OBS_BOUND (a diverged world's
#: last observation stays inside the observation space; sim.monitor's divergence bound).
OBS_BOUND = 1e6


class Observer:
    """Observations of W worlds of n agents each (n_dof = 6 + p coordinates per agent).

    ``adjacency``: one world's communication graph A (n × n); ``radius``: observe by range
    instead (m); ``slots``: neighbour slots K (None: the largest degree of A, or n − 1).
    """

    def __init__(
        self,
        num_worlds: int,
        n: int,
        n_dof: int,
        adjacency: sp.spmatrix,
        radius: float | None = None,
        slots: int | None = None,
    ) -> None:
        self.num_worlds, self.n, self.n_dof = num_worlds, n, n_dof
        self.p = n_dof - 6
        self.radius = radius
        adj = sp.csr_matrix(adjacency)
        adj.setdiag(0.0)
        adj.eliminate_zeros()
        degree = int(np.diff(adj.indptr).max(initial=0))
        self.slots = slots if slots is not None else (n - 1 if radius is not None else degree)
        self.own_size = 2 * n_dof + 3 + self.p + 1
        self.size = self.own_size + SLOT * self.slots
        # graph neighbours of one world, padded with -1, then for every world (global index)
        table = np.full((n, self.slots), -1, dtype=np.intp)
        for i in range(n):  # once, at construction
            cols = adj.indices[adj.indptr[i] : adj.indptr[i + 1]]
            cols = np.sort(cols)[: self.slots]
            table[i, : cols.size] = cols
        base = (np.arange(num_worlds) * n)[:, None, None]
        self._graph = np.where(table[None] >= 0, table[None] + base, -1).reshape(-1, self.slots)

    def _range_table(self, positions: np.ndarray) -> np.ndarray:
        """(W·n, K) the agents of the same world within the radius, nearest first (-1: none)."""
        w, n, k = self.num_worlds, self.n, self.slots
        p = positions.reshape(w, n, 3)
        d2 = np.einsum("wijc,wijc->wij", p[:, None] - p[:, :, None], p[:, None] - p[:, :, None])
        d2 = np.where(np.isfinite(d2), d2, np.inf)
        d2[:, np.arange(n), np.arange(n)] = np.inf
        assert self.radius is not None
        d2[d2 > self.radius * self.radius] = np.inf
        order = np.argsort(d2, axis=2, kind="stable")[:, :, :k]
        present = np.take_along_axis(d2, order, axis=2) < np.inf
        index = order + (np.arange(w) * n)[:, None, None]
        return np.where(present, index, -1).reshape(w * n, k)

    def __call__(
        self,
        x: np.ndarray,
        offsets: np.ndarray,
        joint_targets: np.ndarray,
        elapsed: np.ndarray,
    ) -> np.ndarray:
        """(W·n, size) float32 from the state x (W·n, 2 n_dof), the offsets δ (W·n, 3), the
        joint targets α_d(t) (W·n, p) and each agent's elapsed fraction (W·n,)."""
        k, p, rows = self.n_dof, self.p, x.shape[0]
        out = np.zeros((rows, self.size))
        out[:, : 2 * k] = x[:, : 2 * k]
        out[:, 2 * k : 2 * k + 3] = offsets
        out[:, 2 * k + 3 : 2 * k + 3 + p] = joint_targets
        out[:, 2 * k + 3 + p] = elapsed
        if self.slots:
            table = self._graph if self.radius is None else self._range_table(x[:, 0:3])
            present = table >= 0
            j = np.where(present, table, 0)
            slot = out[:, self.own_size :].reshape(rows, self.slots, SLOT)
            pos, vel = x[:, 0:3], x[:, k : k + 3]
            form = pos - offsets
            slot[:, :, 0:3] = pos[j] - pos[:, None]
            slot[:, :, 3:6] = vel[j] - vel[:, None]
            slot[:, :, 6:9] = form[j] - form[:, None]
            slot[:, :, 9] = 1.0
            slot *= present[:, :, None]
        np.nan_to_num(out, copy=False, nan=OBS_BOUND, posinf=OBS_BOUND, neginf=-OBS_BOUND)
        np.clip(out, -OBS_BOUND, OBS_BOUND, out=out)
        return out.astype(np.float32)
