"""The time loops, the package's only ones: one continuous, one sampled (issue 11).

``run_continuous_fast`` steps a scipy ``OdeSolver`` (or fixed-step RK4) on
:meth:`FastTeam.rhs` with the exact Jacobian :meth:`FastTeam.jacobian`; ``run_sampled_fast``
holds the controller's commands for one period and takes the plant's RK4 sub-steps in C.
Both run on compiled kernels or on CasADi's VM alike (:mod:`.vm`). The numpy oracle's
loops (tests/oracle/integrate.py) have the same semantics: logging, event detection (the
same bisection on the dense output), the first-order φ_d filter of sampled runs and the
counters; only the cheap "nothing happened" checks are done here, and whenever one fires
:class:`Monitor` decides and words the event.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from quadmanip.sim.controller import TeamPlant, command_of
from quadmanip.sim.fast.loopkernel import euler_filter_step
from quadmanip.sim.fast.record import Recorder
from quadmanip.sim.fast.team import FastTeam, Pairs
from quadmanip.sim.fast.teamloop import SmallTeamLoop
from quadmanip.sim.fast.teamloop import obstacle as team_loop_obstacle
from quadmanip.sim.interface import ControllerMemory, Plant, TeamState
from quadmanip.sim.layout import POSITION, TILT
from quadmanip.sim.monitor import DIVERGENCE_BOUND, Monitor
from quadmanip.sim.result import Event
from quadmanip.sim.stepping import (
    SOLVERS,
    Progress,
    RK4Stepper,
    ScipyStepper,
    Stepper,
    first_bad_time,
    sample_times,
)

JACOBIAN_METHODS = ("LSODA", "BDF", "Radau")


def _finite(x: np.ndarray) -> bool:
    """Finite and within the divergence bound (a NaN makes the max NaN, so False)."""
    return bool(np.abs(x).max() <= DIVERGENCE_BOUND)


def _fault_of(monitor: Monitor) -> Any:
    """A FaultMonitor's fault state (its ``falling`` mask: fallen agents may tumble), or
    None; looked up once per run, not per step."""
    return getattr(monitor, "fault", None)


def _maybe_event(x: np.ndarray, monitor: Monitor, pairs: Pairs | None, fault: Any = None) -> bool:
    """False only when Monitor.check would certainly find nothing at x (``fault``:
    :func:`_fault_of` the monitor)."""
    if not _finite(x):
        return True
    tilt = np.abs(x[:, TILT])
    if fault is not None and fault.falling.any():
        tilt = tilt[~fault.falling]
    if tilt.size and tilt.max() >= monitor.flip_angle:
        return True
    if pairs is not None and pairs.d2.size:
        r = monitor.safe_distance
        return bool(pairs.d2.min() <= r * r)
    return False


def _empty_pairs() -> Pairs:
    return Pairs(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0))


def _pairs(team: FastTeam, x: np.ndarray) -> Pairs:
    """The team's pairs at x (none for a single agent or a non-finite state)."""
    if team.n < 2 or not _finite(x):
        return _empty_pairs()
    return team.pairs(np.ascontiguousarray(x[:, POSITION]))


def _track_min_distance(rec: Recorder, pairs: Pairs) -> None:
    """The closest approach over all steps, from the pairs the step found anyway.

    Exact whenever some pair came within the search radius at some step (then the
    closest approach is among them) and always for teams small enough to search all
    pairs; otherwise the steps without a pair inside R count as > R and the value is the
    minimum over the logged samples (the reference path runs a nearest-neighbour query
    every step for this one number).
    """
    if pairs.d2.size:
        rec.min_step_distance = min(rec.min_step_distance, math.sqrt(float(pairs.d2.min())))


def _error(rec: Recorder, t: float, exc: BaseException) -> None:
    message = " ".join(f"{type(exc).__name__}: {exc}".split())
    rec.stop(Event("error", float(t), (), f"the run failed at t = {float(t):.6g} s: {message}"))


def run_continuous_fast(
    team: FastTeam,
    x0: np.ndarray,
    t_end: float,
    sample_dt: float,
    monitor: Monitor,
    rec: Recorder,
    method: str = "LSODA",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float = 0.05,
    fixed_dt: float = 1e-3,
    progress: Progress | None = None,
) -> Recorder:
    """Integrate the continuous closed loop from x0 on [0, t_end] (integrate.run_continuous).

    Under faults (``team.faults``), as the reference: the solver restarts where a fault
    changes the loop, its step is capped at a message delay τ (the method of steps: a
    delayed value always comes from an accepted step's dense output), and each accepted
    step goes into the history the messages are read from.

    An adaptive solver whose last ``monitor.time_scale_steps`` accepted steps cover less
    than that many ``monitor.time_scale_floor`` stops the run as "unphysical" (the closed
    loop's time scale is far below any control period, :mod:`quadmanip.sim.monitor`);
    not for fixed-step RK4 or a ``max_step`` under 10 floors, whose steps the user chose.
    """
    shape = x0.shape
    fun = team.rhs
    jac: Callable | None = team.jacobian if method in JACOBIAN_METHODS else None
    faults = team.faults  # quadmanip.sim.fast.faults.FastFaults or None
    ends = [t_end]  # the solver restarts where a fault changes the loop
    if faults is not None:
        faults.start(0.0, x0)
        max_step = faults.max_step(max_step)
        ends = [*faults.breakpoints(t_end), t_end]
    samples = sample_times(t_end, sample_dt)
    rec.record(0.0, x0, team.derivative(0.0, x0)[1], _pairs(team, x0))
    next_sample = 1
    fault = _fault_of(monitor)
    if _maybe_event(x0, monitor, _pairs(team, x0), fault):
        event = monitor.check(0.0, x0)
        if event is not None:
            rec.stop(event)
            return rec

    def make_stepper(t0: float, y0: np.ndarray, t1: float) -> Stepper:
        if method == "RK4":
            return RK4Stepper(fun, y0, t1, fixed_dt, t0)
        solver = SOLVERS[method](fun, t0, y0, t1, rtol=rtol, atol=atol, max_step=max_step, jac=jac)
        return ScipyStepper(solver)

    watch = None
    if method != "RK4" and max_step >= 10 * monitor.time_scale_floor:
        watch = monitor.step_watch()
    segment = 0
    stepper = make_stepper(0.0, x0.ravel(), ends[0])
    history = faults is not None and faults.history is not None
    try:
        while stepper.t < t_end:
            if faults is not None and stepper.t >= ends[segment] - 1e-12 * max(1.0, t_end):
                segment += 1
                faults.advance(stepper.t, stepper.y.reshape(shape))
                stepper = make_stepper(stepper.t, stepper.y.copy(), ends[segment])
            t_old = stepper.t
            message = stepper.step()
            if message is not None:
                rec.stop(Event("diverged", t_old, (), f"solver failed: {message}"))
                break
            rec.steps += 1
            t_new = stepper.t
            x_new = stepper.y.reshape(shape)
            dense: list[Callable] = []  # built only when a sample or an event needs it

            def interp(t: float, dense=dense, stepper=stepper) -> np.ndarray:
                if not dense:
                    dense.append(stepper.dense())
                return dense[0](t)

            def state_at(t: float) -> np.ndarray:
                return np.asarray(interp(t)).reshape(shape)

            if history:
                assert faults is not None
                if not dense:
                    dense.append(stepper.dense())
                faults.observe(t_old, t_new, dense[0], x_new)
            pairs = _pairs(team, x_new)
            event = None
            if _maybe_event(x_new, monitor, pairs, fault):
                event = monitor.check(t_new, x_new)
            t_stop = t_new
            if event is not None:
                t_stop = first_bad_time(
                    interp, t_old, t_new, lambda t: monitor.check(t, state_at(t)) is not None
                )
                event = monitor.check(t_stop, state_at(t_stop)) or event
            elif watch is not None and (span := watch.accept(t_new)) is not None:
                sig = team.derivative(t_new, x_new)[1]
                event = monitor.unphysical(t_new, span, t_new - t_old, team.spec, sig)
            while next_sample < len(samples) and samples[next_sample] <= t_stop + 1e-12:
                ts = float(samples[next_sample])
                xs = x_new if abs(ts - t_new) < 1e-12 else state_at(ts)
                rec.record(ts, xs, team.derivative(ts, xs)[1], _pairs(team, xs))
                next_sample += 1
            if team.n > 1:
                _track_min_distance(rec, pairs)
            if event is not None:
                xe = state_at(t_stop)
                if rec.last_time < t_stop - 1e-12:
                    rec.record(t_stop, xe, team.derivative(t_stop, xe)[1], _pairs(team, xe))
                event.time = t_stop
                rec.stop(event)
                break
            if progress is not None:
                progress(t_new)
    except KeyboardInterrupt:
        rec.stop(Event("interrupted", stepper.t, (), "interrupted by the user"))
    except Exception as exc:  # reported as the run's status, never lost
        _error(rec, stepper.t, exc)
    rec.rhs_evaluations = team.rhs_evaluations
    rec.jacobian_evaluations = team.jacobian_evaluations
    return rec


def sampled_log_count(t_end: float, rate: float, sample_dt: float) -> int:
    """How many samples run_sampled logs (k % log_every == 0, and the last period)."""
    period = 1.0 / rate
    n_periods = int(math.floor(t_end / period + 1e-9))
    log_every = max(1, int(round(sample_dt / period)))
    count = n_periods // log_every + 1
    return count + (1 if n_periods % log_every else 0)


def run_sampled_fast(
    team: FastTeam,
    x0: np.ndarray,
    t_end: float,
    rate: float,
    sample_dt: float,
    monitor: Monitor,
    rec: Recorder,
    plant_dt: float = 1e-3,
    use_desired_rate: bool = True,
    progress: Progress | None = None,
    compiled_loop: bool = True,
    plant: Plant | None = None,
) -> Recorder:
    """Sampled-data control at ``rate`` Hz (zero-order hold), plant by RK4 sub-steps in C.

    Each period the held command (a :class:`~quadmanip.sim.interface.Command`) steps a
    :class:`~quadmanip.sim.interface.Plant` from time t: ``plant``, by default the team's
    own (:class:`~quadmanip.sim.controller.TeamPlant`: the compiled RK4 at ``plant_dt``
    with the fault stages); another (MuJoCo, :mod:`quadmanip.sim.mujoco_plant`) runs the
    Python loop.

    Small teams (up to :data:`.teamloop.MAX_AGENTS` agents) without faults, with the
    potential "apf" or no avoidance, on the C kernels, run the periods between two
    logged samples in one C call (:mod:`.teamloop`, ``compiled_loop`` True): Python is
    entered once per logged sample, and runs itself any period where a cheap event check
    fires, so events are found at the same sample. Everything else (faults, another
    safety filter, a per-agent filter, the CasADi VM, larger teams) runs the Python loop
    below, one iteration per period; both give the same results to round-off.
    """
    period = 1.0 / rate
    n_periods = int(math.floor(t_end / period + 1e-9))
    sub = max(1, int(math.ceil(period / plant_dt - 1e-9)))
    h = period / sub
    log_every = max(1, int(round(sample_dt / period)))
    x = np.ascontiguousarray(x0, dtype=float).copy()
    z: np.ndarray | None = None  # filter state of φ_d: φ̇_d = (φ_d − z)/τ
    memory: np.ndarray | None = None  # the law's memory at this sample (None: none yet)
    blend = 1.0 - math.exp(-period / team.tau)
    par_on = team.sampled_parameters(team.tau, rate_on=True)
    par_off = team.sampled_parameters(team.tau, rate_on=False)
    faults = team.faults  # quadmanip.sim.fast.faults.FastFaults or None
    if faults is not None:
        faults.start(0.0, x0)
    loop: SmallTeamLoop | None = None
    driven: Plant = TeamPlant(team, plant_dt) if plant is None else plant
    state: TeamState | None = None  # x as the plant returned it (None: build it from x)
    no_memory = ControllerMemory(np.zeros((team.n, 0)), np.zeros((team.n, 0)))
    fault = _fault_of(monitor)
    k = 0
    in_python = True  # period 0 (the filter's and the memory's start) runs in Python
    try:
        # a plant of its own is one of teamloop.obstacle's reasons (passed only then)
        extra = () if plant is None else (plant,)
        if compiled_loop and team_loop_obstacle(team, monitor, *extra) is None:
            loop = SmallTeamLoop(
                team,
                monitor,
                period=period,
                sub=sub,
                h=h,
                rate_on=use_desired_rate,
                par=par_on if use_desired_rate else par_off,
                blend=blend,
                last=n_periods,
            )
        while k <= n_periods:
            if loop is not None and not in_python:
                # the periods up to the next logged sample in one C call
                k_stop = min(n_periods, -(-k // log_every) * log_every)
                status, reached, steps, sig_log, x_log = loop.run(x, z, memory, k, k_stop)
                state = None  # x moved on in C
                rec.steps += steps
                rec.rhs_evaluations += 4 * sub * steps
                if team.n > 1:
                    rec.min_step_distance = min(rec.min_step_distance, loop.closest_distance())
                if progress is not None and steps:
                    progress((k + steps) * period)
                if status == 1:  # a cheap check fired at period ``reached``: Python runs it
                    k, in_python = reached, True
                    continue
                assert sig_log is not None and x_log is not None
                rec.record(k_stop * period, x_log, sig_log, _pairs(team, x_log))
                if k_stop == n_periods:
                    break
                k = k_stop + 1
                continue
            in_python = loop is None
            t = k * period
            if faults is not None:
                faults.advance(t, x)
            pairs = _pairs(team, x)
            if k > 0 and x.shape[0] > 1:
                _track_min_distance(rec, pairs)
            if team.memory_size and memory is None:
                # first sample: the law's memory at its start value (LawOutput.memory_start)
                start = team.law_step(t, x, None, par_off, pairs)[2]
                assert start is not None
                memory = start.copy()
            if use_desired_rate and z is None:
                # first sample: the filter starts at rest on φ_d, so φ̇_d = 0
                first = team.control(t, x, None, par_off, pairs, memory)
                z = first.control.euler_desired.copy()
            if use_desired_rate:
                sig, memory_next, _ = team.law_step(t, x, z, par_on, pairs, memory)
            else:
                sig, memory_next, _ = team.law_step(t, x, None, par_off, pairs, memory)
            if memory_next is not None:
                memory = memory_next.copy()
            if z is not None:
                # the same first-order filter as the continuous runs, discretised exactly
                z = euler_filter_step(z, sig.control.euler_desired, blend)
            if k % log_every == 0 or k == n_periods:
                rec.record(t, x, sig, pairs)
            if _maybe_event(x, monitor, pairs, fault):
                event = monitor.check(t, x)
                if event is not None:
                    rec.stop(event)
                    break
            if k == n_periods:
                break
            if state is None:
                state = TeamState.from_array(x)
            state = driven.step(state, command_of(sig, no_memory, copy=False), period, t=t)
            x = state.as_array()
            rec.rhs_evaluations += 4 * sub
            rec.steps += 1
            if progress is not None:
                progress(t + period)
            k += 1
    except KeyboardInterrupt:
        rec.stop(Event("interrupted", k * period, (), "interrupted by the user"))
    except Exception as exc:  # reported as the run's status, never lost
        _error(rec, k * period, exc)
    return rec
