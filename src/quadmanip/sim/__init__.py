"""The closed loop of n agents: build, integrate (continuous or sampled), events, log."""

from quadmanip.sim.result import Event, Result
from quadmanip.sim.simulate import simulate

__all__ = ["Event", "Result", "simulate"]
