"""Stepping a scipy ODE solver (or fixed-step RK4) one step at a time, with dense output.

Shared by the time loops (:mod:`quadmanip.sim.fast.run`) and the numpy test oracle's
(tests/oracle/integrate.py): the solvers by name, the logging
grid, the bisection that locates an event on a step's dense output, and the steppers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.integrate import OdeSolver

__all__ = [
    "SOLVERS",
    "Progress",
    "RK4Stepper",
    "ScipyStepper",
    "Stepper",
    "first_bad_time",
    "sample_times",
]


class SolverTable(Mapping[str, "type[OdeSolver]"]):
    """SciPy's ODE solvers by name; ``scipy.integrate`` (~0.15 s) is imported on first use,
    so what only imports this module (``quadmanip check``) does not pay for it."""

    NAMES = ("LSODA", "BDF", "Radau", "RK45", "DOP853")

    def __getitem__(self, name: str) -> type[OdeSolver]:
        if name not in self.NAMES:
            raise KeyError(name)
        import scipy.integrate

        solver: type[OdeSolver] = getattr(scipy.integrate, name)
        return solver

    def __iter__(self) -> Iterator[str]:
        return iter(self.NAMES)

    def __len__(self) -> int:
        return len(self.NAMES)


SOLVERS: Mapping[str, type[OdeSolver]] = SolverTable()


Progress = Callable[[float], None]


def sample_times(t_end: float, dt: float) -> np.ndarray:
    n = int(math.floor(t_end / dt + 1e-9))
    times = np.arange(n + 1) * dt
    if t_end - times[-1] > 1e-9:
        times = np.append(times, t_end)
    return times


def first_bad_time(
    interp: Callable[[float], np.ndarray], t0: float, t1: float, bad: Callable[[float], bool]
) -> float:
    """Bisection for the earliest time in (t0, t1] where ``bad`` holds (bad(t1) is true)."""
    lo, hi = t0, t1
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if bad(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-9:
            break
    return hi


class Stepper:
    """One step at a time with a dense output over the last step."""

    t: float
    y: np.ndarray

    def step(self) -> str | None:
        raise NotImplementedError

    def dense(self) -> Callable[[float], np.ndarray]:
        raise NotImplementedError


class ScipyStepper(Stepper):
    """A scipy ``OdeSolver``; ``t`` and ``y`` are plain attributes, refreshed after each
    step (the loop reads them several times a step)."""

    def __init__(self, solver: OdeSolver) -> None:
        self.solver = solver
        self.t = float(solver.t)
        self.y = solver.y

    def step(self) -> str | None:
        solver = self.solver
        msg = solver.step()
        self.t = float(solver.t)
        self.y = solver.y
        return None if solver.status != "failed" else str(msg)

    def dense(self) -> Callable[[float], np.ndarray]:
        return self.solver.dense_output()


class RK4Stepper(Stepper):
    """Classical fixed-step RK4 with cubic Hermite dense output."""

    def __init__(
        self, fun: Callable, y0: np.ndarray, t_end: float, dt: float, t0: float = 0.0
    ) -> None:
        self.fun, self.t_end, self.dt = fun, t_end, dt
        self.t, self.y = t0, y0.copy()
        self.f = fun(t0, y0)
        self._prev: tuple[float, np.ndarray, np.ndarray] = (t0, y0, self.f)

    def step(self) -> str | None:
        h = min(self.dt, self.t_end - self.t)
        t, y, f = self.t, self.y, self.f
        k2 = self.fun(t + h / 2, y + h / 2 * f)
        k3 = self.fun(t + h / 2, y + h / 2 * k2)
        k4 = self.fun(t + h, y + h * k3)
        self._prev = (t, y, f)
        self.y = y + h / 6 * (f + 2 * k2 + 2 * k3 + k4)
        self.t = t + h
        self.f = self.fun(self.t, self.y)
        return None

    def dense(self) -> Callable[[float], np.ndarray]:
        t0, y0, f0 = self._prev
        t1, y1, f1 = self.t, self.y, self.f
        h = t1 - t0

        def interp(t: float) -> np.ndarray:
            s = (t - t0) / h
            h00 = 2 * s**3 - 3 * s**2 + 1
            h10 = s**3 - 2 * s**2 + s
            h01 = -2 * s**3 + 3 * s**2
            h11 = s**3 - s**2
            return h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1

        return interp
