"""Agent pairs and the avoidance term of the fast path: eqs. (42)-(44) over a pair list.

:class:`PairTerms` is the part of :class:`~quadmanip.sim.fast.team.FastTeam` that finds
the pairs (every pair for small teams, a k-d tree Verlet list for large ones) and turns
them into the avoidance gradient Σ_j ∂V_ij/∂p_i and its Hessian blocks for the Jacobian.
Two sensing faults act here: a sensing range (``reach``: detection fades in over the
range's outer 10 %, :func:`quadmanip.sim.faults.sensing.range_fade`) and agents that do
no avoidance of their own (``mute``: hovering failed agents; the others still avoid them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from quadmanip.sim.faults.sensing import range_fade


@dataclass
class Pairs:
    """Agent pairs (i < j) with squared distances d²: those within the search radius, or
    (``complete``, small teams) every pair."""

    i: np.ndarray
    j: np.ndarray
    d2: np.ndarray
    tree: cKDTree | None = None
    diff: np.ndarray | None = None  # p_i − p_j, (P, 3)
    complete: bool = False  # every pair i < j (small teams), not only those within R

    def min_distance(self, positions: np.ndarray) -> float:
        """The smallest distance between two agents (exact, also with no pair found)."""
        if positions.shape[0] < 2:
            return float("inf")
        if self.d2.size:
            return math.sqrt(float(self.d2.min()))
        tree = self.tree if self.tree is not None else cKDTree(positions)
        d, _ = tree.query(positions, k=2)
        return float(d[:, 1].min())

    def closest(self) -> int:
        return int(np.argmin(self.d2))


def flat_index(rows: np.ndarray, cols: np.ndarray, ncols: int) -> np.ndarray:
    return (rows * ncols + cols).astype(np.intp)


class PairTerms:
    """Pair search and avoidance for a team (mixed into FastTeam, which sets the fields)."""

    n: int
    m: int
    width: int
    small: bool
    avoidance: tuple[float, float] | None
    search_radius: float
    skin: float
    list_builds: int
    _candidates: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    _pair_i: np.ndarray
    _pair_j: np.ndarray
    _incidence: np.ndarray
    #: sensing range below R (None: every agent within R is sensed)
    reach: float | None = None
    #: agents that do no avoidance of their own (None: all do)
    mute: np.ndarray | None = None

    def _init_pairs(self) -> None:
        if self.small:
            i, j = np.triu_indices(self.n, k=1)
            self._pair_i, self._pair_j = i.astype(np.intp), j.astype(np.intp)
            # (P, n) incidence: row k has +1 at i_k and −1 at j_k, so diff = E p
            self._incidence = np.zeros((i.size, self.n))
            self._incidence[np.arange(i.size), i] = 1.0
            self._incidence[np.arange(i.size), j] = -1.0

    def pairs(self, positions: np.ndarray) -> Pairs:
        """Pairs i < j with d²: every pair for a small team (the potential is zero beyond
        R anyway), else those within the search radius (R, or r without avoidance)."""
        if self.small:
            diff = self._incidence @ positions
            d2 = np.einsum("ij,ij->i", diff, diff)
            return Pairs(self._pair_i, self._pair_j, d2, None, diff, complete=True)
        big_r = self.search_radius
        tree = None
        cand = self._candidates
        if cand is not None:
            moved = positions - cand[2]
            if np.einsum("ij,ij->i", moved, moved).max() > (0.5 * self.skin) ** 2:
                cand = None
        if cand is None:
            # Verlet list: every pair within R + skin, valid until some agent has moved
            # skin/2, so each pair within R is in it (exact, and rebuilt rarely).
            tree = cKDTree(positions)
            found = tree.query_pairs((big_r + self.skin) * (1.0 + 1e-9), output_type="ndarray")
            cand = (found[:, 0].astype(np.intp), found[:, 1].astype(np.intp), positions.copy())
            self._candidates = cand
            self.list_builds += 1
        i, j = cand[0], cand[1]
        diff = positions[i] - positions[j]
        d2 = np.einsum("ij,ij->i", diff, diff)
        keep = d2 <= big_r * big_r
        if not keep.all():
            i, j, d2, diff = i[keep], j[keep], d2[keep], diff[keep]
        return Pairs(i, j, d2, tree, diff)

    def _coefficients(self, d2: np.ndarray, slope: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """c(d²) of eq. (43), ∂V_ij/∂p_i = c (p_i − p_j), and (``slope``) dc/d(d²); with a
        sensing range, c times its detection factor (and the product's slope)."""
        assert self.avoidance is not None
        big_r, r = self.avoidance
        R2, r2 = big_r * big_r, r * r
        inside = (d2 > r2) & (d2 < R2)
        safe = np.where(inside, d2, 0.5 * (R2 + r2))
        den = safe - r2
        den3 = den * den * den
        c = np.where(inside, 4.0 * (R2 - r2) * (safe - R2) / den3, 0.0)
        dc = None
        if slope:
            dc = np.where(inside, 4.0 * (R2 - r2) * (3.0 * R2 - 2.0 * safe - r2) / (den3 * den),
                          0.0)
        if self.reach is not None:
            d = np.sqrt(d2)
            fade, dfade = range_fade(d, self.reach)
            if dc is not None:  # d(c f)/d(d²) = c' f + c f'(d) / (2d)
                dc = dc * fade + c * dfade / (2.0 * np.where(d > 0.0, d, 1.0))
            c = c * fade
        return c, dc

    def avoidance_gradient(self, positions: np.ndarray, pairs: Pairs) -> np.ndarray:
        """Σ_{j≠i} ∂V_ij/∂p_i of eq. (43), (n, 3); zeros without avoidance."""
        n = positions.shape[0]
        if self.avoidance is None or pairs.i.size == 0:
            return np.zeros((n, 3))
        big_r = self.avoidance[0]
        if pairs.complete and pairs.d2.min() >= big_r * big_r:
            return np.zeros((n, 3))  # nobody within R (c = 0 for every pair)
        c, _ = self._coefficients(pairs.d2, slope=False)
        diff = pairs.diff if pairs.diff is not None else positions[pairs.i] - positions[pairs.j]
        force = c[:, None] * diff
        if pairs.complete:
            grad = self._incidence.T @ force  # eq. (44): +force on i, −force on j
        else:
            grad = np.empty((n, 3))
            for axis in range(3):
                f = force[:, axis]
                grad[:, axis] = np.bincount(pairs.i, f, n) - np.bincount(pairs.j, f, n)
        if self.mute is not None:
            grad[self.mute] = 0.0
        return grad

    def _pair_blocks(self, positions: np.ndarray, pairs: Pairs) -> np.ndarray:
        """B_ij = ∂(∂V_ij/∂p_i)/∂p_i = c I + 2 c' d dᵀ, d = p_i − p_j, for each pair (P, 3, 3)."""
        c, dc = self._coefficients(pairs.d2, slope=True)
        assert dc is not None
        d = pairs.diff if pairs.diff is not None else positions[pairs.i] - positions[pairs.j]
        blocks = (2.0 * dc)[:, None, None] * d[:, :, None] * d[:, None, :]
        blocks[:, [0, 1, 2], [0, 1, 2]] += c[:, None]
        return blocks

    def _row_weights(self, pairs: Pairs) -> tuple[Any, Any]:
        """(for row i, for row j) of each pair: 0 where that agent does no avoidance."""
        if self.mute is None:
            return 1.0, 1.0
        keep = (~self.mute).astype(float)
        return keep[pairs.i][:, None, None], keep[pairs.j][:, None, None]

    def add_hessian_dense(self, dw: np.ndarray, positions: np.ndarray, pairs: Pairs,
                          flat: dict[str, np.ndarray]) -> None:
        """Add the potential's part of ∂w/∂x to the dense ``dw`` (small teams, all pairs)."""
        blocks = self._pair_blocks(positions, pairs)
        wi, wj = self._row_weights(pairs)
        out = dw.reshape(-1)
        for key, value in (("ii", -wi * blocks), ("ij", wi * blocks), ("jj", -wj * blocks),
                           ("ji", wj * blocks)):
            np.add.at(out, flat[key].ravel(), np.broadcast_to(value, blocks.shape).ravel())

    def hessian_sparse(self, positions: np.ndarray, pairs: Pairs) -> sp.csr_matrix:
        """∂w_f/∂p from the potential: +B_ij off the diagonal, −Σ_j B_ij on it."""
        n, m, width = self.n, self.m, self.width
        blocks = self._pair_blocks(positions, pairs)
        wi, wj = self._row_weights(pairs)
        bi = np.broadcast_to(wi * blocks, blocks.shape)
        bj = np.broadcast_to(wj * blocks, blocks.shape)
        a, b = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        i, j = pairs.i[:, None, None], pairs.j[:, None, None]
        rows = np.concatenate([i * m + a, i * m + a, j * m + a, j * m + a]).ravel()
        cols = np.concatenate([i * width + b, j * width + b, j * width + b, i * width + b]).ravel()
        vals = np.concatenate([-bi, bi, -bj, bj]).ravel()
        return sp.coo_matrix((vals, (rows, cols)), shape=(n * m, n * width)).tocsr()
