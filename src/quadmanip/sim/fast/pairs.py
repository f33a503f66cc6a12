"""Agent pairs and the safety filter of the fast path (the potential (42)-(44) by default).

:class:`PairTerms` is the part of :class:`~quadmanip.sim.fast.team.FastTeam` that finds
the pairs (every pair for small teams, a k-d tree Verlet list for large ones) and turns
them, through the team's safety filter (:mod:`quadmanip.control.safety`; the built-in
"apf" computes the potential with :mod:`quadmanip.control.avoidance`'s code), into the
push Σ_j f_ij on each agent's command and its Jacobian blocks (the potential's Hessian).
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

from quadmanip.control.safety import (
    ArtificialPotential,
    PairView,
    SafetyFilter,
    numeric_pair_jacobian,
    pair_view,
)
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
    t: float = 0.0  # the evaluation's time and velocity estimates (for the safety filter)
    velocities: np.ndarray | None = None
    view: PairView | None = None  # what the pairs' agents know (built once, on first use)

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
    _neg_incidence: np.ndarray
    #: sensing range below R (None: every agent within R is sensed)
    reach: float | None = None
    #: agents that do no avoidance of their own (None: all do)
    mute: np.ndarray | None = None
    #: the safety filter (None with ``avoidance`` set: the potential "apf" of (R, r))
    safety: SafetyFilter | None = None
    safe_distance: float
    n_dof: int

    def _init_pairs(self) -> None:
        if self.small:
            i, j = np.triu_indices(self.n, k=1)
            self._pair_i, self._pair_j = i.astype(np.intp), j.astype(np.intp)
            # (P, n) incidence: row k has +1 at i_k and −1 at j_k, so diff = E p
            self._incidence = np.zeros((i.size, self.n))
            self._incidence[np.arange(i.size), i] = 1.0
            self._incidence[np.arange(i.size), j] = -1.0
            # −E: −Σ_j f_ij = (−E)ᵀ f in one product, the same bits as Eᵀ (−f)
            self._neg_incidence = -self._incidence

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

    def use_filter(self, flt: SafetyFilter | None) -> None:
        """Make ``flt`` the team's safety filter (None: none); it sets the search radius.

        A team built with ``avoidance = (R, r)`` and no filter runs the potential "apf".
        """
        radius = float(flt.radius) if flt is not None else self.safe_distance
        self.safety = flt
        self.avoidance = (radius, self.safe_distance) if flt is not None else None
        if radius != self.search_radius:  # the Verlet skin keeps its proportion
            self.skin *= radius / self.search_radius
            self.search_radius = radius
            self._candidates = None

    def _filter(self) -> SafetyFilter | None:
        if self.safety is None and self.avoidance is not None:
            self.safety = ArtificialPotential(*self.avoidance)
        return self.safety

    def _view(
        self, pairs: Pairs, positions: np.ndarray, flt: SafetyFilter | None = None
    ) -> PairView:
        """What the pairs' agents know of each other (built once per evaluation) for
        ``flt`` (default: the team's filter)."""
        view = pairs.view
        if view is None:
            if flt is None:
                flt = self._filter()
            velocities = None
            if flt is not None and flt.reads_velocity:
                velocities = pairs.velocities
                if velocities is None:
                    velocities = np.zeros_like(positions)
            view = pair_view(
                pairs.t, pairs.i, pairs.j, positions, velocities, diff=pairs.diff, d2=pairs.d2
            )
            pairs.view = view
        return view

    def _fade(self, pairs: Pairs) -> tuple[np.ndarray, np.ndarray] | None:
        """A sensing range's detection factor per pair and its slope df/dd (None: no range)."""
        if self.reach is None:
            return None
        return range_fade(np.sqrt(pairs.d2), self.reach)

    def avoidance_gradient(
        self,
        positions: np.ndarray,
        pairs: Pairs,
        t: float = 0.0,
        velocities: np.ndarray | None = None,
    ) -> np.ndarray:
        """−Σ_j f_ij, the safety filter's push on each agent with its sign reversed (for
        the potential: Σ_{j≠i} ∂V_ij/∂p_i of eq. 43), (n, 3); zeros without a filter.

        ``w`` subtracts it, as (45) subtracts the gradient: the built-in's numbers are
        those of the potential's own code to the last bit.
        """
        n = positions.shape[0]
        flt = self.safety if self.safety is not None else self._filter()
        if flt is None or pairs.i.size == 0:
            return np.zeros((n, 3))
        pairs.t, pairs.velocities, pairs.view = t, velocities, None
        if pairs.complete and pairs.d2.min() >= self.search_radius * self.search_radius:
            return np.zeros((n, 3))  # nobody within the filter's radius
        push = flt.pair_force(self._view(pairs, positions, flt))
        shape = (pairs.i.size, 3)
        if push.__class__ is not np.ndarray or push.dtype != np.float64 or push.shape != shape:
            push = np.asarray(push, dtype=float)
            if push.shape != shape:
                raise ValueError(
                    f"avoidance.kind: the safety filter's pair_force returned shape "
                    f"{push.shape} for {pairs.i.size} pairs; it must be (P, 3)"
                )
        if self.reach is not None:  # a sensing range's detection factor
            push = push * range_fade(np.sqrt(pairs.d2), self.reach)[0][:, None]
        # the gradient is −push on i and +push on j (for the potential: c (p_i − p_j) on i,
        # eq. 44); negating the incidence instead of the forces gives the same bits
        if pairs.complete:
            grad = self._neg_incidence.T @ push
        else:
            grad = np.empty((n, 3))
            for axis in range(3):
                f = push[:, axis]
                grad[:, axis] = np.bincount(pairs.j, f, n) - np.bincount(pairs.i, f, n)
        if self.mute is not None:
            grad[self.mute] = 0.0
        return grad

    def _pair_blocks(
        self, positions: np.ndarray, pairs: Pairs
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(B_p, B_v) = (−∂f_ij/∂p_i, −∂f_ij/∂v_i) per pair (P, 3, 3); for the potential
        B_p = c I + 2 c' d dᵀ, d = p_i − p_j, its Hessian block. A filter without a
        Jacobian of its own is differenced (control.safety.numeric_pair_jacobian)."""
        flt = self._filter()
        assert flt is not None
        view = self._view(pairs, positions)
        answer = flt.pair_jacobian(view)
        if answer is None:
            answer = numeric_pair_jacobian(flt, view)
        dp, dv = answer
        bp, bv = -np.asarray(dp, dtype=float), (None if dv is None else -np.asarray(dv, float))
        fade = self._fade(pairs)
        if fade is not None:  # ∂(f φ)/∂p_i = φ ∂f/∂p_i + φ'(d) f dᵀ/d
            phi, slope = fade
            d = np.sqrt(pairs.d2)
            push = np.asarray(flt.pair_force(view), dtype=float)
            unit = view.diff / np.where(d > 0.0, d, 1.0)[:, None]
            outer = push[:, :, None] * unit[:, None, :]
            bp = phi[:, None, None] * bp - slope[:, None, None] * outer
            if bv is not None:
                bv = phi[:, None, None] * bv
        return bp, bv

    def _row_weights(self, pairs: Pairs) -> tuple[Any, Any]:
        """(for row i, for row j) of each pair: 0 where that agent does no avoidance."""
        if self.mute is None:
            return 1.0, 1.0
        keep = (~self.mute).astype(float)
        return keep[pairs.i][:, None, None], keep[pairs.j][:, None, None]

    def add_hessian_dense(
        self, dw: np.ndarray, positions: np.ndarray, pairs: Pairs, flat: dict[str, np.ndarray]
    ) -> None:
        """Add the filter's part of ∂w/∂x to the dense ``dw`` (small teams, all pairs);
        ``flat``: where each pair's 3×3 position block goes (velocity blocks: n_dof on)."""
        wi, wj = self._row_weights(pairs)
        out = dw.reshape(-1)
        for shift, blocks in zip((0, self.n_dof), self._pair_blocks(positions, pairs), strict=True):
            if blocks is None:
                continue
            for key, value in (
                ("ii", -wi * blocks),
                ("ij", wi * blocks),
                ("jj", -wj * blocks),
                ("ji", wj * blocks),
            ):
                if value.shape != blocks.shape:  # a muted agent's row weights
                    value = np.broadcast_to(value, blocks.shape)
                np.add.at(out, flat[key].ravel() + shift, value.ravel())

    def hessian_sparse(self, positions: np.ndarray, pairs: Pairs) -> sp.csr_matrix:
        """∂w_f/∂x from the filter: +B_ij off the diagonal, −Σ_j B_ij on it (positions, and
        velocities for a filter that reads them)."""
        n, m, width = self.n, self.m, self.width
        wi, wj = self._row_weights(pairs)
        a, b = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        i, j = pairs.i[:, None, None], pairs.j[:, None, None]
        rows = np.concatenate([i * m + a, i * m + a, j * m + a, j * m + a]).ravel()
        out = sp.csr_matrix((n * m, n * width))
        for shift, blocks in zip((0, self.n_dof), self._pair_blocks(positions, pairs), strict=True):
            if blocks is None:
                continue
            bi = np.broadcast_to(wi * blocks, blocks.shape)
            bj = np.broadcast_to(wj * blocks, blocks.shape)
            cols = (
                np.concatenate([i * width + b, j * width + b, j * width + b, i * width + b]).ravel()
                + shift
            )
            vals = np.concatenate([-bi, bi, -bj, bj]).ravel()
            part = sp.coo_matrix((vals, (rows, cols)), shape=(n * m, n * width)).tocsr()
            out = part if shift == 0 else out + part
        return out
