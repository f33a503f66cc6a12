"""The plain typed parts one closed-loop run is built from (no Scenario, no pydantic).

:func:`quadmanip.scenario.build.run_spec` reads a validated Scenario once and produces a
:class:`RunSpec`; :func:`quadmanip.sim.simulate.simulate_run` and
:func:`quadmanip.sim.fast.build.build_fast_team` take it. The fault stages' settings are
the ``[faults]`` table as plain frozen data (:class:`~quadmanip.sim.fault_table.FaultTable`,
built once from the validated section) with the values the scenario layer resolved (the
seed, the checked actuator limits).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.control.data import Gains
from quadmanip.control.references import JointReference, SoftStart
from quadmanip.control.trajectory import TrackingSettings
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.fault_table import FaultTable

__all__ = ["FaultSettings", "FaultTable", "RunSpec", "SolverSettings"]


@dataclass(frozen=True)
class FaultSettings:
    """The run's fault stages: the table (plain data, :class:`FaultTable`), its resolved
    seed and the kernel they need."""

    config: FaultTable
    seed: int
    kernel: str  # "nominal", "faulty" or "faulty-sensed"


@dataclass(frozen=True)
class SolverSettings:
    """``[solver]``: the integrator (continuous runs) and the plant sub-step (sampled)."""

    method: str
    rtol: float
    atol: float
    max_step: float
    dt: float
    backend: str


@dataclass(frozen=True)
class RunSpec:
    """One run, as plain values: the team, its graphs and references, the loop, the log."""

    spec: AerialManipulatorSpec
    q0: np.ndarray  # (n, 6 + p)
    qd0: np.ndarray  # (n, 6 + p)
    adjacency_a: sp.csr_matrix
    adjacency_b: sp.csr_matrix
    offsets: np.ndarray  # (n, 3)
    gains: Gains
    joint_reference: JointReference
    soft_start: SoftStart
    thrust_limits: tuple[float | None, float | None]  # faults.actuators applied, checked
    torque_limit: float | None
    safety_filter: Any  # control.safety's filter, or None: avoidance off
    detection_radius: float
    safe_distance: float
    rate: float | None  # control rate (Hz); None: continuous control
    filtered_rate: bool  # control.desired_rate == "filtered"
    tau: float
    attitude_feedforward: bool
    law: str
    duration: float
    sample_dt: float
    solver: SolverSettings
    faults: FaultSettings | None = None
    #: the law's own parameters by name (``[control.law_parameters]``); defaults elsewhere
    law_parameters: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    #: formation tracking: a leader and/or a moving shape (None: the paper's consensus)
    tracking: TrackingSettings | None = None
    source: Any = None  # carried into Result.scenario as given; the simulator never reads it

    @property
    def n(self) -> int:
        return int(self.q0.shape[0])
