"""Events that stop a run: collision, flip, divergence (checked, never trusted to the laws).

The potential's gradient is zero inside r (eq. 43), so a pair pushed inside r gets no
repulsion at all: collisions are detected here on the quadrotor centres (errata 8). A
flip is |φ| or |θ| past ``flip_angle`` (Q is singular at |φ| = π/2, eq. 3).

"unphysical" (issue 12): a continuous run whose adaptive solver needs ``time_scale_steps``
accepted steps to cover less than ``time_scale_steps × time_scale_floor`` of simulated
time. The closed loop then changes faster than 10 µs, far below any realisable control
period (flight controllers close their fastest loop at 1-8 kHz). It happens where the
position law (76) demands a force u_f near zero or pointing down: φ_d = atan2(…, u_z)
(errata 7) then jumps between ±180°, the attitude law (77) asks for thousands of N·m and
the solver creeps along a discontinuous right-hand side (docs/robustness.md, "Unphysical
demands"). :class:`StepWatch` counts the steps; :meth:`Monitor.unphysical` words the
event in what the controller demands.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from quadmanip.control.avoidance import sensed_pairs
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.layout import POSITION, TILT
from quadmanip.sim.result import Event
from quadmanip.sim.signals import Signals

DIVERGENCE_BOUND = 1e6
#: s: a closed-loop time scale below this is far below any realisable control period.
TIME_SCALE_FLOOR = 1e-5
#: accepted solver steps whose mean must stay above TIME_SCALE_FLOOR (the sustained span).
TIME_SCALE_STEPS = 500


@dataclass(frozen=True)
class Monitor:
    safe_distance: float
    n_dof: int
    flip_angle: float = np.deg2rad(85.0)
    time_scale_floor: float = field(default=TIME_SCALE_FLOOR, kw_only=True)
    time_scale_steps: int = field(default=TIME_SCALE_STEPS, kw_only=True)

    def check(self, t: float, x: np.ndarray) -> Event | None:
        """The first event that (t, x) shows, or None."""
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGENCE_BOUND:
            return Event("diverged", t, (), "state is not finite or beyond 1e6")
        tilt = np.abs(x[:, TILT])
        flipped = np.nonzero(np.any(tilt >= self.flip_angle, axis=1))[0]
        if flipped.size:
            return Event(
                "flipped",
                t,
                tuple(int(i) for i in flipped),
                f"roll or pitch beyond {np.rad2deg(self.flip_angle):.0f} deg",
            )
        if x.shape[0] > 1:
            i, j, d = sensed_pairs(x[:, POSITION], self.safe_distance)
            if i.size:
                k = int(np.argmin(d))
                return Event(
                    "collision",
                    t,
                    (int(i[k]), int(j[k])),
                    f"agents {int(i[k])} and {int(j[k])} at {d[k]:.4f} m <= r = "
                    f"{self.safe_distance:g} m",
                )
        return None

    def step_watch(self) -> StepWatch:
        """A fresh counter of accepted solver steps for :meth:`unphysical`."""
        return StepWatch(self.time_scale_floor, self.time_scale_steps)

    def unphysical(
        self, t: float, span: float, step: float, spec: AerialManipulatorSpec, signals: Signals
    ) -> Event:
        """The "unphysical" event at t: the solver's last steps covered only ``span`` s,
        the last one ``step`` s.

        Names the agent with the largest rotor thrust relative to the robot's rotor limit
        (its thrust_max; without one, its hover thrust per rotor, m g / 4 for a quadrotor)
        and the attitude torque u_τ its controller demands (the law's output before
        allocation (70)).
        """
        thrusts = np.abs(signals.actuation.rotor_thrusts)
        limit = spec.quadrotor.thrust_max
        hover = spec.total_mass * spec.gravity / max(1, thrusts.shape[1])  # per rotor
        reference = float(limit) if limit is not None and limit > 0 else hover
        what = "the rotor limit" if reference != hover else "its hover thrust"
        peak = thrusts.max(axis=1)
        agent = int(np.argmax(peak))
        torque = float(np.linalg.norm(signals.control.u[agent, 3:6]))
        steps = self.time_scale_steps
        return Event(
            "unphysical",
            t,
            (agent,),
            f"commanded rotor thrust {_short(peak[agent], 3)} N, "
            f"{_short(peak[agent] / reference, 2)}× {what} of {reference:.3g} N, and an "
            f"attitude torque of {_short(torque, 2)} N·m; the closed loop's time scale fell "
            f"below {self.time_scale_floor * 1e6:g} µs ({steps} solver steps covered "
            f"{span * 1e3:.2g} ms, the last {_short(step, 2)} s)",
        )

    @staticmethod
    def min_distance(x: np.ndarray) -> float:
        """The smallest distance between two quadrotor centres (nearest neighbours, k-d tree)."""
        if x.shape[0] < 2:
            return float("inf")
        p = x[:, POSITION]
        d, _ = cKDTree(p).query(p, k=2)
        return float(d[:, 1].min())


def _short(value: float, digits: int) -> str:
    """``value`` to ``digits`` significant digits: 420, 4.2e3 (not 4.2e+02, 4.2e+03)."""
    text = f"{value:.{digits}g}"
    if 1e-3 <= abs(value) < 1e3:
        return f"{float(text):g}"
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}e{int(exponent)}" if e else text


class StepWatch:
    """The span of the last ``steps`` accepted solver steps (the "unphysical" check)."""

    def __init__(self, floor: float, steps: int) -> None:
        self.floor, self.steps = float(floor), int(steps)
        self.ends: deque[float] = deque(maxlen=self.steps + 1)

    def accept(self, t: float) -> float | None:
        """Note a step that ended at t; the span of the last ``steps`` when it is too short."""
        self.ends.append(float(t))
        if len(self.ends) <= self.steps:
            return None
        span = self.ends[-1] - self.ends[0]
        return span if span < self.steps * self.floor else None
