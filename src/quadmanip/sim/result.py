"""What a closed-loop run produces: logged time series per agent and the events.

Arrays have time on the first axis and agents on the second, ``(T, n, …)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Event:
    """Something that happened during a run (a collision, a flip, a divergence, …)."""

    kind: str  # "collision" | "flipped" | "diverged" | "unphysical" | "interrupted" | "error"
    time: float
    agents: tuple[int, ...] = ()
    message: str = ""


@dataclass
class Result:
    """The log of one run of :func:`quadmanip.simulate`.

    ``status`` is "completed", "collision", "flipped", "diverged", "unphysical",
    "interrupted" or "error"; a run that stopped early keeps everything logged up to the stop.
    """

    time: np.ndarray  # (T,)
    q: np.ndarray  # (T, n, n_dof)
    qd: np.ndarray  # (T, n, n_dof)
    euler_desired: np.ndarray  # (T, n, 3)  φ_d, θ_d, ψ_d
    rotor_thrusts: np.ndarray  # (T, n, 4)  after limits
    joint_torques: np.ndarray  # (T, n, p)
    joint_targets: np.ndarray  # (T, n, p)  α_d(t) as the controller used it
    saturated: np.ndarray  # (T, n, 4) bool: rotor at a limit in that sample
    status: str
    events: list[Event]
    wall_time: float
    steps: int  # control samples (sampled mode) or accepted solver steps (continuous)
    rhs_evaluations: int
    scenario: Any  # quadmanip.scenario.Scenario
    offsets: np.ndarray  # (n, 3) δ_i
    position_adjacency: np.ndarray  # (n, n) a_ij
    detection_radius: float
    safe_distance: float
    extra: dict[str, Any] = field(default_factory=dict)
    joint_saturated: np.ndarray | None = None  # (T, n, p) bool: joint at its torque limit

    @property
    def n_agents(self) -> int:
        return int(self.q.shape[1])

    @property
    def positions(self) -> np.ndarray:
        """(T, n, 3) quadrotor centre-of-mass positions."""
        return self.q[..., 0:3]

    @property
    def euler(self) -> np.ndarray:
        """(T, n, 3) roll φ, pitch θ, yaw ψ."""
        return self.q[..., 3:6]

    @property
    def joints(self) -> np.ndarray:
        """(T, n, p) joint angles α."""
        return self.q[..., 6:]

    def pair_distances(self) -> np.ndarray:
        """(T, n, n) distances between quadrotor centres."""
        p = self.positions
        return np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)
