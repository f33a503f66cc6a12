"""Many tiny QPs at once: the least correction that satisfies each agent's constraints.

Each agent k solves  min ‖x‖²  s.t.  a_kcᵀ x ≥ b_kc  (x ∈ R³, c over its constraints), the
projection of the origin onto a polyhedron. Its solution is the least-norm point of the
affine set {a_cᵀ x = b_c, c ∈ S} for an active set S of at most three linearly independent
constraints, so a working-set method with the active sets enumerated is exact:

1. the working set W starts as the constraints that x = 0 violates;
2. every subset S ⊆ W of size 1-3 gives a candidate x_S = A_Sᵀ (A_S A_Sᵀ)⁻¹ b_S (in
   closed form; skipped when A_S A_Sᵀ is singular); the least-norm candidate feasible for
   all of W solves the problem restricted to W (its feasible set contains the full one,
   and holds its optimum);
3. if that candidate violates a constraint outside W, those join W and (2) repeats; else
   it is the optimum of the full problem.

No candidate feasible for W means the problem is infeasible; the agent then gets the
candidate of least worst violation (best effort) and is reported. All agents run in
lock step as numpy arrays ((agents, subsets, 3)); W rarely holds more than two or three
constraints. Against a general solver called once per agent (``quadprog``, which the
tests check it against) it wins from some tens of problems per call on, as a large team
has (benchmarks/safety.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

__all__ = ["QPSolution", "least_correction"]

#: Gram determinants of unit rows below this are treated as dependent (parallel) sets.
SINGULAR = 1e-12
#: From this many problems on, each working-set size is solved in its own call.
GROUP_MIN = 32


@dataclass(frozen=True)
class QPSolution:
    """x (N, 3) per problem, ``feasible`` (N,) bool, and the working-set ``rounds`` run."""

    x: np.ndarray
    feasible: np.ndarray
    rounds: int


@lru_cache(maxsize=64)
def _subsets(width: int, size: int) -> np.ndarray:
    """Every ``size``-subset of range(width), as rows of an (C, size) index array."""
    return np.array(list(combinations(range(width), size)), dtype=np.intp).reshape(-1, size)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u × v over the last axis (np.cross's axis handling costs more than the product)."""
    out = np.empty(np.broadcast_shapes(u.shape, v.shape))
    out[..., 0] = u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1]
    out[..., 1] = u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2]
    out[..., 2] = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return out


def _candidates(a: np.ndarray, b: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x_S (M, C, 3) for every subset S of 1-3 valid constraints, and whether it exists.

    Closed forms (no batched linear algebra calls, whose overhead dominates 3 × 3 work):
    one row, x = b a/‖a‖²; two, λ from the 2 × 2 Gram system by Cramer's rule; three,
    the unique point x = Σ b_k (a_l × a_m)/(a_1 · (a_2 × a_3)) on all three planes.
    """
    width = a.shape[1]
    xs, ok = [], []
    for size in range(1, min(3, width) + 1):
        idx = _subsets(width, size)
        usable = valid[:, idx].all(axis=-1)  # (M, C)
        rows = [a[:, idx[:, k]] for k in range(size)]  # each (M, C, 3)
        rhs = [b[:, idx[:, k]] for k in range(size)]  # each (M, C)
        if size == 1:
            g = (rows[0] * rows[0]).sum(-1)
            usable &= g > SINGULAR
            x = (rhs[0] / np.where(usable, g, 1.0))[..., None] * rows[0]
        elif size == 2:
            a1, a2 = rows
            g11, g22, g12 = (a1 * a1).sum(-1), (a2 * a2).sum(-1), (a1 * a2).sum(-1)
            det = g11 * g22 - g12 * g12
            usable &= det > SINGULAR * g11 * g22
            det = np.where(usable, det, 1.0)
            l1 = (g22 * rhs[0] - g12 * rhs[1]) / det
            l2 = (g11 * rhs[1] - g12 * rhs[0]) / det
            x = l1[..., None] * a1 + l2[..., None] * a2
        else:
            a1, a2, a3 = rows
            c23, c31, c12 = _cross(a2, a3), _cross(a3, a1), _cross(a1, a2)
            det = (a1 * c23).sum(-1)
            scale = np.sqrt((a1 * a1).sum(-1) * (a2 * a2).sum(-1) * (a3 * a3).sum(-1))
            usable &= det * det > SINGULAR * scale * scale
            det = np.where(usable, det, 1.0)
            x = (rhs[0][..., None] * c23 + rhs[1][..., None] * c31 + rhs[2][..., None] * c12) / det[
                ..., None
            ]
        xs.append(x)
        ok.append(usable)
    return np.concatenate(xs, axis=1), np.concatenate(ok, axis=1)


def _solve_working(
    a: np.ndarray, b: np.ndarray, working: np.ndarray, tol: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The least-norm x feasible for the working constraints of each problem (M rows)."""
    count = working.sum(axis=1)
    width = int(count.max())
    if width == 1 and count.min() == 1:  # one constraint: the projection onto it
        k = np.argmax(working, axis=1)
        rows = np.arange(a.shape[0])
        ak, bk = a[rows, k], b[rows, k]
        g = np.einsum("mk,mk->m", ak, ak)
        usable = g > SINGULAR
        return (bk / np.where(usable, g, 1.0))[:, None] * ak, usable
    # gather each row's working constraints to the front (stable), padded with invalid
    order = np.argsort(~working, axis=1, kind="stable")[:, :width]
    aw = np.take_along_axis(a, order[..., None], axis=1)
    bw = np.take_along_axis(b, order, axis=1)
    vw = np.take_along_axis(working, order, axis=1)
    xs, ok = _candidates(aw, bw, vw)
    slack = np.einsum("mck,mjk->mcj", xs, aw) - bw[:, None, :]  # (M, C, width)
    violation = np.where(vw[:, None, :], -slack, -np.inf).max(axis=-1)  # worst, per candidate
    violation = np.where(ok, violation, np.inf)
    norm = np.einsum("mck,mck->mc", xs, xs)
    feasible = violation <= tol[:, None] * (1.0 + np.sqrt(norm))  # round-off grows with ‖x‖
    best = np.argmin(np.where(feasible, norm, np.inf), axis=1)
    fallback = np.argmin(violation, axis=1)
    found = feasible.any(axis=1)
    pick = np.where(found, best, fallback)
    rows = np.arange(a.shape[0])
    return xs[rows, pick], found


def least_correction(
    a: np.ndarray, b: np.ndarray, valid: np.ndarray, tol: float = 1e-9
) -> QPSolution:
    """Solve min ‖x‖² s.t. a[k, c]·x ≥ b[k, c] (c with ``valid[k, c]``) for every k.

    ``a`` (N, K, 3), ``b`` (N, K), ``valid`` (N, K) bool (padding rows are False).
    Infeasible problems (``feasible`` False) get the candidate of least worst violation.
    ``tol``: the feasibility tolerance, relative to max(1, |b|) of the problem and to
    1 + ‖x‖ of the candidate (rows of about unit length, as the CBF's are).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    n = a.shape[0]
    x = np.zeros((n, 3))
    feasible = np.ones(n, dtype=bool)
    scale = tol * np.maximum(1.0, np.where(valid, np.abs(b), 0.0).max(axis=1, initial=0.0))
    working = valid & (b > scale[:, None])
    todo = np.flatnonzero(working.any(axis=1))
    rounds = 0
    while todo.size:
        rounds += 1
        xt = np.empty((todo.size, 3))
        ok = np.empty(todo.size, dtype=bool)
        count = working[todo].sum(axis=1)
        # by working-set size (no padded subsets) where there are many; few: one call
        sizes = np.unique(count) if todo.size > GROUP_MIN else np.array([-1])
        for size in sizes:
            part = np.flatnonzero(count == size) if size >= 0 else np.arange(todo.size)
            rows = todo[part]
            xt[part], ok[part] = _solve_working(a[rows], b[rows], working[rows], scale[rows])
        x[todo] = xt
        feasible[todo] = ok
        slack = np.einsum("mk,mck->mc", xt, a[todo]) - b[todo]
        allowed = scale[todo] * (1.0 + np.sqrt(np.einsum("mk,mk->m", xt, xt)))
        late = valid[todo] & ~working[todo] & (slack < -allowed[:, None]) & ok[:, None]
        grow = late.any(axis=1)
        working[todo[grow]] |= late[grow]
        todo = todo[grow]
    return QPSolution(x, feasible, rounds)
