"""Properties every Euler-Lagrange model must have, and the paper's model errata (Sec. 3).

The reference quantities here are computed independently of the model under test where
possible: body kinematics are re-implemented in numpy straight from the spec's frame
conventions and differentiated by complex step (exact to rounding, no truncation error);
Ṁ comes from CasADi's exact directional derivative of the symbolic M, not from finite
differences.
"""

from __future__ import annotations

import math
import warnings
from functools import cache

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmanip.errors import ModelError, PhysicalConsistencyWarning
from quadmanip.model import AerialManipulator, presets
from quadmanip.model.actuation import total_thrust
from quadmanip.model.rotations import axis_angle, euler_rate_matrix, rotation_body
from quadmanip.model.spec import AerialManipulatorSpec

ROBOTS = ["paper", "paper+component", "three-joint", "three-joint+component"]
PROPERTY = settings(max_examples=30, deadline=None)
STEP = 1e-30  # complex-step size: f'(x) = Im f(x + i h) / h, exact to rounding


def spec_of(name: str) -> AerialManipulatorSpec:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return {
            "paper": lambda: presets.paper_spec(),
            "paper+component": lambda: presets.paper_spec(component=True),
            "three-joint": lambda: presets.three_joint_spec(),
            "three-joint+component": lambda: presets.three_joint_spec(component=True),
            "physical": lambda: presets.physical_spec(),
        }[name]()


@cache
def robot_of(name: str) -> AerialManipulator:
    return AerialManipulator(spec_of(name))


@cache
def mass_dot_function(name: str) -> ca.Function:
    """Ṁ(q, q̇) = Σ_k ∂M/∂q_k q̇_k, by CasADi's exact forward derivative of vec(M)."""
    sym = robot_of(name)._sym
    n = sym.q.shape[0]
    mdot = ca.reshape(ca.jtimes(ca.vec(sym.mass_matrix), sym.q, sym.qd), n, n)
    return ca.Function("mass_dot", [sym.q, sym.qd], [mdot])


# ---------------------------------------------------------------- strategies


def _floats(bound: float) -> st.SearchStrategy[float]:
    return st.floats(-bound, bound, allow_nan=False, allow_infinity=False)


def configurations(n_joints: int) -> st.SearchStrategy[np.ndarray]:
    """q with |φ|, |θ| < 1.2 (away from the roll singularity at ±π/2)."""
    parts = [_floats(5.0)] * 3 + [_floats(1.2)] * 2 + [_floats(math.pi)] * (1 + n_joints)
    return st.tuples(*parts).map(np.array)


def velocities(n_dof: int, bound: float = 2.0) -> st.SearchStrategy[np.ndarray]:
    return st.tuples(*[_floats(bound)] * n_dof).map(np.array)


def states(name: str) -> st.SearchStrategy[tuple[np.ndarray, np.ndarray]]:
    spec = spec_of(name)
    return st.tuples(configurations(spec.n_joints), velocities(spec.n_dof))


robots = pytest.mark.parametrize("name", ROBOTS)


# ---------------------------------------------------------------- independent kinematics


def _rodrigues(axis: np.ndarray, angle: complex) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _rz_rx_ry(phi: complex, theta: complex, psi: complex) -> np.ndarray:
    ex, ey, ez = np.eye(3)
    return _rodrigues(ez, psi) @ _rodrigues(ex, phi) @ _rodrigues(ey, theta)


def numpy_bodies(spec: AerialManipulatorSpec, q: np.ndarray) -> list[tuple]:
    """(name, mass, inertia, R world<-body, com in world) of every body, from the spec only.

    Written from the frame conventions in ``spec.py`` (not from ``symbolic.py``), and
    complex-safe so it can be differentiated by complex step.
    """
    rot = _rz_rx_ry(q[3], q[4], q[5])
    org = q[0:3]
    quad = spec.quadrotor
    out = [("quadrotor", quad.mass, np.array(quad.inertia), rot, org)]
    for j, link in enumerate(spec.links):
        org = org + rot @ np.array(link.joint.origin)
        rot = rot @ _rodrigues(np.array(link.joint.axis), q[6 + j])
        body = link.body
        out.append(
            (link.name, body.mass, np.array(body.inertia), rot, org + rot @ np.array(body.com))
        )
    if spec.component is not None:
        comp = spec.component
        out.append(
            ("component", comp.mass, np.array(comp.inertia), rot, org + rot @ np.array(comp.com))
        )
    return out


def numpy_kinetic_energy(spec: AerialManipulatorSpec, q: np.ndarray, qd: np.ndarray) -> float:
    """Σ ½ m |v_com|² + ½ ω_bᵀ I ω_b, with v and Ṙ by complex step along q̇."""
    moved = numpy_bodies(spec, q + 1j * STEP * qd)
    total = 0.0
    for _, mass, inertia, rot, com in moved:
        v = com.imag / STEP
        rdot = rot.imag / STEP
        w = rot.real.T @ rdot  # = S(ω_b) in the body's own frame
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        total += 0.5 * mass * v @ v + 0.5 * omega @ inertia @ omega
    return float(total)


def numpy_potential_gradient(spec: AerialManipulatorSpec, q: np.ndarray) -> np.ndarray:
    """∂U/∂q with U = Σ m g z_com, by complex step in each coordinate."""
    grad = np.zeros(spec.n_dof)
    for i in range(spec.n_dof):
        qc = q.astype(complex)
        qc[i] += 1j * STEP
        u = sum(m * spec.gravity * com[2] for _, m, _, _, com in numpy_bodies(spec, qc))
        grad[i] = u.imag / STEP
    return grad


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


# ---------------------------------------------------------------- M, C, G


@robots
def test_mass_matrix_symmetric_positive_definite(name: str) -> None:
    robot = robot_of(name)

    @PROPERTY
    @given(configurations(robot.n_joints))
    def check(q: np.ndarray) -> None:
        m = robot.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(m)[0] > 0.0
        np.linalg.cholesky(m)

    check()


@robots
def test_mdot_minus_2c_is_skew_symmetric(name: str) -> None:
    robot, mdot = robot_of(name), mass_dot_function(name)

    @PROPERTY
    @given(states(name))
    def check(state: tuple[np.ndarray, np.ndarray]) -> None:
        q, qd = state
        n = mdot(q, qd).full() - 2.0 * robot.coriolis_matrix(q, qd)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-9)

    check()


@robots
def test_coriolis_vector_is_mdot_qd_minus_dk_dq(name: str) -> None:
    """C q̇ = Ṁ q̇ − ∂K/∂q (the Lagrange equations), with ∂K/∂q by CasADi from K."""
    robot, mdot = robot_of(name), mass_dot_function(name)
    sym = robot._sym
    dk_dq = ca.Function("dk_dq", [sym.q, sym.qd], [ca.gradient(sym.kinetic, sym.q)])

    @PROPERTY
    @given(states(name))
    def check(state: tuple[np.ndarray, np.ndarray]) -> None:
        q, qd = state
        expected = mdot(q, qd).full() @ qd - dk_dq(q, qd).full().ravel()
        np.testing.assert_allclose(robot.coriolis_matrix(q, qd) @ qd, expected, atol=1e-10)

    check()


@robots
def test_gravity_is_gradient_of_potential(name: str) -> None:
    robot, spec = robot_of(name), spec_of(name)
    sym = robot._sym
    casadi_grad = ca.Function("du_dq", [sym.q], [ca.gradient(sym.potential, sym.q)])

    @PROPERTY
    @given(configurations(robot.n_joints))
    def check(q: np.ndarray) -> None:
        g = robot.gravity_vector(q)
        # exact: complex step of an independent numpy potential, and CasADi's gradient
        np.testing.assert_allclose(g, numpy_potential_gradient(spec, q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(g, casadi_grad(q).full().ravel(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(g[0:3], [0.0, 0.0, spec.total_mass * spec.gravity], atol=1e-12)
        # an additional, independent check: central differences of potential_energy
        h = 1e-6
        eye = np.eye(robot.n_dof)
        fd = [
            (robot.potential_energy(q + h * e) - robot.potential_energy(q - h * e)) / (2 * h)
            for e in eye
        ]
        np.testing.assert_allclose(g, fd, rtol=0, atol=1e-6)

    check()


@robots
def test_kinetic_energy_matches_independent_body_sum(name: str) -> None:
    robot, spec = robot_of(name), spec_of(name)

    @PROPERTY
    @given(states(name))
    def check(state: tuple[np.ndarray, np.ndarray]) -> None:
        q, qd = state
        # the independent kinematics place every body where body_poses does
        poses = robot.body_poses(q)
        for body_name, _, _, rot, com in numpy_bodies(spec, q):
            np.testing.assert_allclose(poses[body_name]["com"], com, atol=1e-12)
            np.testing.assert_allclose(poses[body_name]["rotation"], rot, atol=1e-12)
        expected = numpy_kinetic_energy(spec, q, qd)
        quadratic = 0.5 * qd @ robot.mass_matrix(q) @ qd
        scale = max(1.0, expected)
        assert abs(quadratic - expected) <= 1e-12 * scale
        assert abs(robot.kinetic_energy(q, qd) - expected) <= 1e-12 * scale

    check()


def _rk4_free_flight(robot: AerialManipulator, q: np.ndarray, qd: np.ndarray) -> dict:
    """Integrate u = 0 for 2 s at dt = 1 ms (hand-written RK4), tracking energy."""
    dt, steps = 1e-3, 2000
    u = np.zeros_like(q)

    def f(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return qd, robot.forward_dynamics(q, qd, u)

    def energy(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return robot.kinetic_energy(q, qd) + robot.potential_energy(q)

    e0, k0 = energy(q, qd), robot.kinetic_energy(q, qd)
    drift = np.zeros_like(e0)
    max_tilt = 0.0
    for step in range(1, steps + 1):
        a1, b1 = f(q, qd)
        a2, b2 = f(q + 0.5 * dt * a1, qd + 0.5 * dt * b1)
        a3, b3 = f(q + 0.5 * dt * a2, qd + 0.5 * dt * b2)
        a4, b4 = f(q + dt * a3, qd + dt * b3)
        q = q + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        qd = qd + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        max_tilt = max(max_tilt, float(np.abs(q[:, 3:5]).max()))
        if step % 100 == 0:
            drift = np.maximum(drift, np.abs(energy(q, qd) - e0))
    return {"drift": drift, "k0": k0, "max_tilt": max_tilt, "qd": qd}


@robots
def test_free_flight_conserves_energy(name: str) -> None:
    """Free fall with moving arm, u = 0: |E(t) − E(0)| ≤ 1e-9·K(0) over 2 s.

    Normalised by the initial kinetic energy, not by E, whose size depends on the
    arbitrary zero of U (and the fall adds about 300 J that is easy to get right).
    """
    robot = robot_of(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    n = 3
    q = np.zeros((n, robot.n_dof))
    q[:, 0:3] = rng.uniform(-1.0, 1.0, (n, 3))
    q[:, 3:5] = rng.uniform(-0.3, 0.3, (n, 2))
    q[:, 5] = rng.uniform(-math.pi, math.pi, n)
    q[:, 6:] = rng.uniform(-1.5, 1.5, (n, robot.n_joints))
    qd = rng.uniform(-0.5, 0.5, q.shape)
    out = _rk4_free_flight(robot, q, qd)
    assert out["max_tilt"] < 1.4  # stayed clear of the roll singularity
    np.testing.assert_allclose(out["qd"][:, 2], qd[:, 2] - 9.81 * 2.0, atol=1.0)  # it fell
    assert np.all(out["drift"] <= 1e-9 * out["k0"]), out["drift"] / out["k0"]


# ---------------------------------------------------------------- paper errata


@robots
def test_position_columns_of_coriolis_are_exactly_zero(name: str) -> None:
    """Errata 14: C11 = C21 = C31 = 0 (M does not depend on p, and M's p-rows are
    m ∂c/∂q for the total centre of mass c, so ∂_k m_ij = ∂_i m_jk for j in p).

    Exact in the algebra. In floating point C11 is exactly 0 (M11 is the constant m I);
    C21 and C31 come out as a difference of two AD paths that cancel only to rounding,
    so they are checked to a few ulps of the velocity scale.
    """
    robot, spec = robot_of(name), spec_of(name)
    sym = robot._sym
    assert not ca.depends_on(sym.mass_matrix, sym.q[0:3])

    @PROPERTY
    @given(states(name))
    def check(state: tuple[np.ndarray, np.ndarray]) -> None:
        q, qd = state
        m, c, _ = robot.dynamics_terms(q, qd)
        assert np.all(c[0:3, 0:3] == 0.0)
        np.testing.assert_allclose(c[:, 0:3], 0.0, atol=1e-14 * (1.0 + np.abs(qd).max()))
        assert np.all(m[0:3, 0:3] == spec.total_mass * np.eye(3))

    check()


@PROPERTY
@given(
    st.tuples(_floats(1.2), _floats(1.2), _floats(math.pi)).map(np.array),
    velocities(3),
)
def test_euler_rate_matrix_gives_body_angular_velocity(
    euler: np.ndarray, rates: np.ndarray
) -> None:
    """Errata 1-2: R_b = Rz(ψ)Rx(φ)Ry(θ) and R_bᵀ Ṙ_b = S(Q φ̇) (body frame), det Q = cos φ."""
    phi, theta, psi = euler
    ex, ey, ez = np.eye(3)
    rz, rx, ry = axis_angle(ez, psi), axis_angle(ex, phi), axis_angle(ey, theta)
    rot = rotation_body(euler)
    np.testing.assert_allclose(rot, rz @ rx @ ry, atol=1e-15)
    # product rule, exact: d/dt R(a) = R(a) S(axis) ȧ for each elementary rotation
    rdot = (
        rz @ skew(ez) @ rx @ ry * rates[2]
        + rz @ rx @ skew(ex) @ ry * rates[0]
        + rz @ rx @ ry @ skew(ey) * rates[1]
    )
    qm = euler_rate_matrix(euler)
    np.testing.assert_allclose(rot.T @ rdot, skew(qm @ rates), atol=1e-13)
    assert math.isclose(np.linalg.det(qm), math.cos(phi), abs_tol=1e-14)


def test_euler_rate_matrix_is_not_the_world_frame_map() -> None:
    """Errata 2: the world-frame reading Ṙ_b R_bᵀ = S(Q φ̇) fails."""
    euler, rates = np.array([0.4, -0.3, 0.2]), np.array([0.5, 0.7, -0.2])
    ex, ey, ez = np.eye(3)
    rz, rx, ry = axis_angle(ez, euler[2]), axis_angle(ex, euler[0]), axis_angle(ey, euler[1])
    rdot = (
        rz @ skew(ez) @ rx @ ry * rates[2]
        + rz @ rx @ skew(ex) @ ry * rates[0]
        + rz @ rx @ ry @ skew(ey) * rates[1]
    )
    rot, qm = rotation_body(euler), euler_rate_matrix(euler)
    assert np.abs(rdot @ rot.T - skew(qm @ rates)).max() > 0.05


def test_paper_m22_is_wrong_and_ours_is_qt_iq_q() -> None:
    """Errata 3: eq. (26)'s Qᵀ R_b I_q R_bᵀ Q is not the quadrotor's M22; Qᵀ I_q Q is."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        bare = AerialManipulatorSpec(
            quadrotor=presets.paper_quadrotor(), links=(), physical_inertia="warn", name="bare"
        )
    robot = AerialManipulator(bare)
    inertia = np.diag([1.0, 1.0, 2.48])
    for psi in (0.0, 1.0):
        euler = np.array([0.05, 0.03, psi])
        rot, qm = rotation_body(euler), euler_rate_matrix(euler)
        ours = robot.mass_matrix(np.concatenate([np.zeros(3), euler]))[3:6, 3:6]
        np.testing.assert_allclose(ours, qm.T @ inertia @ qm, atol=1e-14)
        paper = qm.T @ rot @ inertia @ rot.T @ qm
        assert np.abs(paper - ours).max() > 0.05
        # the paper's form is right only with the world-frame map R_b Q in place of Q
        world = rot @ qm
        np.testing.assert_allclose(world.T @ rot @ inertia @ rot.T @ world, ours, atol=1e-14)


def test_paper_arm_geometry() -> None:
    """Errata 5: J_O1 is 3×2 (link 1 turns about z_b), link 2's direction is
    u = [cos α1 sin α2, sin α1 sin α2, −cos α2] about [sin α1, −cos α1, 0], radius 0.03."""
    robot, spec = robot_of("paper+component"), spec_of("paper+component")
    a1, a2 = 0.7, -1.1
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, a1, a2])
    poses = robot.body_poses(q)
    u = np.array([math.cos(a1) * math.sin(a2), math.sin(a1) * math.sin(a2), -math.cos(a2)])
    link2 = poses["link2"]
    np.testing.assert_allclose(link2["com"] - link2["origin"], 0.25 * u, atol=1e-14)
    np.testing.assert_allclose(link2["origin"], [0.0, 0.0, -0.3], atol=1e-14)
    axis_world = poses["link1"]["rotation"] @ np.array(spec.links[1].joint.axis)
    np.testing.assert_allclose(axis_world, [math.sin(a1), -math.cos(a1), 0.0], atol=1e-14)
    # J_O1: link 1's body-frame angular velocity relative to Σ_b, per unit α̇ (3×2)
    rb = poses["quadrotor"]["rotation"]
    j_o1 = np.zeros((3, 2))
    for k in range(2):
        qd = np.zeros(8)
        qd[6 + k] = 1.0
        moved = numpy_bodies(spec, q + 1j * STEP * qd)
        rot = moved[1][3]
        w = rb.T @ (rot.imag / STEP) @ rot.real.T @ rb  # relative, in Σ_b
        j_o1[:, k] = [w[2, 1], w[0, 2], w[1, 0]]
    np.testing.assert_allclose(j_o1, [[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], atol=1e-14)
    # link 2's radius is lost in the text: we take link 1's 0.03 m
    np.testing.assert_allclose(np.diag(spec.links[1].body.inertia)[2], 0.3 * 0.03**2 / 2)


def test_paper_component_lies_horizontal_at_link2_end() -> None:
    """Errata 5: the plate is centred at link 2's end and horizontal at α2 = π/2."""
    robot = robot_of("paper+component")
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, math.pi / 2])
    poses = robot.body_poses(q)
    link2, plate = poses["link2"], poses["component"]
    np.testing.assert_allclose(plate["com"], link2["origin"] + 2 * (link2["com"] - link2["origin"]))
    normal = plate["rotation"][:, 0]  # the plate's normal is its frame's x axis
    np.testing.assert_allclose(np.abs(normal), [0.0, 0.0, 1.0], atol=1e-14)
    side = 1.0 / math.sqrt(2.0)  # 1 m diagonal
    np.testing.assert_allclose(
        np.diag(spec_of("paper+component").component.inertia)[0], 0.5 * side**2 / 6
    )


def test_paper_inertia_warns_and_strict_raises() -> None:
    """Errata 4: Table 1's diag(1, 1, 2.48) breaks the triangle inequality."""
    with pytest.warns(PhysicalConsistencyWarning, match="triangle"):
        AerialManipulator.paper()
    with pytest.raises(ModelError, match="triangle"):
        AerialManipulator.paper(strict=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysicalConsistencyWarning)
        spec_of("physical")
        presets.three_joint_spec(component=True)


def test_drag_factor_is_our_choice() -> None:
    """Errata 6: the paper never gives c; ours is 0.05 (the yaw row of Ω)."""
    robot = robot_of("paper")
    assert robot.spec.quadrotor.drag_factor == 0.05
    np.testing.assert_array_equal(robot.mixer[5], [0.05, -0.05, 0.05, -0.05])


def test_hover_thrusts_of_paper_robot() -> None:
    np.testing.assert_allclose(robot_of("paper").hover_thrusts(), [1.6 * 9.81 / 4] * 4, rtol=1e-13)


# ---------------------------------------------------------------- actuation


@robots
def test_allocate_inverts_generalized_force(name: str) -> None:
    """Round trip F, τ → u → F, τ, and the total thrust is u_f · R_b e3 (errata 10)."""
    robot = robot_of(name)
    p = robot.n_joints

    @PROPERTY
    @given(
        configurations(p),
        st.tuples(*[_floats(20.0)] * 4).map(np.array),
        st.tuples(*[_floats(2.0)] * p).map(np.array),
        velocities(robot.n_dof, 20.0),
    )
    def check(q: np.ndarray, thrusts: np.ndarray, torques: np.ndarray, u: np.ndarray) -> None:
        f_back, t_back = robot.allocate(q, robot.generalized_force(q, thrusts, torques))
        np.testing.assert_allclose(f_back, thrusts, atol=1e-10)
        np.testing.assert_allclose(t_back, torques, atol=1e-12)
        forces, _ = robot.allocate(q, u)
        b3 = _rz_rx_ry(q[3], q[4], q[5])[:, 2]
        assert math.isclose(forces.sum(), u[0:3] @ b3, abs_tol=1e-10)
        assert math.isclose(forces.sum(), float(total_thrust(q[3:6], u[0:3])), abs_tol=1e-10)

    check()


# ---------------------------------------------------------------- batches


@robots
def test_batch_equals_per_agent(name: str) -> None:
    robot = robot_of(name)
    rng = np.random.default_rng(7)
    n, ndof = 5, robot.n_dof
    q = rng.uniform(-1.0, 1.0, (n, ndof))
    qd = rng.uniform(-1.0, 1.0, (n, ndof))
    u = rng.uniform(-5.0, 5.0, (n, ndof))
    thrusts = rng.uniform(0.0, 8.0, (n, 4))
    torques = rng.uniform(-1.0, 1.0, (n, robot.n_joints))

    def same(batch: np.ndarray, single: list[np.ndarray]) -> None:
        np.testing.assert_allclose(batch, np.stack(single), rtol=1e-14, atol=1e-14)

    rows = range(n)
    same(robot.mass_matrix(q), [robot.mass_matrix(q[i]) for i in rows])
    same(robot.coriolis_matrix(q, qd), [robot.coriolis_matrix(q[i], qd[i]) for i in rows])
    same(robot.gravity_vector(q), [robot.gravity_vector(q[i]) for i in rows])
    for k, batch in enumerate(robot.dynamics_terms(q, qd)):
        same(batch, [robot.dynamics_terms(q[i], qd[i])[k] for i in rows])
    same(
        robot.forward_dynamics(q, qd, u), [robot.forward_dynamics(q[i], qd[i], u[i]) for i in rows]
    )
    same(robot.kinetic_energy(q, qd), [robot.kinetic_energy(q[i], qd[i]) for i in rows])
    same(robot.potential_energy(q), [robot.potential_energy(q[i]) for i in rows])
    same(
        robot.generalized_force(q, thrusts, torques),
        [robot.generalized_force(q[i], thrusts[i], torques[i]) for i in rows],
    )
    for k, batch in enumerate(robot.allocate(q, u)):
        same(batch, [robot.allocate(q[i], u[i])[k] for i in rows])
    poses = robot.body_poses(q)
    for i in rows:
        single = robot.body_poses(q[i])
        for body, fields in single.items():
            for key, value in fields.items():
                np.testing.assert_allclose(poses[body][key][i], value, rtol=1e-14, atol=1e-14)
    # the compiled (M, C, G) agree with the separately built M, C and G functions
    m, c, g = robot.dynamics_terms(q, qd)
    np.testing.assert_allclose(m, robot.mass_matrix(q), atol=1e-13)
    np.testing.assert_allclose(c, robot.coriolis_matrix(q, qd), atol=1e-13)
    np.testing.assert_allclose(g, robot.gravity_vector(q), atol=1e-13)
