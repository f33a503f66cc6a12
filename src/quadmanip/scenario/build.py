"""From a Scenario to the public loop's parts: the team's controller, the plant, the start.

:func:`controller_for` builds the :class:`~quadmanip.sim.controller.TeamController` that
``simulate()`` runs for a sampled scenario (its robot, graphs, gains, references, limits
and control law), :func:`plant_for` the built-in compiled plant with the scenario's
sub-step, and :func:`initial_state_for` the agents' start as a
:class:`~quadmanip.sim.interface.TeamState`. The simulator's parts take plain values;
reading the Scenario is this module's job.
"""

from __future__ import annotations

import math

from quadmanip.backends import fast_path_obstacle, resolve_backend
from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario.schema import Scenario
from quadmanip.sim.controller import CompiledPlant, TeamController
from quadmanip.sim.interface import TeamState
from quadmanip.sim.setup import initial_conditions, robot_spec

__all__ = ["controller_for", "initial_state_for", "plant_for"]


def _sampled(scenario: Scenario, rate: float | None) -> Scenario:
    """The scenario with its control sampled at ``rate`` Hz (default: its own rate)."""
    if rate is None:
        if scenario.control.rate is None:
            raise QuadmanipInputError(
                "controller_for: the scenario's control is continuous (control.rate unset); "
                "give rate=HZ or set control.rate"
            )
        return scenario
    if isinstance(rate, bool) or not (
        isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0.0
    ):
        raise QuadmanipInputError(f"controller_for: rate must be a number > 0 (Hz), got {rate!r}")
    control = scenario.control.model_copy(update={"rate": float(rate)})
    return scenario.model_copy(update={"control": control})


def controller_for(scenario: Scenario, rate: float | None = None) -> TeamController:
    """The team's sampled controller for ``scenario``, at ``rate`` Hz (default its
    ``control.rate``): the same kernels, graphs and memory as ``simulate()``'s sampled run.

    Refused (:class:`~quadmanip.errors.QuadmanipInputError`): a continuous scenario without
    ``rate``, a scenario with faults (they are stages of ``simulate()``'s loop), a law
    the closed loop cannot run, or ``solver.backend = "compiled"`` without a C compiler.
    Warns as ``simulate()`` does (``SampledRateWarning``) when the rate is too slow for
    the gains.
    """
    from quadmanip.sim.fast.build import build_fast_team, check_control_rate_fast
    from quadmanip.sim.fast.native import NativeUnavailable

    scenario = _sampled(scenario, rate)
    if scenario.faults.any_active:
        raise QuadmanipInputError(
            "controller_for: the scenario has faults, which are stages of simulate()'s "
            "loop; the public controller is the fault-free one (turn [faults] off)"
        )
    reason = fast_path_obstacle(scenario.control.law, scenario.solver.backend)
    if reason is not None:
        raise QuadmanipInputError(f"controller_for: {reason}")
    from quadmanip.sim.fast.vm import use_vm

    try:
        with use_vm(resolve_backend(scenario.solver.backend) == "casadi-vm"):
            team = build_fast_team(scenario)[0]
    except NativeUnavailable as exc:
        raise QuadmanipInputError(f"controller_for: {exc}") from None
    assert scenario.control.rate is not None
    check_control_rate_fast(team, scenario.control.rate)
    return TeamController(team, filtered_rate=scenario.control.desired_rate == "filtered")


def plant_for(scenario: Scenario) -> CompiledPlant:
    """The built-in compiled plant of ``scenario``'s robot, RK4 sub-steps of at most
    ``solver.dt`` (as ``simulate()``'s sampled loop)."""
    from quadmanip.sim.fast.native import NativeUnavailable

    try:
        return CompiledPlant(robot_spec(scenario), scenario.solver.dt, law=scenario.control.law)
    except NativeUnavailable as exc:
        raise QuadmanipInputError(f"plant_for: {exc}") from None


def initial_state_for(scenario: Scenario) -> TeamState:
    """The agents' initial q and q̇ (from ``[[agents]]``), (n, 6 + p) each."""
    q0, qd0 = initial_conditions(scenario, robot_spec(scenario).n_joints)
    return TeamState(q0, qd0)
