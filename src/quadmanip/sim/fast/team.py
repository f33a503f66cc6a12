"""The fast closed loop of n agents: compiled per-agent kernels + sparse cross-agent terms.

:class:`FastTeam` evaluates the same closed loop as the numpy oracle's ``Team``
(tests/oracle/team.py)
(a control law by name, :mod:`quadmanip.control.laws`; allocation (70), rotor and joint
limits, dynamics (22)):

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

from collections.abc import Mapping
from functools import lru_cache
from typing import Any, TypeAlias

import numpy as np
import scipy.sparse as sp

from quadmanip.control.data import ControlOutput, Gains
from quadmanip.control.laws import law_source_key, make_law
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.fast import loopkernel, native, symbolic
from quadmanip.sim.fast.agentfilter import AgentFilterStage
from quadmanip.sim.fast.joint_terms import JointReferenceTerms
from quadmanip.sim.fast.messages import MessageTerms
from quadmanip.sim.fast.pairs import Pairs, PairTerms, flat_index
from quadmanip.sim.fast.pointers import PointerCache, data_pointer
from quadmanip.sim.fast.vm import load_library, vm_selected
from quadmanip.sim.layout import StateLayout
from quadmanip.sim.signals import Actuation, Signals

__all__ = ["FastTeam", "Pairs", "continuous_library", "sampled_library"]

Array: TypeAlias = np.ndarray
Kernel: TypeAlias = native.BatchFunction
#: Up to this many agents: all-pairs search and a dense Jacobian (as control.avoidance).
SMALL_TEAM = 63
#: Up to this many agents the graph products are dense (faster than sparse ones there).
DENSE_GRAPH_MAX = 256
#: Verlet skin, as a fraction of the search radius.
VERLET_SKIN = 0.25


def _index_key(parts: str, law: str, source: str | None) -> str | None:
    """The kernel index's key: build's inputs besides the package source, and the law's
    (:func:`quadmanip.control.laws.law_source_key`; None: no index, the C is written)."""
    source = law_source_key(law) if source is None else source
    return None if not source else f"{parts}|law={source}"


@lru_cache(maxsize=8)
def continuous_library(
    spec: AerialManipulatorSpec,
    filtered: bool,
    faulty: bool = False,
    sensed: bool = False,
    law: str = "simplified",
    source: str | None = None,
    vm: bool = False,
) -> native.NativeLibrary:
    """The compiled (rhs, jac, mass) kernels of the continuous loop under the control law
    ``law`` (cached on disk, here); ``faulty``/``sensed``: the kernels with the fault
    input (symbolic.closed_loop_symbols). ``source``: the law's
    :func:`~quadmanip.control.laws.law_source_key` (looked up when None; "" for none).
    ``vm``: the same functions in CasADi's virtual machine (:mod:`.vm`), no C."""

    def build() -> tuple[list[Any], Any]:
        return list(symbolic.continuous_functions(spec, filtered, faulty, sensed, law)), None

    tag = "cl_cont" if not faulty else ("cl_cfs" if sensed else "cl_cf")
    key = _index_key(f"{spec!r}|{filtered}|{faulty}|{sensed}", law, source)
    return load_library(build, tag=tag, robot=spec.name, key=key, vm=vm)


@lru_cache(maxsize=8)
def sampled_library(
    spec: AerialManipulatorSpec,
    law: str = "simplified",
    source: str | None = None,
    vm: bool = False,
) -> native.NativeLibrary:
    """The compiled (control, plant RK4 step, mass) kernels of the sampled loop under the
    control law ``law`` (``source`` as for :func:`continuous_library`)."""

    def build() -> tuple[list[Any], Any]:
        control, step, mass = symbolic.sampled_functions(spec, law)
        # with the small-team loop's pieces: native.py adds its C driver (loopkernel.py)
        return [control, step, mass, *loopkernel.loop_functions()], step

    key = _index_key(repr(spec), law, source)
    return load_library(build, tag="cl_samp", robot=spec.name, key=key, vm=vm)


class FastTeam(AgentFilterStage, PairTerms, MessageTerms, JointReferenceTerms):
    """n agents' closed loop on compiled kernels; stands in for :class:`Team` in the loops.

    ``law``: the registered control law's name (:mod:`quadmanip.control.laws`), its own
    parameters' values in ``law_parameters`` (their defaults where absent); ``period``: the
    control period of sampled runs (s).
    ``mode`` "continuous": state [q, q̇(, z_φ)(, m)], m the law's memory, :meth:`derivative`
    and :meth:`jacobian`.
    ``mode`` "sampled": state [q, q̇], :meth:`control` (:meth:`law_step` with the law's
    memory) and :meth:`plant_step`.
    ``kernel`` "faulty" (or "faulty-sensed", with sensing noise) picks the continuous
    kernels with the fault input; faults themselves are hung on by :meth:`attach_faults`
    (a :class:`quadmanip.sim.fast.faults.FastFaults`), after the initial state.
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
        kernel: str = "nominal",
        law: str = "simplified",
        period: float | None = None,
        law_parameters: Mapping[str, Any] | None = None,
    ) -> None:
        if mode not in ("continuous", "sampled"):
            raise ValueError(f"mode: 'continuous' or 'sampled', got {mode!r}")
        if kernel not in ("nominal", "faulty", "faulty-sensed"):
            raise ValueError(f"kernel: 'nominal', 'faulty' or 'faulty-sensed', got {kernel!r}")
        self.spec = spec
        self.n = n
        self.mode = mode
        self.n_dof = k = spec.n_dof
        self.p = p = spec.n_joints
        self.m = 3 + p  # length of the message vector w_i
        self.filtered_rate = filtered_rate and mode == "continuous"
        self.tau = tau
        self.period = period
        self.law_name = law
        self.law = make_law(law)
        unknown = sorted(set(law_parameters or {}) - set(self.law.parameters))
        if unknown:
            raise ValueError(
                f"law_parameters: {', '.join(unknown)} not parameters of the "
                f"law {law!r} ({', '.join(self.law.parameters) or 'none'})"
            )
        self.memory_size = int(self.law.memory_size(k))
        #: the state's columns by name: [q, q̇(, z_φ)(, m)] (sampled runs: [q, q̇])
        self.layout = StateLayout(
            k,
            3 if self.filtered_rate else 0,
            self.memory_size if mode == "continuous" else 0,
        )
        self.width = self.layout.width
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
        self._candidates = None
        self.list_builds = 0
        self.small = n <= SMALL_TEAM
        self.dense_graphs = n <= DENSE_GRAPH_MAX
        self._init_pairs()
        self.k2 = np.asarray(gains.k_alpha2, dtype=float)
        self.lambda_alpha = np.asarray(gains.lambda_alpha, dtype=float)
        self.set_graphs(adjacency_a, adjacency_b)
        lo, hi = thrust_limits
        self._par_common = dict(
            k_p=gains.k_p,
            k_phi=gains.k_phi,
            lambda_phi=gains.lambda_phi,
            k_alpha1=gains.k_alpha1,
            lambda_alpha=gains.lambda_alpha,
            feedforward=1.0 if attitude_feedforward else 0.0,
            thrust_low=-np.inf if lo is None else lo,
            thrust_high=np.inf if hi is None else hi,
            torque_limit=np.inf if torque_limit is None else torque_limit,
            period=0.0 if period is None else period,
            **dict(law_parameters or {}),
        )
        self._ref_cache: dict[Any, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ref_last: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        self.faults: Any = None  # quadmanip.sim.fast.faults.FastFaults, or None
        self.tracking: Any = None  # quadmanip.sim.fast.tracking.TrackingStage, or None
        self.faulty_kernel = mode == "continuous" and kernel != "nominal"
        self._neutral_f: np.ndarray | None = None
        self._pointer = PointerCache()  # the constant inputs' addresses (par, α_d)
        #: True: the kernels run in CasADi's VM (solver.backend "casadi-vm", or no C)
        self.vm = vm_selected()
        if mode == "continuous":
            sensed = kernel == "faulty-sensed"
            lib = continuous_library(
                spec,
                self.filtered_rate,
                self.faulty_kernel,
                sensed,
                law,
                law_source_key(law) or "",
                self.vm,
            )
            tag = "f" if self.filtered_rate else "z"
            if self.faulty_kernel:
                tag = ("Fs" if sensed else "F") + tag
                self._neutral_f = np.zeros((n, symbolic.fault_input_size(spec)))
                self._neutral_f[:, 9] = 1.0  # alive, no noise, no drag
            self._rhs = lib[f"cl_rhs_{tag}"]
            self._jac = lib[f"cl_jac_{tag}"]
            self.par = self._parameters(rate_on=self.filtered_rate, memory_time=tau)
            self._jacobian_structure()
        else:
            lib = sampled_library(spec, law, law_source_key(law) or "", self.vm)
            self._lib = lib
            self._control = lib["cl_control"]
        self._mass = lib["cl_mass"]
        self.rhs_evaluations = 0
        self.jacobian_evaluations = 0

    def attach_faults(self, faults: Any) -> None:
        """Run under ``faults`` (a FastFaults) from now on; None: the nominal loop."""
        self.faults = faults

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of one agent, (n_dof, n_dof), for q of shape (n_dof,)."""
        row = np.ascontiguousarray(q, dtype=float).reshape(1, self.n_dof)
        values = self._mass(1, row)[0][0]  # dense, column-major
        return values.reshape(self.n_dof, self.n_dof, order="F")

    def _parameters(self, rate_on: bool, memory_time: float) -> np.ndarray:
        return np.ascontiguousarray(
            symbolic.parameter_vector(
                self.p,
                self.law,
                **self._par_common,
                rate_on=1.0 if rate_on else 0.0,
                memory_time=memory_time,
            )
        )

    # ------------------------------------------------------------------ one evaluation
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) of the state x (n, width): views (:class:`StateLayout`)."""
        layout = self.layout
        return x[:, layout.q], x[:, layout.qd]

    def _inputs(
        self, t: float, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, Pairs, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(x̂, w, pairs, reference) at (t, x): the agents' estimates, what they hear
        (under the faults, if any), the pairs they sense (at the estimated positions) and
        :meth:`reference` at t (α_d, α̇_d and the kernels' input of both)."""
        fs = self.faults
        xs = x if fs is None else fs.sensed(t, x)
        q, qd = self.split(xs)
        reference = self.reference(t)
        alpha_d, alpha_d_rate, _ = reference
        pairs = self.pairs(q[:, self.layout.position])
        w = self.messages(t, q, qd, alpha_d, alpha_d_rate, pairs, xs)
        if fs is not None:
            w = fs.adjust_messages(t, x, xs, w, self.soft_start(t))
        if self.tracking is not None:  # the leader and the moving shape (.tracking)
            w = self.tracking.adjust(t, q, qd, w, self.soft_start(t))
        w = self.filter_messages(t, q, qd, w, pairs)  # a per-agent safety filter's Δw_f
        return xs, w, pairs, reference

    def _call(self, fun: Kernel, t: float, x: Array, w: Array, ref: Array, par: Array) -> Array:
        """A continuous kernel on the true state x (plus the fault input, if it has one);
        ``ref`` the kernels' reference input at t (:meth:`reference`'s third)."""
        arrays: tuple[np.ndarray, ...] = (x, w, ref, par)
        pointers = [data_pointer(x), data_pointer(w), self._pointer(ref), self._pointer(par)]
        if self.faulty_kernel:
            f = self.faults.kernel_input(t, x) if self.faults is not None else self._neutral_f
            assert f is not None
            arrays = (*arrays, f)
            pointers.append(data_pointer(f))
        return fun.call_block(self.n, arrays, pointers)

    def _evaluate(self, t: float, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        _, w, _, reference = self._inputs(t, x)
        return self._call(self._rhs, t, x, w, reference[2], par)

    # ------------------------------------------------------------------ continuous loop
    def initial_state(self, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        """As Team.initial_state: the φ_d filter at rest on φ_d(0) (no start-up kick), and
        the law's memory at its start value (``LawOutput.memory_start``)."""
        layout = self.layout
        x = np.zeros((self.n, layout.width))
        x[:, layout.q], x[:, layout.qd] = q0, qd0
        if not (layout.filter_size or layout.memory_size):
            return x
        par = self._parameters(False, self.tau)
        offsets = self._rhs.offsets
        if layout.memory_size:  # the memory first: φ_d(0) is the law's at its start memory
            block = self._evaluate(0.0, x, par)
            x[:, layout.memory] = block[:, offsets[7] : offsets[8]]
        if layout.filter_size:
            # the filter's state z_φ at rest on φ_d(0); the memory stays the start value
            block = self._evaluate(0.0, x, par)
            x[:, layout.filter] = block[:, offsets[1] : offsets[2]]
        return x

    def signals(
        self, block: np.ndarray, offsets: np.ndarray, order: tuple[int, ...], alpha_d: np.ndarray
    ) -> Signals:
        """Signals from a kernel's output block; ``order`` = indices of (φ_d, thrust,
        thrust_raw, torque, torque_raw, u) among its outputs."""

        def out(o: int) -> np.ndarray:
            return block[:, offsets[o] : offsets[o + 1]]

        e, th, thr, to, tor, u = (out(o) for o in order)
        act = Actuation(th, to, th != thr, to != tor)
        if self.faults is not None:
            act = self.faults.actuation(act)
        return Signals(ControlOutput(u, e, np.array(alpha_d, dtype=float)), act)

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
        self._jx_flat = flat_index(jx_rows, jx_cols, size)
        self._jw_flat = flat_index(jw_rows, jw_cols, n * m)
        if self.small:
            # Where each pair's 3×3 Hessian block goes in ∂w/∂x (dense, flat indices).
            a, b = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
            i, j = self._pair_i[:, None, None], self._pair_j[:, None, None]
            ncol = n * width
            self._hess_flat = {
                "ii": flat_index(i * m + a, i * width + b, ncol),
                "ij": flat_index(i * m + a, j * width + b, ncol),
                "jj": flat_index(j * m + a, j * width + b, ncol),
                "ji": flat_index(j * m + a, i * width + b, ncol),
            }

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray | sp.csc_matrix:
        """∂ẋ/∂x (flat state) of the continuous closed loop, exact; dense for small teams.

        Under faults: at the estimated positions, without the stale links' coupling and
        with the hover law's; a wind field's variation over space is left out (the
        turbulence's ∂w/∂c_b, a few 1/s: the solver's Newton iteration absorbs it)."""
        self.jacobian_evaluations += 1
        n, m, width = self.n, self.m, self.width
        size = n * width
        x = np.ascontiguousarray(x, dtype=float).reshape(n, width)
        xs, w, pairs, reference = self._inputs(t, x)
        positions = xs[:, self.layout.position]
        block = self._call(self._jac, t, x, w, reference[2], self.par)
        jx, jw = block[:, : self._nnz_x], block[:, self._nnz_x :]
        scale = self.soft_start(t)
        fs = self.faults
        if self.small:
            dw = scale * self._w_pos_dense + self._w_rest_dense
            if self.avoidance is not None:
                # every pair (c = 0 outside the band), so the flat indices are fixed
                self.add_hessian_dense(dw, positions, pairs, self._hess_flat)
            if fs is not None:
                corr = fs.jacobian_correction(t, scale, dense=True)
                if corr is not None:
                    dw += corr
            if self.tracking is not None:
                index, values = self.tracking.jacobian_dense(t, scale, size)
                dw.flat[index] += values
            e = np.zeros((size, n * m))
            e.flat[self._jw_flat] = jw.ravel()
            out = e @ dw
            out.flat[self._jx_flat] += jx.ravel()
            return out
        dw_sparse = scale * self._w_pos + self._w_rest
        if self.avoidance is not None and pairs.i.size:
            dw_sparse = dw_sparse + self.hessian_sparse(positions, pairs)
        if fs is not None:
            corr = fs.jacobian_correction(t, scale, dense=False)
            if corr is not None:
                dw_sparse = dw_sparse + corr
        if self.tracking is not None:
            dw_sparse = dw_sparse + self.tracking.jacobian_sparse(t, scale)
        e_sparse = sp.csr_matrix((jw.ravel(), self._jw_index), shape=(size, n * m))
        diag = sp.csr_matrix((jx.ravel(), self._jx_index), shape=(size, size))
        return (diag + e_sparse @ dw_sparse).tocsc()

    # ------------------------------------------------------------------ sampled loop
    def sampled_parameters(self, memory_time: float, rate_on: bool) -> np.ndarray:
        """The kernels' ``par`` with the φ̇_d filter's time constant (φ̇_d from its state,
        or 0); the control period is the team's own."""
        return self._parameters(rate_on=rate_on, memory_time=memory_time)

    def control(
        self,
        t: float,
        x: np.ndarray,
        memory: np.ndarray | None,
        par: np.ndarray,
        pairs: Pairs,
        law_memory: np.ndarray | None = None,
    ) -> Signals:
        """The controller at one sample (``memory`` the φ_d filter's state, ``law_memory``
        the law's; None: zeros); ``pairs`` at the true positions (under sensing noise they
        are found again at the estimates)."""
        return self.law_step(t, x, memory, par, pairs, law_memory)[0]

    def law_step(
        self,
        t: float,
        x: np.ndarray,
        memory: np.ndarray | None,
        par: np.ndarray,
        pairs: Pairs,
        law_memory: np.ndarray | None = None,
    ) -> tuple[Signals, np.ndarray | None, np.ndarray | None]:
        """:meth:`control`, with the law's next memory and its start value (None, None for
        a law without memory)."""
        fs = self.faults
        alpha_d, alpha_d_rate, ref = self.reference(t)
        if fs is None:
            q, qd = self.split(x)
            w = self.messages(t, q, qd, alpha_d, alpha_d_rate, pairs, x)
        else:
            xs = fs.sensed(t, x)
            q, qd = self.split(xs)
            if fs.noise is not None:
                pairs = self.pairs(np.ascontiguousarray(q[:, self.layout.position]))
            w = self.messages(t, q, qd, alpha_d, alpha_d_rate, pairs, xs)
            w = fs.adjust_messages(t, x, xs, w, self.soft_start(t))
        if self.tracking is not None:  # the leader and the moving shape (.tracking)
            w = self.tracking.adjust(t, q, qd, w, self.soft_start(t))
        w = self.filter_messages(t, q, qd, w, pairs)  # a per-agent safety filter's Δw_f
        q = np.ascontiguousarray(q)
        qd = np.ascontiguousarray(qd)
        z = np.ascontiguousarray(memory) if memory is not None else np.zeros((self.n, 3))
        arrays: tuple[np.ndarray, ...] = (q, qd, w, z, ref, par)
        mem = self.memory_size
        if mem:
            m = np.zeros((self.n, mem)) if law_memory is None else law_memory
            arrays = (*arrays, np.ascontiguousarray(m, dtype=float))
        pointers = [data_pointer(a) for a in arrays[:4]] + [self._pointer(ref), self._pointer(par)]
        pointers += [data_pointer(a) for a in arrays[6:]]  # the law's memory
        block = self._control.call_block(self.n, arrays, pointers)
        # outputs: thrust, thrust_raw, torque, torque_raw, φ_d, u(, m_next, m_start)
        sig = self.signals(block, self._control.offsets, (4, 0, 1, 2, 3, 5), alpha_d)
        if not mem:
            return sig, None, None
        off = self._control.offsets
        return sig, block[:, off[6] : off[7]], block[:, off[7] : off[8]]

    def plant_step(
        self, x: np.ndarray, act: Actuation, h: float, substeps: int, t: float = 0.0
    ) -> np.ndarray:
        """x after ``substeps`` RK4 steps of length h from time t under held commands (in
        C; with wind, stage by stage, the wind evaluated at each stage's bodies)."""
        if self.faults is not None and self.faults.wind is not None:
            return self.faults.plant_rk4(x, act, t, h, substeps)
        return self._lib.rk4(x, act.rotor_thrusts, act.joint_torques, h, substeps)
