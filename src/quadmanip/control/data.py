"""Plain data every control path shares: the paper's gains and what a controller asks for.

Both the compiled laws (:mod:`quadmanip.control.laws`, inside the fast path's kernels) and
the numpy test oracle (tests/oracle/scheme.py) use these, so
neither imports the other for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControlOutput", "Gains"]


@dataclass(frozen=True)
class Gains:
    """Diagonal gains: K_p, K_φ, Λ_φ (3 each) and K¹_α, K²_α, Λ_α (p each)."""

    k_p: np.ndarray
    k_phi: np.ndarray
    lambda_phi: np.ndarray
    k_alpha1: np.ndarray
    k_alpha2: np.ndarray
    lambda_alpha: np.ndarray


@dataclass
class ControlOutput:
    """What the controller asks for at one instant, for every agent."""

    u: np.ndarray  # (n, n_dof) desired generalised force [u_f; u_τ; u_α]
    euler_desired: np.ndarray  # (n, 3)
    joint_targets: np.ndarray  # (n, p)
