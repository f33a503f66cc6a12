"""Whole-body clearance between robots, and the gap between plates meant to be assembled.

Each robot's bodies are covered by convex shapes (:mod:`quadmanip.analysis.clearance_shapes`:
two crossed capsules for the airframe and its rotors, a capsule per link, a box for the
component). At every logged sample, :func:`body_clearance` finds the smallest signed
distance between bodies of different agents, which bodies, and every overlap, exactly,
with a broad phase that keeps the work near O(T n):

1. for the pair of agents whose centres are closest, the exact capsule clearances give
   an upper bound c̄ of the sample's minimum (the airframes contain the centres);
2. only agent pairs with centres within c̄⁺ + 2ρ (ρ: the farthest any body reaches from
   its robot's centre, c̄⁺ = max(c̄, 0)) can come closer: all pairs up to
   :data:`~quadmanip.io.derived.DENSE_PAIRS_MAX` agents, a k-d tree per sample above;
3. of their body pairs, only those whose bounding spheres are within c̄⁺ go to the exact
   distance (closed forms, vectorised over the pairs).

Components meant to be assembled are not a collision: two agents' components that touch
(within :data:`ASSEMBLY_TOLERANCE`) at the goal — the offsets δ of eq. (40) about the final
centroid, level attitude, the final yaw and joint targets — are left out of the clearance,
and for those whose edges face each other there, the gap between the facing edges is the
quantity (:func:`assembly_gap_series`): the largest in-plane signed distance of one
edge's end points from the other edge, across the other plate's outward normal
(negative: they overlap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmanip.analysis.clearance_shapes import (
    BodyShapes,
    PosedBodies,
    pose_bodies,
    rectangle_distance,
    robot_shapes,
    segment_distance,
    segment_rectangle_distance,
)
from quadmanip.io.derived import DENSE_PAIRS_MAX

ASSEMBLY_TOLERANCE = 0.01  # m: components this close at the goal are meant to touch
STATES_PER_CHUNK = 20_000  # robot states posed at once
ROWS_PER_BLOCK = 4_000  # candidate agent pairs whose body pairs are screened at once

__all__ = [
    "ASSEMBLY_TOLERANCE",
    "AssemblyPair",
    "ClearanceTrace",
    "assembly_gap_series",
    "assembly_pairs",
    "body_clearance",
]


@dataclass(frozen=True)
class ClearanceTrace:
    """The smallest clearance between bodies of different agents at each sample."""

    names: tuple[str, ...]  # body names, indexed by ``bodies``
    value: np.ndarray  # (T,) m; NaN where fewer than two agents have finite states
    agents: np.ndarray  # (T, 2) int, i < j; −1 where no value
    bodies: np.ndarray  # (T, 2) int: body of agent i, body of agent j
    points: np.ndarray  # (T, 2, 3) the closest points on them
    contacts: np.ndarray  # (K, 5) int rows (sample, i, j, body of i, body of j), clearance < 0
    contact_value: np.ndarray  # (K,) their clearance, m


@dataclass(frozen=True)
class AssemblyPair:
    """Two agents whose components touch at the goal; ``edges`` the facing edges, or None."""

    agents: tuple[int, int]
    edges: tuple[int, int] | None  # corner index k of edge (k, k+1) on each plate


def _exact(
    shapes: BodyShapes,
    posed: PosedBodies,
    k: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clearance (M,) and closest points (M, 3) of body a of agent i and b of agent j."""
    nc = shapes.n_capsules
    m = k.size
    value = np.full(m, np.nan)
    pi, pj = np.full((m, 3), np.nan), np.full((m, 3), np.nan)
    cap = (a < nc) & (b < nc)
    if cap.any():
        si = posed.segments[k[cap], i[cap], a[cap]]
        sj = posed.segments[k[cap], j[cap], b[cap]]
        dist, c1, c2 = segment_distance(si[:, 0], si[:, 1], sj[:, 0], sj[:, 1])
        ra, rb = shapes.radius[a[cap]], shapes.radius[b[cap]]
        value[cap] = dist - ra - rb
        unit = (c2 - c1) / np.maximum(dist, 1e-12)[:, None]
        pi[cap] = c1 + np.minimum(ra, dist)[:, None] * unit
        pj[cap] = c2 - np.minimum(rb, dist)[:, None] * unit
    box = ~cap
    if box.any() and shapes.plate_half is not None:
        assert posed.box_centre is not None and posed.box_rotation is not None
        kb, ib, jb, ab, bb = k[box], i[box], j[box], a[box], b[box]
        both = (ab >= nc) & (bb >= nc)
        d, p1, p2 = np.zeros(kb.size), np.zeros((kb.size, 3)), np.zeros((kb.size, 3))
        if both.any():
            s = kb[both]
            d[both], p1[both], p2[both] = rectangle_distance(
                posed.box_centre[s, ib[both]],
                posed.box_rotation[s, ib[both]],
                posed.box_centre[s, jb[both]],
                posed.box_rotation[s, jb[both]],
                shapes.plate_half,
            )
        one = ~both
        if one.any():
            # The plate of one agent against a capsule of the other.
            first = ab[one] >= nc  # agent i holds the plate
            s = kb[one]
            owner, other = np.where(first, ib[one], jb[one]), np.where(first, jb[one], ib[one])
            body = np.where(first, bb[one], ab[one])
            seg = posed.segments[s, other, body]
            dist, on_seg, on_rect = segment_rectangle_distance(
                seg[:, 0],
                seg[:, 1],
                posed.box_centre[s, owner],
                posed.box_rotation[s, owner],
                shapes.plate_half,
            )
            d[one] = dist
            p1[one] = np.where(first[:, None], on_rect, on_seg)
            p2[one] = np.where(first[:, None], on_seg, on_rect)
        ra, rb = shapes.radius[ab], shapes.radius[bb]
        value[box] = d - ra - rb
        unit = (p2 - p1) / np.maximum(d, 1e-12)[:, None]
        pi[box] = p1 + np.minimum(ra, d)[:, None] * unit
        pj[box] = p2 - np.minimum(rb, d)[:, None] * unit
    return value, pi, pj


def _closest_agents(p: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Tc, 2) the pair of agents with the closest centres per sample (−1: none), and,
    for up to DENSE_PAIRS_MAX agents, (Tc, P) all centre distances (inf: not finite)."""
    t, n = ok.shape
    pair = np.full((t, 2), -1, dtype=np.int64)
    if n <= DENSE_PAIRS_MAX:
        iu, ju = np.triu_indices(n, k=1)
        dc = np.linalg.norm(p[:, iu] - p[:, ju], axis=-1)
        dc = np.where(ok[:, iu] & ok[:, ju], dc, np.inf)
        best = np.argmin(dc, axis=1)
        has = np.isfinite(dc[np.arange(t), best])
        pair[has] = np.stack([iu[best], ju[best]], axis=1)[has]
        return pair, dc
    from scipy.spatial import cKDTree

    for s in range(t):
        idx = np.flatnonzero(ok[s])
        if idx.size < 2:
            continue
        d, nn = cKDTree(p[s, idx]).query(p[s, idx], k=2)
        m = int(np.argmin(d[:, 1]))
        pair[s] = sorted((int(idx[m]), int(idx[nn[m, 1]])))
    return pair, np.zeros((t, 0))


def _candidates(
    p: np.ndarray, ok: np.ndarray, dc: np.ndarray, cutoff: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows (sample, i, j), i < j, of agent pairs with centres within ``cutoff`` (Tc,)."""
    t, n = ok.shape
    if n <= DENSE_PAIRS_MAX:
        iu, ju = np.triu_indices(n, k=1)
        rs, c = np.nonzero(dc <= cutoff[:, None])
        return rs, iu[c], ju[c]
    from scipy.spatial import cKDTree

    found = []
    for s in range(t):
        idx = np.flatnonzero(ok[s])
        if idx.size < 2 or not math.isfinite(cutoff[s]):
            continue
        hit = cKDTree(p[s, idx]).query_pairs(float(cutoff[s]), output_type="ndarray")
        if hit.size:
            ij = np.sort(idx[hit], axis=1)
            found.append(np.column_stack([np.full(len(ij), s), ij]))
    rows = np.concatenate(found) if found else np.zeros((0, 3), dtype=np.int64)
    return rows[:, 0], rows[:, 1], rows[:, 2]


def body_clearance(
    robot: Any, q: np.ndarray, exempt: frozenset[tuple[int, int]] = frozenset()
) -> ClearanceTrace:
    """The clearance between bodies of different agents at every sample of ``q``
    (T, n, n_dof); ``exempt`` agent pairs (i < j) whose components are meant to touch."""
    q = np.asarray(q, dtype=float)
    t_all, n = q.shape[0], q.shape[1]
    shapes = robot_shapes(robot.spec)
    nb, box = shapes.n_bodies, (shapes.n_bodies - 1 if shapes.plate_half is not None else -1)
    bound = shapes.bound
    value = np.full(t_all, np.nan)
    agents = np.full((t_all, 2), -1, dtype=np.int64)
    bodies = np.full((t_all, 2), -1, dtype=np.int64)
    points = np.full((t_all, 2, 3), np.nan)
    contacts: list[np.ndarray] = []
    contact_values: list[np.ndarray] = []
    exempt_codes = np.array(sorted(i * n + j for i, j in exempt), dtype=np.int64)
    aa, bb = (g.ravel() for g in np.meshgrid(np.arange(nb), np.arange(nb), indexing="ij"))
    step = max(1, STATES_PER_CHUNK // max(n, 1))
    for k0 in range(0, t_all if n >= 2 else 0, step):
        qc = q[k0 : k0 + step]
        tc = qc.shape[0]
        ok = np.all(np.isfinite(qc), axis=-1)
        posed = pose_bodies(robot, np.where(ok[..., None], qc, 0.0))
        p = qc[..., :3]
        centres = posed.centres
        reach = np.linalg.norm(centres - p[..., None, :], axis=-1) + bound
        rho = float(np.max(np.where(ok[..., None], reach, 0.0)))
        pair, dc = _closest_agents(p, ok)
        # 1. An upper bound of each sample's minimum: the closest pair's capsules.
        has = pair[:, 0] >= 0
        ub = np.full(tc, np.inf)
        if has.any():
            s = np.repeat(np.flatnonzero(has), shapes.n_capsules**2)
            nc2 = np.flatnonzero(has).size
            ca = np.tile(np.repeat(np.arange(shapes.n_capsules), shapes.n_capsules), nc2)
            cb = np.tile(np.tile(np.arange(shapes.n_capsules), shapes.n_capsules), nc2)
            v, _, _ = _exact(shapes, posed, s, pair[s, 0], pair[s, 1], ca, cb)
            ub[has] = v.reshape(nc2, -1).min(axis=1)
        reach_ub = np.maximum(ub, 0.0)
        # 2. Agent pairs that can come closer than that.
        rs, ri, rj = _candidates(p, ok, dc, reach_ub + 2.0 * rho)
        best = np.full(tc, np.inf)
        for r0 in range(0, rs.size, ROWS_PER_BLOCK):
            s, i, j = (x[r0 : r0 + ROWS_PER_BLOCK] for x in (rs, ri, rj))
            # 3. Body pairs whose bounding spheres come that close.
            gap = np.linalg.norm(centres[s, i][:, aa] - centres[s, j][:, bb], axis=-1) - (
                bound[aa] + bound[bb]
            )
            keep = gap <= reach_ub[s][:, None]
            if box >= 0 and exempt_codes.size:
                skip = np.isin(i * n + j, exempt_codes)[:, None] & (aa == box) & (bb == box)
                keep &= ~skip
            row, combo = np.nonzero(keep)
            lower = gap[row, combo]
            plate = (aa[combo] >= shapes.n_capsules) | (bb[combo] >= shapes.n_capsules)
            # 4. Capsule pairs first (cheapest); then the plate pairs that can still beat
            # the sample's best so far (or overlap), and per sample the smallest.
            for part in (~plate, plate):
                sel = part & (lower <= np.maximum(best[s[row]], 0.0))
                if not sel.any():
                    continue
                r, c = row[sel], combo[sel]
                ks, ki, kj, ka, kb = s[r], i[r], j[r], aa[c], bb[c]
                v, pi, pj = _exact(shapes, posed, ks, ki, kj, ka, kb)
                order = np.lexsort((np.where(np.isfinite(v), v, np.inf), ks))
                first = order[np.r_[True, ks[order][1:] != ks[order][:-1]]]
                take = first[v[first] < best[ks[first]]]
                g = ks[take]
                best[g] = v[take]
                value[k0 + g] = v[take]
                agents[k0 + g] = np.stack([ki[take], kj[take]], axis=1)
                bodies[k0 + g] = np.stack([ka[take], kb[take]], axis=1)
                points[k0 + g] = np.stack([pi[take], pj[take]], axis=1)
                hit = v < 0.0
                if hit.any():
                    contacts.append(np.stack([k0 + ks, ki, kj, ka, kb], axis=1)[hit])
                    contact_values.append(v[hit])
    rows = np.concatenate(contacts) if contacts else np.zeros((0, 5), dtype=np.int64)
    vals = np.concatenate(contact_values) if contact_values else np.zeros(0)
    order = np.lexsort((rows[:, 0], rows[:, 2], rows[:, 1])) if rows.size else np.zeros(0, int)
    return ClearanceTrace(shapes.names, value, agents, bodies, points, rows[order], vals[order])


# ----------------------------------------------------------------- assembly
def _edges(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 4, 3) start and end of each plate edge (corner k to corner k + 1)."""
    return corners, np.roll(corners, -1, axis=-2)


def _facing(ci: np.ndarray, cj: np.ndarray, tol: float) -> tuple[int, int] | None:
    """The edges of plates ``ci``, ``cj`` (4, 3) that lie on each other, or None."""
    si, ei = _edges(ci)
    sj, ej = _edges(cj)
    best, found = tol, None
    for a in range(4):
        for b in range(4):
            u = (ej[b] - sj[b]) / np.linalg.norm(ej[b] - sj[b])
            ends = np.stack([si[a], ei[a]])
            off = ends - sj[b]
            across = off - (off @ u)[:, None] * u  # distance from the other edge's line
            if np.max(np.linalg.norm(across, axis=-1)) > tol:
                continue
            lo, hi = np.sort(off @ u)
            overlap = min(hi, float(np.linalg.norm(ej[b] - sj[b]))) - max(lo, 0.0)
            if overlap > best:
                best, found = overlap, (a, b)
    return found


def assembly_pairs(
    robot: Any, q_goal: np.ndarray, tol: float = ASSEMBLY_TOLERANCE
) -> list[AssemblyPair]:
    """Agent pairs (i < j) whose components touch at the goal coordinates (n, n_dof)."""
    q_goal = np.asarray(q_goal, dtype=float)
    shapes = robot_shapes(robot.spec)
    n = q_goal.shape[0]
    if shapes.plate_half is None or n < 2 or not np.all(np.isfinite(q_goal)):
        return []
    posed = pose_bodies(robot, q_goal)
    assert posed.box_centre is not None and posed.box_rotation is not None
    assert posed.corners is not None
    from scipy.spatial import cKDTree

    reach = 2.0 * float(shapes.bound[-1]) + tol
    near = cKDTree(posed.box_centre).query_pairs(reach, output_type="ndarray")
    if near.size == 0:
        return []
    near = np.sort(near, axis=1)
    near = near[np.lexsort((near[:, 1], near[:, 0]))]
    d, _, _ = rectangle_distance(
        posed.box_centre[near[:, 0]],
        posed.box_rotation[near[:, 0]],
        posed.box_centre[near[:, 1]],
        posed.box_rotation[near[:, 1]],
        shapes.plate_half,
    )
    d = d - 2.0 * float(shapes.radius[-1])
    return [
        AssemblyPair((int(i), int(j)), _facing(posed.corners[i], posed.corners[j], tol))
        for (i, j), dist in zip(near, d, strict=True)
        if dist <= tol
    ]


def assembly_gap_series(robot: Any, q: np.ndarray, pairs: list[AssemblyPair]) -> np.ndarray:
    """(T, A) the gap between the facing edges of each pair with facing edges, in m.

    For edges a (of plate i) and b (of plate j): the largest of the signed distances of
    a's end points across b's outward in-plane normal and of b's across a's; negative
    where the plates overlap.
    """
    q = np.asarray(q, dtype=float)
    faced = [pair for pair in pairs if pair.edges is not None]
    if not faced:
        return np.zeros((q.shape[0], 0))
    who = np.array([pair.agents for pair in faced])
    edge = np.array([pair.edges for pair in faced])
    used = np.unique(who)
    posed = pose_bodies(robot, q[:, used])
    assert posed.corners is not None
    corners = posed.corners[:, np.searchsorted(used, who)]  # (T, A, 2, 4, 3)
    start, end = _edges(corners)
    pick = np.arange(len(faced))

    def side(owner: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = start[:, pick, owner, edge[:, owner]]
        e = end[:, pick, owner, edge[:, owner]]
        u = (e - s) / np.linalg.norm(e - s, axis=-1, keepdims=True)
        out = (s + e) / 2.0 - corners[:, :, owner].mean(axis=-2)
        out = out - np.einsum("tak,tak->ta", out, u)[..., None] * u
        return s, e, out / np.linalg.norm(out, axis=-1, keepdims=True)

    si, ei, ni = side(0)
    sj, ej, nj = side(1)

    def across(point: np.ndarray, base: np.ndarray, normal: np.ndarray) -> np.ndarray:
        return np.einsum("tak,tak->ta", point - base, normal)

    gaps = [across(si, sj, nj), across(ei, sj, nj), across(sj, si, ni), across(ej, si, ni)]
    return np.max(np.stack(gaps), axis=0)
