"""Time integration of the closed loop, continuous or sampled-data, with logging and events.

* Continuous: the closed loop of Sec. 4 is one ODE, stepped by a scipy ``OdeSolver``
  (LSODA, BDF, Radau for the stiff paper gains, errata 16; RK45/DOP853; or fixed-step RK4).
  Logged samples come from the solver's dense output, so the log rate is independent of
  the step size.
* Sampled: the controller runs at a fixed rate and its rotor thrusts and joint torques are
  held (zero-order hold) while the plant is integrated by RK4 sub-steps.

Both stop at the first event (collision, flip, divergence) and on KeyboardInterrupt,
keeping everything logged so far.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from oracle.team import Signals, Team
from quadmanip.sim.monitor import Monitor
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


@dataclass
class Log:
    """Samples accumulated during a run."""

    time: list[float] = field(default_factory=list)
    state: list[np.ndarray] = field(default_factory=list)
    euler_desired: list[np.ndarray] = field(default_factory=list)
    rotor_thrusts: list[np.ndarray] = field(default_factory=list)
    joint_torques: list[np.ndarray] = field(default_factory=list)
    joint_targets: list[np.ndarray] = field(default_factory=list)
    saturated: list[np.ndarray] = field(default_factory=list)
    joint_saturated: list[np.ndarray] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    steps: int = 0
    rhs_evaluations: int = 0
    min_step_distance: float = math.inf
    status: str = "completed"

    def record(self, t: float, x: np.ndarray, sig: Signals) -> None:
        self.time.append(float(t))
        self.state.append(x.copy())
        self.euler_desired.append(sig.control.euler_desired.copy())
        self.rotor_thrusts.append(sig.actuation.rotor_thrusts.copy())
        self.joint_torques.append(sig.actuation.joint_torques.copy())
        self.joint_targets.append(sig.control.joint_targets.copy())
        self.saturated.append(sig.actuation.saturated.copy())
        self.joint_saturated.append(sig.actuation.joint_saturated.copy())

    def trim(self) -> None:
        """Cut every series to the shortest (a signal may land between two appends)."""
        series: list[list[Any]] = [
            self.time,
            self.state,
            self.euler_desired,
            self.rotor_thrusts,
            self.joint_torques,
            self.joint_targets,
            self.saturated,
            self.joint_saturated,
        ]
        n = min(len(v) for v in series)
        for v in series:
            del v[n:]


def _stop(log: Log, event: Event) -> None:
    log.events.append(event)
    log.status = event.kind


def _failed(log: Log, t: float, exc: BaseException) -> None:
    """A run that fails mid-way keeps what it logged, with status "error" and a message."""
    log.trim()
    message = " ".join(f"{type(exc).__name__}: {exc}".split())
    _stop(log, Event("error", float(t), (), f"the run failed at t = {float(t):.6g} s: {message}"))


def run_continuous(
    team: Team,
    x0: np.ndarray,
    t_end: float,
    sample_dt: float,
    monitor: Monitor,
    method: str = "LSODA",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float = 0.05,
    fixed_dt: float = 1e-3,
    progress: Progress | None = None,
) -> Log:
    """Integrate the continuous closed loop from x0 on [0, t_end]."""
    log = Log()
    shape = x0.shape

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        log.rhs_evaluations += 1
        dx, _ = team.derivative(t, y.reshape(shape))
        return dx.ravel()

    faults = team.faults  # quadmanip.sim.faults.FaultModel or None
    ends = [t_end]  # the solver restarts where a fault changes the loop
    if faults is not None:
        faults.start(0.0, x0)
        max_step = faults.max_step(max_step)
        ends = [*faults.breakpoints(t_end), t_end]
    samples = sample_times(t_end, sample_dt)
    log.record(0.0, x0, team.derivative(0.0, x0)[1])
    next_sample = 1
    event = monitor.check(0.0, x0)
    if event is not None:
        _stop(log, event)
        return log

    def make_stepper(t0: float, y0: np.ndarray, t1: float) -> Stepper:
        if method == "RK4":
            return RK4Stepper(fun, y0, t1, fixed_dt, t0)
        solver = SOLVERS[method](fun, t0, y0, t1, rtol=rtol, atol=atol, max_step=max_step)
        return ScipyStepper(solver)

    segment = 0
    stepper = make_stepper(0.0, x0.ravel(), ends[0])
    try:
        while stepper.t < t_end:
            if faults is not None and stepper.t >= ends[segment] - 1e-12 * max(1.0, t_end):
                segment += 1
                faults.advance(stepper.t, stepper.y.reshape(shape))
                stepper = make_stepper(stepper.t, stepper.y.copy(), ends[segment])
            t_old = stepper.t
            message = stepper.step()
            if message is not None:
                _stop(log, Event("diverged", t_old, (), f"solver failed: {message}"))
                break
            log.steps += 1
            t_new = stepper.t
            x_new = stepper.y.reshape(shape)
            interp = stepper.dense()
            if faults is not None:
                faults.observe(t_old, t_new, interp, x_new)

            def state_at(t: float, interp=interp) -> np.ndarray:
                return np.asarray(interp(t)).reshape(shape)

            event = monitor.check(t_new, x_new)
            t_stop = t_new
            if event is not None:
                t_stop = first_bad_time(
                    interp, t_old, t_new, lambda t: monitor.check(t, state_at(t)) is not None
                )
                event = monitor.check(t_stop, state_at(t_stop)) or event
            while next_sample < len(samples) and samples[next_sample] <= t_stop + 1e-12:
                ts = float(samples[next_sample])
                xs = x_new if abs(ts - t_new) < 1e-12 else state_at(ts)
                log.record(ts, xs, team.derivative(ts, xs)[1])
                next_sample += 1
            if team.n > 1:
                log.min_step_distance = min(log.min_step_distance, monitor.min_distance(x_new))
            if event is not None:
                xe = state_at(t_stop)
                if log.time[-1] < t_stop - 1e-12:
                    log.record(t_stop, xe, team.derivative(t_stop, xe)[1])
                event.time = t_stop
                _stop(log, event)
                break
            if progress is not None:
                progress(t_new)
    except KeyboardInterrupt:
        log.trim()
        _stop(log, Event("interrupted", stepper.t, (), "interrupted by the user"))
    except Exception as exc:  # reported as the run's status, never lost
        _failed(log, stepper.t, exc)
    return log


def run_sampled(
    team: Team,
    x0: np.ndarray,
    t_end: float,
    rate: float,
    sample_dt: float,
    monitor: Monitor,
    plant_dt: float = 1e-3,
    use_desired_rate: bool = True,
    progress: Progress | None = None,
) -> Log:
    """Sampled-data control at ``rate`` Hz (zero-order hold), plant by RK4 sub-steps."""
    log = Log()
    period = 1.0 / rate
    n_periods = int(math.floor(t_end / period + 1e-9))
    sub = max(1, int(math.ceil(period / plant_dt - 1e-9)))
    h = period / sub
    log_every = max(1, int(round(sample_dt / period)))
    x = x0.copy()
    prev_euler_d: np.ndarray | None = None  # filter state z of φ_d: φ̇_d = (φ_d − z)/τ
    blend = 1.0 - math.exp(-period / team.tau)
    prev_qd: np.ndarray | None = None
    n_dof = team.n_dof
    faults = team.faults  # quadmanip.sim.faults.FaultModel or None
    if faults is not None:
        faults.start(0.0, x0)
    k = 0
    try:
        for k in range(n_periods + 1):
            t = k * period
            if faults is not None:
                faults.advance(t, x)
            q, qd = x[:, :n_dof], x[:, n_dof : 2 * n_dof]
            terms = team.robot.dynamics_terms(q, qd)
            acc = None
            if team.controller.law == "full" and prev_qd is not None:
                acc = (qd - prev_qd) / period
            if use_desired_rate and prev_euler_d is None:
                # first sample: the filter starts at rest on φ_d, so φ̇_d = 0
                first = team.control(t, x, terms, None, team.tau, acc)
                prev_euler_d = first.control.euler_desired
            memory = prev_euler_d if use_desired_rate else None
            sig = team.control(t, x, terms, memory, team.tau, acc)
            if prev_euler_d is not None:
                # the same first-order filter as the continuous runs, discretised exactly
                prev_euler_d = prev_euler_d + blend * (sig.control.euler_desired - prev_euler_d)
            prev_qd = qd.copy()
            if k % log_every == 0 or k == n_periods:
                log.record(t, x, sig)
            event = monitor.check(t, x)
            if event is not None:
                _stop(log, event)
                break
            if k == n_periods:
                break
            act = sig.actuation
            for m in range(sub):
                ts = t + m * h
                k1 = team.plant_derivative(x, act, ts)
                k2 = team.plant_derivative(x + 0.5 * h * k1, act, ts + 0.5 * h)
                k3 = team.plant_derivative(x + 0.5 * h * k2, act, ts + 0.5 * h)
                k4 = team.plant_derivative(x + h * k3, act, ts + h)
                x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                log.rhs_evaluations += 4
            log.steps += 1
            if x.shape[0] > 1:
                log.min_step_distance = min(log.min_step_distance, monitor.min_distance(x))
            if progress is not None:
                progress(t + period)
    except KeyboardInterrupt:
        log.trim()
        _stop(log, Event("interrupted", k * period, (), "interrupted by the user"))
    except Exception as exc:  # reported as the run's status, never lost
        _failed(log, k * period, exc)
    return log


def wall_clock() -> float:
    return time.perf_counter()
