"""The closed loop of n agents: build, integrate (continuous or sampled), events, log.

It takes plain typed parts (:mod:`quadmanip.sim.spec`); ``quadmanip.simulate(scenario)``
(:func:`quadmanip.scenario.build.simulate`) builds them from a Scenario.
"""

from quadmanip.sim.result import Event, Result
from quadmanip.sim.simulate import simulate_run
from quadmanip.sim.spec import FaultSettings, RunSpec, SolverSettings

__all__ = ["Event", "FaultSettings", "Result", "RunSpec", "SolverSettings", "simulate_run"]
