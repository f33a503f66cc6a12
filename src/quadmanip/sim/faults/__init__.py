"""Faults in flight (issue 6) as stages of the closed loop, on both paths.

Each kind of fault is one idea in one module, composed into the closed loop's kernels by
:mod:`quadmanip.sim.fast.faults` (and by the numpy test oracle, tests/oracle/faults.py):

* :mod:`.sensing` — seeded smooth Gaussian noise on what each agent believes of its own
  state (and so transmits), and the avoidance's sensing range: the kernel's inputs
  (the protocol :class:`~.sensing.Sensing`, kind "sensing": "ideal", "noise", "range");
* :mod:`.exchange` — message delay, drops and the history they read from: the messages
  (the protocol :class:`~.exchange.Exchange`, kind "exchange": "ideal", "delayed", "lossy");
* :mod:`.failures` — edge losses and agent failures at their times (hover, or fall: the
  actuation mask), and the monitor that stops checking a falling agent for flips;
* :mod:`.disturbance` — the protocol of external forces on the bodies (kind
  "disturbance"); :mod:`.wind`, the built-in "wind": constant wind, gusts and turbulence
  through linear drag, an external generalised force into the plant;
* actuator limits are the kernels' own limits, replaced (the scenario layer resolves and
  checks them: :func:`quadmanip.scenario.build.actuator_limits`);
* :mod:`.report` — what the faults did in a run (``result.extra["faults"]``).

The summary's ``faults`` entry is analysis: :func:`quadmanip.analysis.faults.fault_summary`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# Importing these registers the built-in parts (wind; ideal, delayed, lossy; ideal, noise,
# range), as before.
from quadmanip.sim.faults.common import counter_generator
from quadmanip.sim.faults.disturbance import AirFlow, Bodies, BodyForce, Disturbance, WindField
from quadmanip.sim.faults.exchange import Drops, Exchange, History, message_times
from quadmanip.sim.faults.sensing import Sensing, SensingNoise
from quadmanip.sim.faults.wind import Wind, body_kinematics, drag_coefficients

if TYPE_CHECKING:  # what mypy and editors see; at run time each comes from _LAZY
    from quadmanip.sim.faults.failures import FaultMonitor, Timeline
    from quadmanip.sim.faults.report import fault_report

#: Public name -> its module, imported on first access (PEP 562): :mod:`.failures` needs
#: the monitor's SciPy k-d tree, which ``quadmanip check`` (it imports :mod:`.disturbance`)
#: should not pay for.
_LAZY = {"FaultMonitor": "failures", "Timeline": "failures", "fault_report": "report"}

__all__ = [
    "AirFlow",
    "Bodies",
    "BodyForce",
    "Disturbance",
    "Drops",
    "Exchange",
    "FaultMonitor",
    "History",
    "Sensing",
    "SensingNoise",
    "Timeline",
    "Wind",
    "WindField",
    "body_kinematics",
    "counter_generator",
    "drag_coefficients",
    "fault_report",
    "message_times",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access and cache the name here."""
    module = _LAZY.get(name)
    if module is None:  # a submodule not yet imported, or a typo
        raise AttributeError(f"module 'quadmanip.sim.faults' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
