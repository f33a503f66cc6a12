"""Faults in flight (issue 6) as stages of the closed loop, on both paths.

Each kind of fault is one idea in one module, shared by the reference (numpy) path and
the compiled fast path (:mod:`quadmanip.sim.fast.faults`):

* :mod:`.sensing` — seeded smooth Gaussian noise on what each agent believes of its own
  state (and so transmits), and the avoidance's sensing range: the kernel's inputs;
* :mod:`.exchange` — message delay, drops and the history they read from: the messages;
* :mod:`.failures` — edge losses and agent failures at their times (hover, or fall: the
  actuation mask), and the monitor that stops checking a falling agent for flips;
* :mod:`.wind` — constant wind, gusts and turbulence through linear drag: an external
  generalised force into the plant;
* actuator limits are the kernels' own limits, replaced (:func:`.failures.actuator_limits`);
* :mod:`.reference` — the reference path's controller under faults and its hooks;
* :mod:`.report` — what the faults did in a run (``result.extra["faults"]``).

The summary's ``faults`` entry is analysis: :func:`quadmanip.analysis.faults.fault_summary`
(still importable from here).
"""

from __future__ import annotations

from typing import Any

from quadmanip.sim.faults.common import counter_generator
from quadmanip.sim.faults.exchange import Drops, History, message_times
from quadmanip.sim.faults.failures import FaultMonitor, Timeline
from quadmanip.sim.faults.reference import FaultModel, FaultyController, attach_faults
from quadmanip.sim.faults.report import fault_report
from quadmanip.sim.faults.sensing import SensingNoise
from quadmanip.sim.faults.wind import Wind, body_kinematics, drag_coefficients

__all__ = [
    "Drops",
    "FaultModel",
    "FaultMonitor",
    "FaultyController",
    "History",
    "SensingNoise",
    "Timeline",
    "Wind",
    "attach_faults",
    "body_kinematics",
    "counter_generator",
    "drag_coefficients",
    "fault_report",
    "fault_summary",
    "message_times",
]


def __getattr__(name: str) -> Any:
    # The summary moved to analysis (which sits below sim); imported on first use only,
    # so that sim never imports analysis at import time.
    if name in ("fault_summary", "_surviving_formation"):
        from quadmanip.analysis import faults

        return getattr(faults, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
