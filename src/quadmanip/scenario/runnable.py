"""What a run would refuse, decided from the scenario once, for ``check`` and ``run`` alike.

The run asks the same questions (:func:`quadmanip.scenario.build.simulate`, and
:func:`quadmanip.scenario.build.run_spec` for the actuator limits), so a scenario that
passes ``quadmanip check`` is never refused by ``quadmanip run`` for its own content, and
each condition is written once.
What the fast path supports is :mod:`quadmanip.backends`'s to say, below both the
scenario and the simulator.
"""

from __future__ import annotations

from typing import Any

from quadmanip import backends
from quadmanip.scenario.messages import ScenarioError


def fast_path_obstacle(scenario: Any) -> str | None:
    """Why the closed loop cannot run ``scenario`` on its ``solver.backend`` (None: it
    can): :func:`quadmanip.backends.fast_path_obstacle` for the scenario's control law and
    backend, the rule the simulator applies."""
    return backends.fast_path_obstacle(scenario.control.law, scenario.solver.backend)


def check_backend(scenario: Any) -> None:
    """A ``solver.backend`` that cannot run the scenario, refused: "reference" (the numpy
    path is a test oracle now), "compiled" without a C compiler, an unregistered law."""
    reason = fast_path_obstacle(scenario)
    if reason is not None:
        backend = scenario.solver.backend
        if not reason.startswith(f"'{backend}'"):
            reason = f"'{backend}' cannot run this scenario: {reason}"
        raise ScenarioError("solver.backend", reason)


def fault_thrust_limits(
    actuators: Any, low: float | None, high: float | None
) -> tuple[float | None, float | None]:
    """The per-rotor thrust limits under ``faults.actuators`` over the robot's (low, high).

    Raises :class:`ScenarioError` when the result has thrust_min above thrust_max.
    """
    lo = actuators.thrust_min if actuators.thrust_min is not None else low
    hi = actuators.thrust_max if actuators.thrust_max is not None else high
    if lo is not None and hi is not None and lo > hi:
        field = "thrust_min" if actuators.thrust_min is not None else "thrust_max"
        whose_lo = "faults.actuators" if actuators.thrust_min is not None else "the robot's"
        whose_hi = "faults.actuators" if actuators.thrust_max is not None else "the robot's"
        raise ScenarioError(
            f"faults.actuators.{field}",
            f"thrust_min = {lo:g} N ({whose_lo}) is above thrust_max = {hi:g} N ({whose_hi}); "
            "give thrust_min <= thrust_max",
        )
    return lo, hi


def check_runnable(scenario: Any, spec: Any) -> None:
    """Everything ``run`` would refuse about the scenario itself, refused now."""
    check_backend(scenario)
    act = scenario.faults.actuators
    if act.active:
        fault_thrust_limits(act, spec.quadrotor.thrust_min, spec.quadrotor.thrust_max)
