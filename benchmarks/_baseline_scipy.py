"""The baseline: Example 1's closed loop as a researcher would write it today.

Plain numpy and ``scipy.integrate.solve_ivp``: one Python function for ẋ that loops over
the agents, asks the model for M, C, G of one agent at a time
(``AerialManipulator.dynamics_terms``), writes the simplified laws (76)-(78), the
allocation (70) and the dynamics (22) out by hand, and sums the avoidance gradient (43)
over all pairs. No Jacobian is given, so the stiff solver differences ẋ itself. The
equations are the project's (the same φ_d filter, the same corrected attitude inverse),
so its answer can be checked against the fast path's.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import scipy.integrate as si

from quadmanip.scenario.build import robot_spec
from quadmanip.sim.setup import robot_for


def _rot(phi: float, theta: float, psi: float) -> np.ndarray:
    cf, sf, ct, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    return np.array(
        [
            [ct * cp - sf * st * sp, -cf * sp, st * cp + sf * ct * sp],
            [ct * sp + sf * st * cp, cf * cp, st * sp - sf * ct * cp],
            [-cf * st, sf, cf * ct],
        ]
    )


def _qmat(phi: float, theta: float) -> np.ndarray:
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[ct, 0.0, -cf * st], [0.0, 1.0, sf], [st, 0.0, cf * ct]])


def build(scenario: Any) -> tuple[Any, np.ndarray]:
    """(ẋ function, x0) of the scenario's continuous closed loop, written plainly."""
    spec = robot_spec(scenario)
    robot = robot_for(spec)
    n = scenario.n_agents
    g = scenario.gains
    kp, kphi, lphi = np.array(g.k_p), np.array(g.k_phi), np.array(g.lambda_phi)
    k1, k2, la = np.array(g.k_alpha1), np.array(g.k_alpha2), np.array(g.lambda_alpha)
    tau = scenario.control.filter_time_constant
    big_r, r = scenario.avoidance.detection_radius, scenario.avoidance.safe_distance
    a_w, b_w = scenario.graph.weight, scenario.velocity_graph_or_default.weight
    neighbours = [((i - 1) % n, (i + 1) % n) for i in range(n)]  # the two-way ring
    offsets = np.array([a.offset for a in scenario.agents], dtype=float)
    alpha_d = np.array([a.joint_target for a in scenario.agents], dtype=float)
    mixer, mixer_pinv = robot.mixer, robot.mixer_pinv

    def laws(x: np.ndarray, rate_on: float) -> tuple[np.ndarray, np.ndarray]:
        """(ẋ, φ_d) for all agents; x is (n, 19) = [q, q̇, z_φ]."""
        q, qd, z = x[:, 0:8], x[:, 8:16], x[:, 16:19]
        dx = np.zeros_like(x)
        euler_ds = np.zeros((n, 3))
        s_alpha = qd[:, 6:8] + la * (q[:, 6:8] - alpha_d)
        for i in range(n):
            m, c, gv = robot.dynamics_terms(q[i], qd[i])
            p, v = q[i, 0:3], qd[i, 0:3]
            consensus = np.zeros(3)
            damping = np.zeros(3)
            for j in neighbours[i]:
                consensus += a_w * ((p - q[j, 0:3]) - (offsets[i] - offsets[j]))
                damping += b_w * (v - qd[j, 0:3])
            grad = np.zeros(3)
            for j in range(n):
                if j == i:
                    continue
                d = p - q[j, 0:3]
                d2 = float(d @ d)
                if r * r < d2 < big_r * big_r:
                    grad += 4 * (big_r**2 - r**2) * (d2 - big_r**2) / (d2 - r**2) ** 3 * d
            u_f = c[0:3, 3:] @ qd[i, 3:] + gv[0:3] - grad - consensus - damping - kp * v
            # desired attitude for R_b = Rz Rx Ry (errata 7), ψ_d = 0
            norm = np.linalg.norm(u_f)
            cp, sp = math.cos(q[i, 5]), math.sin(q[i, 5])
            theta_d = math.asin(min(1.0, max(-1.0, (u_f[0] * cp + u_f[1] * sp) / norm)))
            phi_d = math.atan2(u_f[0] * sp - u_f[1] * cp, u_f[2])
            euler_d = np.array([phi_d, theta_d, 0.0])
            rate_d = rate_on * (euler_d - z[i]) / tau
            ref_rate = -lphi * (q[i, 3:6] - euler_d)
            ref_acc = -lphi * (qd[i, 3:6] - rate_d)
            s_phi = qd[i, 3:6] - ref_rate
            u_tau = (
                c[3:6, 0:3] @ qd[i, 0:3]
                + c[3:6, 6:] @ qd[i, 6:]
                + gv[3:6]
                + m[3:6, 3:6] @ ref_acc
                + c[3:6, 3:6] @ ref_rate
                - kphi * s_phi
            )
            a_rate = -la * (q[i, 6:8] - alpha_d[i])
            a_acc = -la * qd[i, 6:8]
            coupling = sum(s_alpha[j] for j in set(neighbours[i]))
            u_a = (
                c[6:, 0:6] @ qd[i, 0:6]
                + gv[6:]
                + m[6:, 6:] @ a_acc
                + c[6:, 6:] @ a_rate
                - k1 * s_alpha[i]
                + k2 * coupling
            )
            rot, qm = _rot(*q[i, 3:6]), _qmat(q[i, 3], q[i, 4])
            wrench = np.concatenate([rot.T @ u_f, np.linalg.solve(qm.T, u_tau)])
            thrusts = mixer_pinv @ wrench
            applied = mixer @ thrusts
            u = np.concatenate([rot @ applied[0:3], qm.T @ applied[3:6], u_a])
            dx[i, 0:8] = qd[i]
            dx[i, 8:16] = np.linalg.solve(m, u - c @ qd[i] - gv)
            dx[i, 16:19] = (euler_d - z[i]) / tau
            euler_ds[i] = euler_d
        return dx, euler_ds

    q0 = np.array([[*a.position, *a.euler, *(a.joints or [0.0, 0.0])] for a in scenario.agents])
    x0 = np.concatenate([q0, np.zeros((n, 8)), np.zeros((n, 3))], axis=1)
    _, euler0 = laws(x0, rate_on=0.0)
    x0[:, 16:19] = euler0  # the φ_d filter at rest at t = 0

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return laws(y.reshape(n, 19), 1.0)[0].ravel()

    return fun, x0


def run(
    scenario: Any, method: str = "LSODA", rtol: float = 1e-6, atol: float = 1e-8
) -> dict[str, Any]:
    """Integrate the baseline on [0, duration]; its final state, time and evaluations."""
    fun, x0 = build(scenario)
    start = time.perf_counter()
    sol = si.solve_ivp(
        fun,
        (0.0, scenario.duration),
        x0.ravel(),
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=scenario.solver.max_step,
    )
    wall = time.perf_counter() - start
    return {
        "wall": wall,
        "final": sol.y[:, -1].reshape(x0.shape),
        "nfev": int(sol.nfev),
        "status": int(sol.status),
    }
