"""Faults as stages of the compiled fast path (the same semantics as the reference path).

:class:`FastFaults` is built from a run's :class:`~quadmanip.sim.spec.FaultSettings` and hung on a
:class:`~quadmanip.sim.fast.team.FastTeam`; the loops of :mod:`quadmanip.sim.fast.run`
call its hooks (``start``, ``advance``, ``observe``) as the reference integrators call
:class:`quadmanip.sim.faults.FaultModel`'s. Each fault is one stage of one evaluation:

* **sensing** — the agents' estimates x̂ = x + noise(t) feed the messages and the
  kernel's controller (the faulty kernel's input ``f`` carries the noise; its plant
  integrates the true state); a sensing range fades the avoidance in (``team.reach``);
* **exchange** — w is computed from the estimates as if every message were current, then
  each stale link (delayed, or its message lost) is corrected by what its receiver
  really holds, read from the run's :class:`~quadmanip.sim.faults.History`:
  w_i −= s(t) a_ij (p̂_j(t) − p̂_j(s_ij)) + b_ij (v̂_j(t) − v̂_j(s_ij)), and the arm's
  K²_α Σ_j s_α,j likewise; the Jacobian loses the stale links' coupling blocks;
* **failures** — edge losses and failed agents swap the team's graphs; a hovering agent's
  position message becomes −k (p̂ − p_hold) and it does no avoidance (``team.mute``); a
  falling one's thrusts and torques are masked in the kernel (``alive`` = 0);
* **disturbance** — the wind (or a registered disturbance, :mod:`quadmanip.sim.faults.
  disturbance`) at each body's centre of mass (centres from the ``cl_coms`` kernel) goes
  into the kernel, which adds the drag's generalised force to the plant; a force F_b
  goes in as the wind v_b + F_b / k̂ through the drag k̂;
* **actuator limits** — the kernels' own limits, replaced (:func:`build_faults` callers).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.sim.fast import symbolic
from quadmanip.sim.fast.fault_kernels import motion_library, wind_library
from quadmanip.sim.fast.messages import linear_blocks
from quadmanip.sim.faults.common import EPS, MAX_STALE_SLOTS
from quadmanip.sim.faults.disturbance import AirFlow, Bodies, kernel_wind, make_disturbance
from quadmanip.sim.faults.exchange import Drops, History, drop_changes, exchange_for
from quadmanip.sim.faults.failures import FaultMonitor, Timeline, dead
from quadmanip.sim.faults.report import fault_report
from quadmanip.sim.faults.sensing import (
    NOISE_POSITION,
    NOISE_VELOCITY,
    SensingNoise,
    sense_state,
)
from quadmanip.sim.faults.wind import body_names, drag_coefficients
from quadmanip.sim.monitor import Monitor
from quadmanip.sim.signals import Actuation
from quadmanip.sim.spec import FaultSettings


def _remove(
    adjacency: sp.csr_matrix, edges: list[tuple[int, int]], failed: list[int]
) -> sp.csr_matrix:
    """The adjacency without the undirected ``edges`` and the ``failed`` agents' links."""
    coo = adjacency.tocoo()
    keep = np.ones(coo.nnz, dtype=bool)
    for i, j in edges:
        keep &= ~(((coo.row == i) & (coo.col == j)) | ((coo.row == j) & (coo.col == i)))
    for i in failed:
        keep &= (coo.row != i) & (coo.col != i)
    out = sp.csr_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=coo.shape)
    out.sort_indices()
    return out


class FastFaults:
    """A run's fault stages on the fast path (see the module doc)."""

    def __init__(
        self, settings: FaultSettings, team: Any, rate: float | None, detection_radius: float
    ) -> None:
        cfg = settings.config
        self.config, self.team = cfg, team
        self.seed = settings.seed
        n = self.n = team.n
        self.n_dof = team.n_dof
        self.layout = team.layout  # the state's columns (quadmanip.sim.layout)
        self.sampled = rate is not None
        self.rate = float(rate) if rate is not None else float(cfg.message_rate)
        self.delay = float(cfg.message_delay)
        self.messages_active = bool(cfg.messages_active)
        self.timeline = Timeline(cfg)
        s = cfg.sensing
        self.noise = (
            SensingNoise(
                self.seed, n, s.position_noise, s.attitude_noise, s.velocity_noise, s.noise_rate
            )
            if cfg.noise_active
            else None
        )
        # the safety filter's radius (R for the potential): a shorter range fades it in
        big_r = team.avoidance[0] if team.avoidance is not None else float(detection_radius)
        team.reach = s.range if s.range is not None and s.range < big_r else None
        # the disturbance (the built-in wind or a registered one; sim.faults.disturbance)
        self.wind = make_disturbance(cfg, self.seed)
        names = body_names(team.spec)
        self.nb = len(names)
        self.body_names = tuple(names)
        self.drag = (
            drag_coefficients(names, cfg.wind.drag) if self.wind is not None else np.zeros(self.nb)
        )
        # air the same at every body (the wind without turbulence): no centres needed
        self.uniform_wind = isinstance(self.wind, AirFlow) and bool(self.wind.uniform)
        if self.wind is not None:
            lib = wind_library(team.spec, team.vm)
            self._coms, self._drag, self._plant, self._step = (
                lib["cl_coms"],
                lib["cl_drag"],
                lib["cl_plant_wind"],
                lib["cl_step_wind"],
            )
            self._velocities: Any = None  # cl_com_velocity, built on first use
        self.graph_a, self.graph_b = team.adjacency_a.tocsr(), team.adjacency_b.tocsr()
        self.hold_gain = np.asarray(self.graph_a.sum(axis=1), dtype=float).ravel()
        links = (abs(self.graph_a) + abs(self.graph_b)).tocoo()
        order = np.lexsort((links.col, links.row))  # row-major: as the (n, n) matrix
        self.link_i = links.row[order].astype(np.intp)  # receiver
        self.link_j = links.col[order].astype(np.intp)  # sender
        flat = self.link_i.astype(np.int64) * n + self.link_j
        self.drops = (
            Drops(self.seed, cfg.drop_probability, n, flat) if cfg.drop_probability > 0.0 else None
        )
        # the registered exchange model of these settings (sim.faults.exchange)
        self.exchange = exchange_for(
            (self.link_i.size,), self.delay, self.rate, self.sampled, self.drops
        )
        self.history: History | None = None
        self.hover = np.zeros(n, dtype=bool)
        self.fall = np.zeros(n, dtype=bool)
        self.hold = np.zeros((n, 3))
        self._started = False
        self._corrections: dict[Any, tuple[Any, Any]] = {}
        self._dense_cache: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._times_memo: tuple[float, np.ndarray] | None = None
        self.k2 = np.asarray(team.k2, dtype=float)
        self.lam = np.asarray(team.lambda_alpha, dtype=float)
        self.faulty_kernel = team.faulty_kernel
        self._f: np.ndarray | None = None
        if team.faulty_kernel:
            self._f = np.zeros((n, symbolic.fault_input_size(team.spec)))
            self._f[:, 9] = 1.0  # everyone alive

    # ------------------------------------------------------------- the run's hooks
    @property
    def falling(self) -> np.ndarray:
        return self.fall

    def breakpoints(self, t_end: float) -> list[float]:
        """Times in (0, t_end) where the closed loop changes (the solver restarts there)."""
        times = self.timeline.times()
        if self.wind is not None:
            times |= set(self.wind.breakpoints())
        if self.drops is not None and not self.sampled:
            times |= set(drop_changes(self.drops, True, t_end, self.rate))
        return sorted(t for t in times if EPS < t < t_end - EPS)

    def max_step(self, max_step: float) -> float:
        """The solver's step cap: at most τ, so delayed values come from accepted steps."""
        return min(max_step, self.delay) if self.delay > 0.0 else max_step

    def start(self, t: float, x: np.ndarray) -> None:
        self.timeline.reset()
        self._started = False
        self.history = None
        self._times_memo = None
        if self.messages_active:
            stale = MAX_STALE_SLOTS / self.rate if self.drops is not None else 0.0
            self.history = History(t, x, self.delay + stale + 1.0)
        self.advance(t, x)

    def advance(self, t: float, x: np.ndarray) -> None:
        """Apply every fault due by t; sampled runs: record x and forget what no message
        can reach any more."""
        if self.timeline.advance(t, x[:, self.layout.position]) or not self._started:
            self._started = True
            self._apply_phase()
        if self.history is not None and self.sampled:
            self.history.add_point(t, x)
            s = self._message_times(t)[self.active]
            if s.size:
                self.history.forget_before(float(s.min()) - 1.0 / self.rate)

    def observe(self, t0: float, t1: float, interp: Any, x1: np.ndarray) -> None:
        """Continuous runs: an accepted step [t0, t1] and its dense output."""
        if self.history is not None and not self.sampled:
            self.history.add_segment(t0, t1, interp, x1)

    def _apply_phase(self) -> None:
        tl = self.timeline
        self.hover, self.fall, self.hold = tl.masks(self.n)
        failed = sorted(tl.failed)
        a = _remove(self.graph_a, tl.lost_edges("position"), failed)
        b = _remove(self.graph_b, tl.lost_edges("velocity"), failed)
        self.team.set_graphs(a, b, key=tl.key())
        self.team.mute = self.hover.copy() if self.hover.any() else None
        self.a_e = np.asarray(a[self.link_i, self.link_j], dtype=float).ravel()
        self.b_e = np.asarray(b[self.link_i, self.link_j], dtype=float).ravel()
        self.arm_e = (self.a_e > 0.0).astype(float)
        self.active = (self.a_e > 0.0) | (self.b_e > 0.0)
        self._active_idx = np.flatnonzero(self.active)
        self._corrections.clear()
        self._dense_cache.clear()
        if self._f is not None:
            self._f[:, 9] = (~self.fall).astype(float)

    def monitor(self, monitor: Monitor) -> Monitor:
        return FaultMonitor(monitor.safe_distance, monitor.n_dof, monitor.flip_angle, self)

    # ------------------------------------------------------------- sensing, kernel input
    def sensed(self, t: float, x: np.ndarray) -> np.ndarray:
        """The agents' own estimates of x at t (x itself without noise)."""
        return sense_state(self.noise, t, x, self.n_dof)

    def _uniform(self, t: float) -> np.ndarray:
        """The wind at t when it is the same everywhere (3,)."""
        assert self.wind is not None
        return self.wind.air_velocity(t, None)

    def bodies(self, q: np.ndarray, qd: np.ndarray) -> Bodies:
        """The bodies at (q, q̇), their centres and velocities computed when asked for."""
        q = np.ascontiguousarray(q, dtype=float)

        def velocities() -> np.ndarray:
            if self._velocities is None:
                self._velocities = motion_library(self.team.spec, self.team.vm)["cl_com_velocity"]
            return self._velocities(self.n, q, np.ascontiguousarray(qd, dtype=float))[0]

        return Bodies(
            self.body_names, self.drag, self.n, lambda: self._coms(self.n, q)[0], velocities
        )

    def _kernel_wind(
        self, t: float, q: np.ndarray, qd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' (wind (n, 3 nb), drag (nb,)) for the disturbance at (t, q, q̇)."""
        assert self.wind is not None
        return kernel_wind(self.wind, t, self.bodies(q, qd))

    def kernel_input(self, t: float, x: np.ndarray) -> np.ndarray:
        """The faulty kernel's f (n, ·): [noise (9), alive, wind at the bodies, drag]."""
        assert self._f is not None
        f = self._f
        if self.noise is not None:
            f[:, 0:9] = self.noise(t)
        if self.wind is not None:
            nb = self.nb
            wind, drag = self._kernel_wind(t, *self.layout.split(x))
            f[:, 10 : 10 + 3 * nb] = wind
            f[:, 10 + 3 * nb :] = drag
        return f

    def actuation(self, act: Actuation) -> Actuation:
        """The actuation mask of the fallen agents (thrusts, torques and flags)."""
        return dead(act, self.fall) if self.fall.any() else act

    # ------------------------------------------------------------- exchange
    def _message_times(self, t: float) -> np.ndarray:
        memo = self._times_memo
        if memo is not None and memo[0] == t:
            return memo[1]
        s = self.exchange.message_times(t)
        self._times_memo = (t, s)  # asked again by the same sample or evaluation
        return s

    def _stale(self, t: float) -> list[tuple[float, np.ndarray]]:
        """The links whose receiver holds an older state than the sender's current one,
        grouped by the time of that state: [(s, link indices)] (the others hear it live)."""
        if self.drops is None:  # a delay only: every link holds t − τ
            return [(t - self.delay, self._active_idx)] if self._active_idx.size else []
        s = self._message_times(t)
        idx = np.flatnonzero((s < t) & self.active)
        if not idx.size:
            return []
        times = s[idx]
        if times.min() == times.max():
            return [(float(times[0]), idx)]
        uniq, inverse = np.unique(times, return_inverse=True)
        return [(float(tm), idx[inverse == u]) for u, tm in enumerate(uniq)]

    def adjust_messages(
        self, t: float, x: np.ndarray, xs: np.ndarray, w: np.ndarray, scale: float
    ) -> np.ndarray:
        """w from current estimates → w from what each agent really holds (in place)."""
        if self.messages_active:
            groups = self._stale(t)
            if groups:
                self._correct(t, x, xs, w, scale, groups)
        if self.hover.any():
            h = self.hover
            w[h, 0:3] = -self.hold_gain[h, None] * (xs[h, 0:3] - self.hold[h])
        return w

    def _held(
        self, tm: float, t: float, x: np.ndarray, rows: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p̂, v̂, ŝ_α) that the agents ``rows`` (None: all) estimated at tm and sent."""
        assert self.history is not None
        lay = self.layout
        xm = self.history.at(tm, t, x)
        if rows is not None:
            xm = xm[rows]
        pos, vel = xm[:, lay.position], xm[:, lay.velocity]
        if self.noise is not None:
            z = self.noise(tm)
            if rows is not None:
                z = z[rows]
            pos, vel = pos + z[:, NOISE_POSITION], vel + z[:, NOISE_VELOCITY]
        alpha_d, alpha_d_rate, _ = self.team.reference(max(tm, 0.0))
        if rows is not None:
            alpha_d, alpha_d_rate = alpha_d[rows], alpha_d_rate[rows]
        slide = (xm[:, lay.joint_rates] - alpha_d_rate) + self.lam * (xm[:, lay.joints] - alpha_d)
        return pos, vel, slide

    def _dense_links(
        self, sel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(W_pos, W_rest, W_pos + W_rest, arm) of the links ``sel``, dense (cached): the
        blocks of :func:`linear_blocks` of their weights, so that (s W_pos + W_rest)
        (x̂_t − x̂_s) takes off what the stale links add to w (their arm part at a fixed
        α_d; the sum for s = 1, one product), and the links' arm coupling (n, n)."""
        key = sel.tobytes()
        hit = self._dense_cache.get(key)
        if hit is None:
            n = self.n
            shape = (n, n)
            i, j = self.link_i[sel], self.link_j[sel]
            a_st = sp.csr_matrix((self.a_e[sel], (i, j)), shape=shape)
            b_st = sp.csr_matrix((self.b_e[sel], (i, j)), shape=shape)
            arm_st = sp.csr_matrix((self.arm_e[sel], (i, j)), shape=shape)
            w_pos, w_rest = linear_blocks(
                a_st, b_st, -arm_st, self.n_dof, self.team.width, self.k2, self.lam
            )
            pos_d, rest_d = w_pos.toarray(), w_rest.toarray()
            hit = (pos_d, rest_d, pos_d + rest_d, arm_st.toarray())
            if len(self._dense_cache) > 256:
                self._dense_cache.clear()
            self._dense_cache[key] = hit
        return hit

    def _correct(
        self,
        t: float,
        x: np.ndarray,
        xs: np.ndarray,
        w: np.ndarray,
        scale: float,
        groups: list[tuple[float, np.ndarray]],
    ) -> None:
        """w_i −= s a_ij (p̂_j(t) − p̂_j(s_ij)) + b_ij (v̂_j(t) − v̂_j(s_ij)) and the arm's
        K²_α a_ij (ŝ_j(s_ij) − ŝ_j(t)) added, over the stale links."""
        k, n = self.n_dof, self.n
        if self.team.dense_graphs:  # small teams: one dense product per group
            self._correct_dense(t, x, xs, w, scale, groups)
            return
        alpha_d, alpha_d_rate, _ = self.team.reference(t)
        lay = self.layout
        p_now, v_now = xs[:, lay.position], xs[:, lay.velocity]
        s_now = (xs[:, lay.joint_rates] - alpha_d_rate) + self.lam * (xs[:, lay.joints] - alpha_d)
        idx = np.concatenate([sel for _, sel in groups])
        src, dst = self.link_j[idx], self.link_i[idx]
        held = np.empty((idx.size, 6 + (k - 6)))  # p̂, v̂, ŝ_α as the receivers hold them
        start = 0
        for tm, sel in groups:
            rows = src[start : start + sel.size]
            pos, vel, slide = self._held(tm, t, x, rows)
            held[start : start + sel.size] = np.concatenate([pos, vel, slide], axis=1)
            start += sel.size
        dp = self.a_e[idx, None] * (p_now[src] - held[:, 0:3])
        dv = self.b_e[idx, None] * (v_now[src] - held[:, 3:6])
        ds = self.arm_e[idx, None] * (held[:, 6:] - s_now[src])
        for axis in range(3):
            w[:, axis] -= scale * np.bincount(dst, dp[:, axis], n) + np.bincount(
                dst, dv[:, axis], n
            )
        for j in range(k - 6):
            w[:, 3 + j] += self.k2[j] * np.bincount(dst, ds[:, j], n)

    def _correct_dense(
        self,
        t: float,
        x: np.ndarray,
        xs: np.ndarray,
        w: np.ndarray,
        scale: float,
        groups: list[tuple[float, np.ndarray]],
    ) -> None:
        """:meth:`_correct` for small teams: w += (s W_pos + W_rest)(x̂(t) − x̂(s_ij)) over
        each group's links, plus K²_α a_ij (Δα̇_d + Λ_α Δα_d) where α_d moved since."""
        assert self.history is not None
        now = self.team.reference(t)
        for tm, sel in groups:
            w_pos, w_rest, w_one, arm = self._dense_links(sel)
            held = self.sensed(tm, self.history.at(tm, t, x))
            d = (xs - held).reshape(-1)
            w += (w_one @ d if scale == 1.0 else scale * (w_pos @ d) + w_rest @ d).reshape(w.shape)
            then = self.team.reference(max(tm, 0.0))
            if then[2] is not now[2] and not np.array_equal(then[2], now[2]):
                moved = (now[1] - then[1]) + self.lam * (now[0] - then[0])
                w[:, 3:] += self.k2 * (arm @ moved)

    def jacobian_correction(self, t: float, scale: float, dense: bool) -> Any:
        """What ∂w/∂x loses or gains under faults: the stale links' coupling blocks (the
        sender's current state no longer enters) and the hover law's −k I; None if nothing."""
        if not self.messages_active and not self.hover.any():
            return None
        groups = self._stale(t) if self.messages_active else []
        idx = (
            np.sort(np.concatenate([sel for _, sel in groups]))
            if groups
            else np.zeros(0, dtype=np.intp)
        )
        key = (idx.tobytes(), dense)
        hit = self._corrections.get(key)
        if hit is None:
            team, n = self.team, self.n
            shape = (n, n)
            i, j = self.link_i[idx], self.link_j[idx]
            a_st = sp.csr_matrix((self.a_e[idx], (i, j)), shape=shape)
            b_st = sp.csr_matrix((self.b_e[idx], (i, j)), shape=shape)
            arm_st = sp.csr_matrix((-self.arm_e[idx], (i, j)), shape=shape)
            w_pos, w_rest = linear_blocks(
                a_st, b_st, arm_st, self.n_dof, team.width, self.k2, self.lam
            )
            gain = np.where(self.hover, self.hold_gain, 0.0)
            if gain.any():
                zero = sp.csr_matrix(shape)
                hold, _ = linear_blocks(
                    sp.diags(gain).tocsr(), zero, zero, self.n_dof, team.width, self.k2, self.lam
                )
                w_rest = w_rest + hold
            hit = (w_pos.toarray(), w_rest.toarray()) if dense else (w_pos, w_rest)
            self._corrections[key] = hit
        return scale * hit[0] + hit[1]

    # ------------------------------------------------------------- wind in the sampled plant
    def plant_rk4(
        self, x: np.ndarray, act: Actuation, t: float, h: float, substeps: int
    ) -> np.ndarray:
        """integrate.run_sampled's RK4 sub-steps under held commands, with the drag."""
        thrust = np.ascontiguousarray(act.rotor_thrusts, dtype=float)
        torque = np.ascontiguousarray(act.joint_torques, dtype=float)
        n = self.n
        if self.uniform_wind:  # one compiled RK4 step per sub-step, the wind at its stages
            x = np.ascontiguousarray(x, dtype=float)
            hh = np.array([h])
            for m in range(substeps):
                ts = t + m * h
                stages = np.concatenate(
                    [self._uniform(ts), self._uniform(ts + 0.5 * h), self._uniform(ts + h)]
                )
                arrays = (x, thrust, torque, hh, stages, self.drag)
                x = self._step.call_block(n, arrays, [v.ctypes.data for v in arrays])
            return x

        def deriv(y: np.ndarray, ts: float) -> np.ndarray:
            y = np.ascontiguousarray(y)
            wind, drag = self._kernel_wind(ts, *self.layout.split(y))
            arrays = (y, thrust, torque, wind, drag)
            return self._plant.call_block(n, arrays, [v.ctypes.data for v in arrays])

        for m in range(substeps):
            ts = t + m * h
            k1 = deriv(x, ts)
            k2 = deriv(x + 0.5 * h * k1, ts + 0.5 * h)
            k3 = deriv(x + 0.5 * h * k2, ts + 0.5 * h)
            k4 = deriv(x + h * k3, ts + h)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    # ------------------------------------------------------------- report
    def external_force(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """Σ_b J_v,bᵀ k_b (w(t, c_b) − v_b) per agent (n, n_dof), or None without wind."""
        if self.wind is None:
            return None
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        wind, drag = self._kernel_wind(t, q, qd)
        return self._drag(self.n, q, qd, wind, drag)[0]

    def report(self, result: Any) -> dict[str, Any]:
        """What the faults did in this run (stored in ``result.extra["faults"]``)."""
        return fault_report(
            result,
            self.seed,
            self.timeline,
            self.drops,
            True,
            self.rate,
            self.wind,
            self.external_force,
        )
