"""Formation tracking with a virtual leader: the reference stage of the messages (issue 14).

The paper's consensus term holds the shape but not the place (errata 17). With a
reference r(t) for the formation's centre (control/trajectory.py), known to the pinned
agents (g_i = 1) and relayed to the others over graph A, each agent adds to what it hears
(w_f of (45)/(76), so the law itself is unchanged):

    Δw_i = s(t)[L_A(δ(t) − δ(0))]_i + [L_B δ̇(t)]_i                    (the moving shape)
           − s(t) k_r g_i (p_i − δ_i(t) − r̂_i) − k_v g_i (ṗ_i − δ̇_i(t) − ṙ̂_i)  (pinning)
           + K_p (ṙ̂_i + δ̇_i(t)) + m (r̈̂_i + δ̈_i(t))                    (feed-forward)

m the robot's total mass (M₁₁ = m I). With u_f = … + w_f − K_p ṗ this makes the errors
e_i = p_i − δ_i − r obey m ë = −K_p ė − s(L_A + k_r G) e − (L_B + k_v G) ė (plus the
potential and the neglected couplings), which converges when L_A + k_r G has eigenvalues
with positive real part: every agent reachable from a pinned one (checked by the loader,
scenario/checks_transport.py; docs/transport.md). r̂_i is the reference as relayed:
an agent h_i hops from the nearest pinned agent hears it h_i message delays late and
extrapolates (r + ṙ d + ½ r̈ d², ṙ + r̈ d, r̈ with d = h_i τ); with ideal messages r̂ = r.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from quadmanip.control.trajectory import TrackingSettings
from quadmanip.sim.fast.pairs import flat_index
from quadmanip.sim.layout import POSITION

__all__ = ["TrackingStage"]


class TrackingStage:
    """Adds the reference terms to w for a team (one instance per FastTeam)."""

    def __init__(
        self, settings: TrackingSettings, team: Any, mass: float, k_p: np.ndarray, delay: float
    ) -> None:
        self.settings = settings
        self.team = team
        self.mass = float(mass)
        self.k_p = np.asarray(k_p, dtype=float)
        self.delay = float(delay)
        self.gain_pos = settings.gain * settings.pinned.astype(float)  # k_r g_i
        self.gain_vel = settings.velocity_gain * settings.pinned.astype(float)  # k_v g_i
        self.offsets0 = np.asarray(settings.shapes.initial, dtype=float)
        self.lag = settings.hops * self.delay  # (n,) seconds behind the leader
        self._jacobian: dict[bool, Any] = {}

    def relayed(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r̂, ṙ̂, r̈̂) (n, 3) each: the reference as each agent has it at t."""
        s = self.settings
        n = len(self.lag)
        if s.path is None:
            zero = np.zeros((n, 3))
            return zero, zero, zero
        if not self.lag.any():
            r, v, a = s.path(t)
            return np.tile(r, (n, 1)), np.tile(v, (n, 1)), np.tile(a, (n, 1))
        out_r, out_v, out_a = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for lag in np.unique(self.lag):  # a few hop counts, not a loop over agents
            rows = self.lag == lag
            r, v, a = s.path(max(t - lag, 0.0))
            d = min(lag, t)
            out_r[rows] = r + v * d + 0.5 * a * d * d
            out_v[rows] = v + a * d
            out_a[rows] = a
        return out_r, out_v, out_a

    def adjust(
        self, t: float, q: np.ndarray, qd: np.ndarray, w: np.ndarray, scale: float
    ) -> np.ndarray:
        """w with the reference terms added to its formation part (a new array)."""
        delta, delta_rate, delta_acc = self.settings.shapes(t)
        r, v, a = self.relayed(t)
        team = self.team
        out = np.array(w, dtype=float, copy=True)
        add = out[:, 0:3]
        if not self.settings.shapes.static:
            add += scale * (team.lap_a @ (delta - self.offsets0)) + team.lap_b @ delta_rate
        if self.gain_pos.any() or self.gain_vel.any():
            ramp = self.settings.pinning_scale(t)
            add -= ramp * scale * self.gain_pos[:, None] * (q[:, POSITION] - delta - r)
            add -= ramp * self.gain_vel[:, None] * (qd[:, POSITION] - delta_rate - v)
        add += self.k_p * (v + delta_rate) + self.mass * (a + delta_acc)
        return out

    def jacobian_dense(self, t: float, scale: float, ncols: int) -> tuple[np.ndarray, np.ndarray]:
        """(flat indices, values) of ∂Δw/∂x in the dense (n m) × (n width) ∂w/∂x."""
        team = self.team
        ramp = self.settings.pinning_scale(t)
        pinned = np.flatnonzero(self.settings.pinned)
        axes = np.arange(3)
        rows = (pinned[:, None] * team.m + axes).ravel()
        pos_cols = (pinned[:, None] * team.width + axes).ravel()
        vel_cols = pos_cols + team.n_dof
        index = np.concatenate(
            [flat_index(rows, pos_cols, ncols), flat_index(rows, vel_cols, ncols)]
        )
        values = np.concatenate(
            [
                np.repeat(-ramp * scale * self.gain_pos[pinned], 3),
                np.repeat(-ramp * self.gain_vel[pinned], 3),
            ]
        )
        return index, values

    def jacobian_sparse(self, t: float, scale: float) -> sp.csr_matrix:
        """∂Δw/∂x as a sparse (n m) × (n width) matrix."""
        team = self.team
        ramp = self.settings.pinning_scale(t)
        pinned = np.flatnonzero(self.settings.pinned)
        axes = np.arange(3)
        rows = np.tile((pinned[:, None] * team.m + axes).ravel(), 2)
        pos_cols = (pinned[:, None] * team.width + axes).ravel()
        cols = np.concatenate([pos_cols, pos_cols + team.n_dof])
        values = np.concatenate(
            [
                np.repeat(-ramp * scale * self.gain_pos[pinned], 3),
                np.repeat(-ramp * self.gain_vel[pinned], 3),
            ]
        )
        shape = (team.n * team.m, team.n * team.width)
        return sp.csr_matrix((values, (rows, cols)), shape=shape)
