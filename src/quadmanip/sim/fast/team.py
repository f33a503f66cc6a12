"""The fast closed loop of n agents: compiled per-agent kernels + sparse cross-agent terms.

:class:`FastTeam` evaluates the same closed loop as :class:`quadmanip.sim.team.Team`
(simplified law (76)-(78), allocation (70), rotor and joint limits, dynamics (22)):

* everything an agent computes from its own state runs in one compiled C kernel, all
  agents in one call (:mod:`.symbolic`, :mod:`.native`);
* the cross-agent terms w_i = [−∇_i V − s(t)(L_A(p − δ))_i − (L_B ṗ)_i ;
  K²_α ⊙ Σ_j a_ij s_α,j] are sparse products and a k-d tree pair search in numpy/scipy,
  O(n) for a bounded density (dense products and all pairs for small teams, where they
  are faster);
* the Jacobian of the continuous closed loop is exact: the kernels' own ∂ẋ_i/∂x_i and
  ∂ẋ_i/∂w_i (CasADi AD) chained with ∂w/∂x (the Laplacians, the potential's Hessian
  blocks), so scipy's BDF/Radau/LSODA never difference the right-hand side.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.scheme import ControlOutput, Gains
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.fast import native, symbolic
from quadmanip.sim.fast.graphs import laplacian
from quadmanip.sim.plant import Actuation
from quadmanip.sim.team import Signals

#: Up to this many agents: all-pairs search and a dense Jacobian (as control.avoidance).
SMALL_TEAM = 63
#: Up to this many agents the graph products are dense (faster than sparse ones there).
DENSE_GRAPH_MAX = 256
#: Verlet skin, as a fraction of the search radius.
VERLET_SKIN = 0.25


@lru_cache(maxsize=1)
def _source_digest() -> str:
    src = inspect.getsource(symbolic) + inspect.getsource(native)
    return hashlib.sha256(src.encode()).hexdigest()


@lru_cache(maxsize=8)
def continuous_library(spec: AerialManipulatorSpec, filtered: bool) -> native.NativeLibrary:
    """The compiled (rhs, jac, mass) kernels of the continuous loop (cached on disk, here)."""

    def build() -> tuple[list[Any], Any]:
        return list(symbolic.continuous_functions(spec, filtered)), None

    key = f"{spec!r}|{_source_digest()}|continuous|{filtered}"
    return native.NativeLibrary(key, build, tag="cl_cont")


@lru_cache(maxsize=8)
def sampled_library(spec: AerialManipulatorSpec) -> native.NativeLibrary:
    """The compiled (control, plant RK4 step, mass) kernels of the sampled loop."""

    def build() -> tuple[list[Any], Any]:
        control, step, mass = symbolic.sampled_functions(spec)
        return [control, step, mass], step

    key = f"{spec!r}|{_source_digest()}|sampled"
    return native.NativeLibrary(key, build, tag="cl_samp")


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


def _flat(rows: np.ndarray, cols: np.ndarray, ncols: int) -> np.ndarray:
    return (rows * ncols + cols).astype(np.intp)


class FastTeam:
    """n agents' closed loop on compiled kernels; stands in for :class:`Team` in the loops.

    ``mode`` "continuous": state [q, q̇(, z_φ)], :meth:`derivative` and :meth:`jacobian`.
    ``mode`` "sampled": state [q, q̇], :meth:`control` and :meth:`plant_step`.
    """

    def __init__(
        self,
        *,
        spec: AerialManipulatorSpec,
        n: int,
        mode: str,
        gains: Gains,
        adjacency_a: sp.csr_matrix,
        adjacency_b: sp.csr_matrix,
        offsets: np.ndarray,
        avoidance: tuple[float, float] | None,
        safe_distance: float,
        joint_reference: JointReference,
        soft_start: SoftStart,
        thrust_limits: tuple[float | None, float | None],
        torque_limit: float | None,
        filtered_rate: bool,
        tau: float,
        attitude_feedforward: bool,
    ) -> None:
        if mode not in ("continuous", "sampled"):
            raise ValueError(f"mode: 'continuous' or 'sampled', got {mode!r}")
        self.spec = spec
        self.n = n
        self.mode = mode
        self.n_dof = k = spec.n_dof
        self.p = p = spec.n_joints
        self.m = 3 + p  # length of the message vector w_i
        self.filtered_rate = filtered_rate and mode == "continuous"
        self.tau = tau
        self.width = 2 * k + (3 if self.filtered_rate else 0)
        self.gains = gains
        self.offsets = np.ascontiguousarray(offsets, dtype=float)
        self.joint_reference = joint_reference
        self.soft_start = soft_start
        self.avoidance = avoidance
        self.safe_distance = float(safe_distance)
        # Pairs are searched within R (avoidance), or r (collision checks only).
        self.search_radius = avoidance[0] if avoidance is not None else self.safe_distance
        # Verlet skin of the pair list (large teams): the list holds the pairs within
        # R + skin and is rebuilt once an agent has moved skin/2 since the last build.
        self.skin = VERLET_SKIN * self.search_radius
        self._candidates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.list_builds = 0
        self.adjacency_a = adjacency_a.tocsr()
        self.adjacency_b = adjacency_b.tocsr()
        self.lap_a = laplacian(self.adjacency_a)
        self.lap_b = laplacian(self.adjacency_b)
        arm = self.adjacency_a.copy()
        arm.data = (arm.data > 0).astype(float)
        arm.eliminate_zeros()
        self.arm = arm
        self.small = n <= SMALL_TEAM
        dense = n <= DENSE_GRAPH_MAX
        self._lap_a: Any = self.lap_a.toarray() if dense else self.lap_a
        self._lap_b: Any = self.lap_b.toarray() if dense else self.lap_b
        self._arm: Any = self.arm.toarray() if dense else self.arm
        if self.small:
            i, j = np.triu_indices(n, k=1)
            self._pair_i, self._pair_j = i.astype(np.intp), j.astype(np.intp)
            # (P, n) incidence: row k has +1 at i_k and −1 at j_k, so diff = E p
            self._incidence = np.zeros((i.size, n))
            self._incidence[np.arange(i.size), i] = 1.0
            self._incidence[np.arange(i.size), j] = -1.0
        self.k2 = np.asarray(gains.k_alpha2, dtype=float)
        self.lambda_alpha = np.asarray(gains.lambda_alpha, dtype=float)
        lo, hi = thrust_limits
        self._par_common = dict(
            k_p=gains.k_p, k_phi=gains.k_phi, lambda_phi=gains.lambda_phi,
            k_alpha1=gains.k_alpha1, lambda_alpha=gains.lambda_alpha,
            feedforward=1.0 if attitude_feedforward else 0.0,
            thrust_low=-np.inf if lo is None else lo, thrust_high=np.inf if hi is None else hi,
            torque_limit=np.inf if torque_limit is None else torque_limit,
        )
        self._ref_cache: dict[Any, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        if mode == "continuous":
            lib = continuous_library(spec, self.filtered_rate)
            tag = "f" if self.filtered_rate else "z"
            self._rhs = lib[f"cl_rhs_{tag}"]
            self._jac = lib[f"cl_jac_{tag}"]
            self.par = self._parameters(rate_on=self.filtered_rate, memory_time=tau)
            self._jacobian_structure()
        else:
            lib = sampled_library(spec)
            self._lib = lib
            self._control = lib["cl_control"]
        self._mass = lib["cl_mass"]
        self._linear_messages()
        self.rhs_evaluations = 0
        self.jacobian_evaluations = 0

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of one agent, (n_dof, n_dof), for q of shape (n_dof,)."""
        row = np.ascontiguousarray(q, dtype=float).reshape(1, self.n_dof)
        values = self._mass(1, row)[0][0]  # dense, column-major
        return values.reshape(self.n_dof, self.n_dof, order="F")

    def _parameters(self, rate_on: bool, memory_time: float) -> np.ndarray:
        return np.ascontiguousarray(symbolic.parameter_vector(
            self.p, **self._par_common, rate_on=1.0 if rate_on else 0.0,
            memory_time=memory_time,
        ))

    # ------------------------------------------------------------------ references
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(α_d, α̇_d, [α_d, α̇_d]) for all agents at t, each (n, ·), C-contiguous."""
        jr = self.joint_reference
        key: Any = None
        if jr.shape == "step":
            key = t >= jr.switch_time
            hit = self._ref_cache.get(key)
            if hit is not None:
                return hit
        alpha_d, alpha_d_rate = jr(t)
        alpha_d = np.ascontiguousarray(np.broadcast_to(alpha_d, (self.n, self.p)), dtype=float)
        alpha_d_rate = np.ascontiguousarray(
            np.broadcast_to(alpha_d_rate, (self.n, self.p)), dtype=float
        )
        out = (alpha_d, alpha_d_rate, np.concatenate([alpha_d, alpha_d_rate], axis=1))
        if key is not None:
            for arr in out:
                arr.setflags(write=False)
            self._ref_cache[key] = out
        return out

    # ------------------------------------------------------------------ cross-agent terms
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
        """c(d²) of eq. (43), ∂V_ij/∂p_i = c (p_i − p_j), and (``slope``) dc/d(d²)."""
        assert self.avoidance is not None
        big_r, r = self.avoidance
        R2, r2 = big_r * big_r, r * r
        inside = (d2 > r2) & (d2 < R2)
        safe = np.where(inside, d2, 0.5 * (R2 + r2))
        den = safe - r2
        den3 = den * den * den
        c = np.where(inside, 4.0 * (R2 - r2) * (safe - R2) / den3, 0.0)
        if not slope:
            return c, None
        dc = np.where(inside, 4.0 * (R2 - r2) * (3.0 * R2 - 2.0 * safe - r2) / (den3 * den), 0.0)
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
            return self._incidence.T @ force  # eq. (44): +force on i, −force on j
        grad = np.empty((n, 3))
        for axis in range(3):
            f = force[:, axis]
            grad[:, axis] = np.bincount(pairs.i, f, n) - np.bincount(pairs.j, f, n)
        return grad

    def messages(
        self, t: float, q: np.ndarray, qd: np.ndarray, alpha_d: np.ndarray,
        alpha_d_rate: np.ndarray, pairs: Pairs, x: np.ndarray | None = None,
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
                w[:, 0:3] -= self.avoidance_gradient(q[:, 0:3], pairs)
            return w
        return self._explicit_messages(scale, q, qd, alpha_d, alpha_d_rate, pairs)

    def _explicit_messages(
        self, scale: float, q: np.ndarray, qd: np.ndarray, alpha_d: np.ndarray,
        alpha_d_rate: np.ndarray, pairs: Pairs | None,
    ) -> np.ndarray:
        """w term by term, as control.position/manipulator write them (sparse for large n)."""
        positions, velocities = q[:, 0:3], qd[:, 0:3]
        w = np.empty((self.n, self.m))
        consensus = self._lap_a @ (positions - self.offsets)
        grad = self.avoidance_gradient(positions, pairs) if pairs is not None else 0.0
        w[:, 0:3] = -grad - scale * consensus - self._lap_b @ velocities
        ref_rate = -self.lambda_alpha * (q[:, 6:] - alpha_d) + alpha_d_rate
        w[:, 3:] = self.k2 * (self._arm @ (qd[:, 6:] - ref_rate))
        return w

    # ------------------------------------------------------------------ continuous loop
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = self.n_dof
        return x[:, :k], x[:, k : 2 * k]

    def initial_state(self, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        """As Team.initial_state: the φ_d filter at rest on φ_d(0) (no start-up kick)."""
        parts = [q0, qd0]
        if self.filtered_rate:
            x = np.ascontiguousarray(np.concatenate([q0, qd0, np.zeros((self.n, 3))], axis=1))
            block = self._evaluate(0.0, x, self._parameters(False, self.tau))
            parts.append(block[:, self._rhs.offsets[1] : self._rhs.offsets[2]])
        return np.concatenate(parts, axis=1)

    def _evaluate(self, t: float, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        q, qd = self.split(x)
        alpha_d, alpha_d_rate, ref = self.reference(t)
        w = self.messages(t, q, qd, alpha_d, alpha_d_rate, self.pairs(q[:, 0:3]), x)
        return self._rhs.call_block(
            self.n, (x, w, ref, par), (x.ctypes.data, w.ctypes.data, ref.ctypes.data,
                                       par.ctypes.data),
        )

    def signals(self, block: np.ndarray, offsets: np.ndarray, order: tuple[int, ...],
                alpha_d: np.ndarray) -> Signals:
        """Signals from a kernel's output block; ``order`` = indices of (φ_d, thrust,
        thrust_raw, torque, torque_raw, u) among its outputs."""
        def out(o: int) -> np.ndarray:
            return block[:, offsets[o] : offsets[o + 1]]

        e, th, thr, to, tor, u = (out(o) for o in order)
        return Signals(
            ControlOutput(u, e, np.array(alpha_d, dtype=float)),
            Actuation(th, to, th != thr, to != tor),
        )

    def derivative(self, t: float, x: np.ndarray) -> tuple[np.ndarray, Signals]:
        """ẋ (n, width) of the continuous closed loop and the signals at (t, x)."""
        x = np.ascontiguousarray(x, dtype=float)
        block = self._evaluate(t, x, self.par)
        alpha_d = self.reference(t)[0]
        return block[:, : self.width], self.signals(
            block, self._rhs.offsets, (1, 2, 3, 4, 5, 6), alpha_d
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """ẋ as a flat vector (the ``fun`` of a scipy solver)."""
        self.rhs_evaluations += 1
        x = np.ascontiguousarray(y, dtype=float).reshape(self.n, self.width)
        return self._evaluate(t, x, self.par)[:, : self.width].ravel()

    def _jacobian_structure(self) -> None:
        (rx, cx), (rw, cw) = self._jac.info.pattern_out
        n, width, m = self.n, self.width, self.m
        size = n * width
        agent = np.arange(n)[:, None]
        jx_rows = (agent * width + np.asarray(rx, dtype=np.intp)).ravel()
        jx_cols = (agent * width + np.asarray(cx, dtype=np.intp)).ravel()
        jw_rows = (agent * width + np.asarray(rw, dtype=np.intp)).ravel()
        jw_cols = (agent * m + np.asarray(cw, dtype=np.intp)).ravel()
        self._nnz_x = len(rx)
        self._jx_index = (jx_rows, jx_cols)
        self._jw_index = (jw_rows, jw_cols)
        self._jx_flat = _flat(jx_rows, jx_cols, size)
        self._jw_flat = _flat(jw_rows, jw_cols, n * m)
        if self.small:
            # Where each pair's 3×3 Hessian block goes in ∂w/∂x (dense, flat indices).
            a, b = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
            i, j = self._pair_i[:, None, None], self._pair_j[:, None, None]
            ncol = n * width
            self._hess_flat = {
                "ii": _flat(i * m + a, i * width + b, ncol),
                "ij": _flat(i * m + a, j * width + b, ncol),
                "jj": _flat(j * m + a, j * width + b, ncol),
                "ji": _flat(j * m + a, i * width + b, ncol),
            }

    def _linear_messages(self) -> None:
        """The part of w linear in x: w = (s(t) W_pos + W_rest) x + c(t) − ∇V.

        W_pos = −L_A ⊗ (f ← p), W_rest = −L_B ⊗ (f ← ṗ) + K²_α A ⊗ (arm ← Λ_α α + α̇):
        ∂w/∂x without the potential, also the Jacobian's coupling blocks.
        """
        width, m, k, p = self.width, self.m, self.n_dof, self.p

        def block(rows: list[int], cols: list[int], values: np.ndarray) -> sp.csr_matrix:
            return sp.coo_matrix((values, (rows, cols)), shape=(m, width)).tocsr()

        ones = np.ones(3)
        arm_rows = [3 + j for j in range(p)]
        self._w_pos = sp.kron(-self.lap_a, block([0, 1, 2], [0, 1, 2], ones), format="csr")
        rest = sp.kron(-self.lap_b, block([0, 1, 2], [k, k + 1, k + 2], ones), format="csr")
        if p:
            rest = rest + sp.kron(
                self.arm, block(arm_rows, [6 + j for j in range(p)],
                                self.k2 * self.lambda_alpha), format="csr",
            )
            rest = rest + sp.kron(
                self.arm, block(arm_rows, [k + 6 + j for j in range(p)], self.k2), format="csr"
            )
        self._w_rest = rest.tocsr()
        if self.small:
            self._w_pos_dense = self._w_pos.toarray()
            self._w_rest_dense = self._w_rest.toarray()
        self._linear_cache: dict[Any, tuple[np.ndarray, np.ndarray]] = {}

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

    def _pair_blocks(self, positions: np.ndarray, pairs: Pairs) -> np.ndarray:
        """B_ij = ∂(∂V_ij/∂p_i)/∂p_i = c I + 2 c' d dᵀ, d = p_i − p_j, for each pair (P, 3, 3)."""
        c, dc = self._coefficients(pairs.d2, slope=True)
        assert dc is not None
        d = pairs.diff if pairs.diff is not None else positions[pairs.i] - positions[pairs.j]
        blocks = (2.0 * dc)[:, None, None] * d[:, :, None] * d[:, None, :]
        blocks[:, [0, 1, 2], [0, 1, 2]] += c[:, None]
        return blocks

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray | sp.csc_matrix:
        """∂ẋ/∂x (flat state) of the continuous closed loop, exact; dense for small teams."""
        self.jacobian_evaluations += 1
        n, m, width = self.n, self.m, self.width
        size = n * width
        x = np.ascontiguousarray(x, dtype=float).reshape(n, width)
        q, qd = self.split(x)
        alpha_d, alpha_d_rate, ref = self.reference(t)
        positions = q[:, 0:3]
        pairs = self.pairs(positions)
        w = self.messages(t, q, qd, alpha_d, alpha_d_rate, pairs, x)
        block = self._jac.call_block(
            n, (x, w, ref, self.par),
            (x.ctypes.data, w.ctypes.data, ref.ctypes.data, self.par.ctypes.data),
        )
        jx, jw = block[:, : self._nnz_x], block[:, self._nnz_x :]
        scale = self.soft_start(t)
        if self.small:
            dw = scale * self._w_pos_dense + self._w_rest_dense
            if self.avoidance is not None:
                # every pair (c = 0 outside the band), so the flat indices are fixed
                blocks = self._pair_blocks(positions, pairs)
                flat = dw.reshape(-1)
                for key, sign in (("ii", -1.0), ("ij", 1.0), ("jj", -1.0), ("ji", 1.0)):
                    np.add.at(flat, self._hess_flat[key].ravel(), (sign * blocks).ravel())
            e = np.zeros((size, n * m))
            e.flat[self._jw_flat] = jw.ravel()
            out = e @ dw
            out.flat[self._jx_flat] += jx.ravel()
            return out
        dw_sparse = scale * self._w_pos + self._w_rest
        if self.avoidance is not None and pairs.i.size:
            dw_sparse = dw_sparse + self._hessian_sparse(positions, pairs)
        e_sparse = sp.csr_matrix((jw.ravel(), self._jw_index), shape=(size, n * m))
        diag = sp.csr_matrix((jx.ravel(), self._jx_index), shape=(size, size))
        return (diag + e_sparse @ dw_sparse).tocsc()

    def _hessian_sparse(self, positions: np.ndarray, pairs: Pairs) -> sp.csr_matrix:
        """∂w_f/∂p from the potential: +B_ij off the diagonal, −Σ_j B_ij on it."""
        n, m, width = self.n, self.m, self.width
        blocks = self._pair_blocks(positions, pairs)
        a, b = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        i, j = pairs.i[:, None, None], pairs.j[:, None, None]
        rows = np.concatenate([i * m + a, i * m + a, j * m + a, j * m + a]).ravel()
        cols = np.concatenate([i * width + b, j * width + b, j * width + b, i * width + b]).ravel()
        vals = np.concatenate([-blocks, blocks, -blocks, blocks]).ravel()
        return sp.coo_matrix((vals, (rows, cols)), shape=(n * m, n * width)).tocsr()

    # ------------------------------------------------------------------ sampled loop
    def sampled_parameters(self, period: float, rate_on: bool) -> np.ndarray:
        """The kernels' ``par`` for a sample period (φ̇_d from the previous φ_d, or 0)."""
        return self._parameters(rate_on=rate_on, memory_time=period)

    def control(
        self, t: float, x: np.ndarray, memory: np.ndarray | None, par: np.ndarray,
        pairs: Pairs,
    ) -> Signals:
        """The controller at one sample (``memory`` the previous sample's φ_d)."""
        q, qd = self.split(x)
        alpha_d, alpha_d_rate, ref = self.reference(t)
        w = self.messages(t, q, qd, alpha_d, alpha_d_rate, pairs, x)
        q = np.ascontiguousarray(q)
        qd = np.ascontiguousarray(qd)
        z = np.ascontiguousarray(memory) if memory is not None else np.zeros((self.n, 3))
        arrays = (q, qd, w, z, ref, par)
        block = self._control.call_block(self.n, arrays, [a.ctypes.data for a in arrays])
        # outputs: thrust, thrust_raw, torque, torque_raw, φ_d, u
        return self.signals(block, self._control.offsets, (4, 0, 1, 2, 3, 5), alpha_d)

    def plant_step(self, x: np.ndarray, act: Actuation, h: float, substeps: int) -> np.ndarray:
        """x after ``substeps`` RK4 steps of length h under held commands (in C)."""
        return self._lib.rk4(x, act.rotor_thrusts, act.joint_torques, h, substeps)

