"""The same multibody as an :class:`AerialManipulatorSpec`, built in Pinocchio and MuJoCo.

Shared by ``tests/crosscheck`` and ``benchmarks/dynamics.py`` (which puts this folder on
``sys.path``). The engine builders use none of the project's kinematics: they get only
the spec's numbers (masses, centres of mass, inertias, joint axes, origins and fixed
rotations, rotor positions, axes, spins and drag factors), and the coordinate maps below
are written out here afresh. ``hextilt`` is the shipped Hextilt URDF (joint origins with
``rpy``) on tilted hexarotor rotors, so joint rotations and an N-rotor layout are covered.

Coordinates
-----------
Ours: q = [p, φ, θ, ψ, α], q̇ = [ṗ, φ̇, α̇] with R_b = Rz(ψ)Rx(φ)Ry(θ), ω_b = Q φ̇.

* Pinocchio free flyer: q = [p, quaternion (x, y, z, w), α], v = [R_bᵀ ṗ, ω_b, α̇]
  (Featherstone's body velocity of the root frame).
* MuJoCo free joint: qpos = [p, quaternion (w, x, y, z), α], qvel = [ṗ (world), ω_b, α̇].

So v = T(q) q̇ with T = blockdiag(R_bᵀ or I, Q, I), and since K and the virtual work are
the same in both coordinates,

    M_ours = Tᵀ M_eng T,    C_ours q̇ + G_ours = Tᵀ (bias_eng + M_eng Ṫ q̇),    G_ours = Tᵀ g_eng,

with Ṫ q̇ = [d/dt(R_bᵀ) ṗ = −ω_b × R_bᵀ ṗ (Pinocchio only), Q̇ φ̇, 0].
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from functools import cache

import numpy as np

from quadmanip.errors import PhysicalConsistencyWarning
from quadmanip.model import AerialManipulator, presets
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.urdf import PAPER_URDF, spec_from_urdf

#: The Hextilt hexarotor with a 5-DOF arm (example-robot-data), shipped beside the paper's.
HEXTILT_URDF = PAPER_URDF.parent / "hextilt_flying_arm_5.urdf"

SPECS = {
    "paper": lambda: presets.paper_spec(),
    "paper+component": lambda: presets.paper_spec(component=True),
    "three-joint": lambda: presets.three_joint_spec(),
    "three-joint+component": lambda: presets.three_joint_spec(component=True),
    "physical": lambda: presets.physical_spec(),
    "hextilt": lambda: spec_from_urdf(HEXTILT_URDF, rotors="hex-tilted", arm_length=0.25),
}


@cache
def robot_and_spec(name: str) -> tuple[AerialManipulator, AerialManipulatorSpec]:
    """Our model of a preset (built once per process) and its spec."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        spec = SPECS[name]()
    return AerialManipulator(spec), spec


def random_states(n_dof: int, count: int, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(q, q̇) with |φ|, |θ| < 1.2, any yaw and joint angle, |q̇_i| ≤ 2."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield random_state(rng, n_dof)


def random_state(rng: np.random.Generator, n_dof: int) -> tuple[np.ndarray, np.ndarray]:
    bound = np.r_[[5.0] * 3, 1.2, 1.2, [np.pi] * (n_dof - 5)]
    return rng.uniform(-bound, bound), rng.uniform(-2.0, 2.0, n_dof)


# ---------------------------------------------------------------- coordinate maps


def _rot(euler: np.ndarray) -> np.ndarray:
    """R_b = Rz(ψ)·Rx(φ)·Ry(θ), written out here so the engines' side stays independent."""
    f, t, s = euler
    rx = np.array([[1, 0, 0], [0, np.cos(f), -np.sin(f)], [0, np.sin(f), np.cos(f)]])
    ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    rz = np.array([[np.cos(s), -np.sin(s), 0], [np.sin(s), np.cos(s), 0], [0, 0, 1]])
    return rz @ rx @ ry


def _q_matrix(euler: np.ndarray) -> np.ndarray:
    f, t = euler[0], euler[1]
    return np.array(
        [
            [np.cos(t), 0.0, -np.cos(f) * np.sin(t)],
            [0.0, 1.0, np.sin(f)],
            [np.sin(t), 0.0, np.cos(f) * np.cos(t)],
        ]
    )


def _q_matrix_dot(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Q̇ = ∂Q/∂φ φ̇ + ∂Q/∂θ θ̇ (Q does not depend on ψ)."""
    f, t = euler[0], euler[1]
    fd, td = rates[0], rates[1]
    return np.array(
        [
            [-np.sin(t) * td, 0.0, np.sin(f) * np.sin(t) * fd - np.cos(f) * np.cos(t) * td],
            [0.0, 0.0, np.cos(f) * fd],
            [np.cos(t) * td, 0.0, -np.sin(f) * np.cos(t) * fd - np.cos(f) * np.sin(t) * td],
        ]
    )


def velocity_map(q: np.ndarray, qd: np.ndarray, linear_body: bool) -> tuple[np.ndarray, ...]:
    """(T, Ṫ q̇): v_eng = T q̇; ``linear_body`` is True for Pinocchio, False for MuJoCo."""
    n = q.shape[0]
    rot = _rot(q[3:6])
    qm = _q_matrix(q[3:6])
    t = np.eye(n)
    t[0:3, 0:3] = rot.T if linear_body else np.eye(3)
    t[3:6, 3:6] = qm
    tdot_qd = np.zeros(n)
    if linear_body:
        omega = qm @ qd[3:6]
        tdot_qd[0:3] = -np.cross(omega, rot.T @ qd[0:3])
    tdot_qd[3:6] = _q_matrix_dot(q[3:6], qd[3:6]) @ qd[3:6]
    return t, tdot_qd


def quaternion_wxyz(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(rot)
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        w = 0.25 * s
        x = (rot[2, 1] - rot[1, 2]) / s
        y = (rot[0, 2] - rot[2, 0]) / s
        z = (rot[1, 0] - rot[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(rot)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + rot[i, i] - rot[j, j] - rot[k, k])
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (rot[j, i] + rot[i, j]) / s
        v[k] = (rot[k, i] + rot[i, k]) / s
        w = (rot[k, j] - rot[j, k]) / s
        x, y, z = v
    quat = np.array([w, x, y, z])
    return quat / np.linalg.norm(quat)


# ---------------------------------------------------------------- bodies of a spec


def _bodies(spec: AerialManipulatorSpec) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, com, inertia) of the quadrotor and each link, each in its own frame."""
    quad = spec.quadrotor
    out = [(quad.mass, np.zeros(3), np.array(quad.inertia))]
    for link in spec.links:
        out.append((link.body.mass, np.array(link.body.com), np.array(link.body.inertia)))
    return out


# ---------------------------------------------------------------- Pinocchio


class PinocchioRobot:
    """A Pinocchio model of ``spec`` and our-coordinates wrappers around it."""

    def __init__(self, spec: AerialManipulatorSpec) -> None:
        import pinocchio as pin

        self.pin = pin
        self.spec = spec
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -spec.gravity, 0.0, 0.0, 0.0]))
        bodies = _bodies(spec)
        parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
        mass, com, inertia = bodies[0]
        model.appendBodyToJoint(parent, pin.Inertia(mass, com, inertia), pin.SE3.Identity())
        for j, link in enumerate(spec.links):
            placement = pin.SE3(np.array(link.joint.rotation), np.array(link.joint.origin))
            joint = pin.JointModelRevoluteUnaligned(np.array(link.joint.axis))
            parent = model.addJoint(parent, joint, placement, f"joint{j + 1}")
            mass, com, inertia = bodies[j + 1]
            model.appendBodyToJoint(parent, pin.Inertia(mass, com, inertia), pin.SE3.Identity())
        if spec.component is not None:
            comp = spec.component
            model.appendBodyToJoint(
                parent,
                pin.Inertia(comp.mass, np.array(comp.com), np.array(comp.inertia)),
                pin.SE3.Identity(),
            )
        self.model = model
        self.data = model.createData()

    def configuration(self, q: np.ndarray) -> np.ndarray:
        w, x, y, z = quaternion_wxyz(_rot(q[3:6]))
        return np.concatenate([q[0:3], [x, y, z, w], q[6:]])

    def velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return velocity_map(q, qd, linear_body=True)[0] @ qd

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C q̇ + G, G) in our coordinates, from crba, nle and the generalized gravity."""
        pin, model, data = self.pin, self.model, self.data
        qp = self.configuration(q)
        t, tdot_qd = velocity_map(q, qd, linear_body=True)
        v = t @ qd
        m_eng = pin.crba(model, data, qp)
        m_eng = np.triu(m_eng) + np.triu(m_eng, 1).T  # crba fills the upper triangle
        bias = pin.nle(model, data, qp, v)
        grav = pin.computeGeneralizedGravity(model, data, qp)
        return t.T @ m_eng @ t, t.T @ (bias + m_eng @ tdot_qd), t.T @ grav


# ---------------------------------------------------------------- MuJoCo


def _principal(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and the (w, x, y, z) quaternion of the principal axes."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return moments, quaternion_wxyz(axes)


def _violates_triangle(moments: np.ndarray) -> bool:
    a, b, c = np.sort(moments)
    return a + b < c


def mjcf(spec: AerialManipulatorSpec) -> tuple[str, dict[int, np.ndarray]]:
    """MJCF text for ``spec`` and the principal moments to write into body_inertia after.

    MuJoCo's compiler rejects an inertia that breaks the triangle inequality (the paper's
    quadrotor, diag(1, 1, 2.48), errata 4). We chose to compile such a body with a valid
    placeholder (its largest moment lowered to the sum of the other two) and then overwrite
    ``model.body_inertia`` with the true principal moments: M and the bias forces are
    computed from body_inertia at run time, the principal axes (body_iquat) come from our
    own eigen-decomposition and are unchanged. (The other option, M's linearity in the
    inertia, would need a second model to subtract.) The returned dict maps MuJoCo body
    ids to the moments to write.
    """

    def inertial(mass: float, com: np.ndarray, inertia: np.ndarray, body_id: int) -> str:
        moments, quat = _principal(inertia)
        shown = moments
        if _violates_triangle(moments):
            overwrite[body_id] = moments
            order = np.argsort(moments)
            shown = moments.copy()
            shown[order[2]] = moments[order[0]] + moments[order[1]]
        return (
            f'<inertial pos="{_fmt(com)}" mass="{mass!r}" quat="{_fmt(quat)}" '
            f'diaginertia="{_fmt(shown)}"/>'
        )

    overwrite: dict[int, np.ndarray] = {}
    bodies = _bodies(spec)
    mass, com, inertia = bodies[0]
    rotors, actuators = rotor_sites(spec)
    opening = [
        '<body name="quadrotor" pos="0 0 0">',
        '<freejoint name="base"/>',
        inertial(mass, com, inertia, 1),
        *rotors,
    ]
    closing = ["</body>"]
    for j, link in enumerate(spec.links):
        mass, com, inertia = bodies[j + 1]
        turn = np.array(link.joint.rotation)  # the fixed rotation: the body's own quat
        quat = "" if np.array_equal(turn, np.eye(3)) else f' quat="{_fmt(quaternion_wxyz(turn))}"'
        opening += [
            f'<body name="link{j + 1}" pos="{_fmt(link.joint.origin)}"{quat}>',
            f'<joint name="joint{j + 1}" type="hinge" pos="0 0 0" '
            f'axis="{_fmt(link.joint.axis)}" damping="0" armature="0" limited="false"/>',
            inertial(mass, com, inertia, j + 2),
        ]
        closing.append("</body>")
        actuators.append(f'<motor name="tau{j + 1}" joint="joint{j + 1}" gear="1"/>')
    if spec.component is not None:
        comp = spec.component
        opening += [
            '<body name="component" pos="0 0 0">',  # no joint: welded to the last link
            inertial(comp.mass, np.array(comp.com), np.array(comp.inertia), len(bodies) + 1),
            "</body>",
        ]
    xml = "\n".join(
        [
            f'<mujoco model="{spec.name}">',
            '<compiler angle="radian" inertiafromgeom="false"/>',
            f'<option gravity="0 0 {-spec.gravity!r}"><flag contact="disable"/></option>',
            "<worldbody>",
            *opening,
            *reversed(closing),
            "</worldbody>",
            "<actuator>",
            *actuators,
            "</actuator>",
            "</mujoco>",
        ]
    )
    return xml, overwrite


def _rotors(spec: AerialManipulatorSpec) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(position, unit thrust axis, signed drag s·c) of each rotor, read off the spec;
    an empty ``rotors`` is eq. (35)'s '+' (1 at +x, 2 at +y, 3 at −x, 4 at −y, +c on 1, 3)."""
    quad = spec.quadrotor
    if quad.rotors:
        return [(np.array(r.position), np.array(r.axis), r.spin * r.drag) for r in quad.rotors]
    d, c, z = quad.arm_length, quad.drag_factor, np.array([0.0, 0.0, 1.0])
    spots = [(d, 0.0, 0.0), (0.0, d, 0.0), (-d, 0.0, 0.0), (0.0, -d, 0.0)]
    return [(np.array(p), z, c if k % 2 == 0 else -c) for k, p in enumerate(spots)]


def rotor_sites(spec: AerialManipulatorSpec) -> tuple[list[str], list[str]]:
    """Each rotor as a site of the quadrotor body (its z axis the thrust axis) and a site
    actuator whose gear [0, 0, 1, 0, 0, s·c] is a thrust along the axis and its drag
    torque about it: the MJCF of the rotors, and the actuators (joint motors follow)."""
    sites, actuators = [], []
    for k, (pos, axis, drag) in enumerate(_rotors(spec)):
        sites.append(f'<site name="rotor{k + 1}" pos="{_fmt(pos)}" zaxis="{_fmt(axis)}"/>')
        actuators.append(
            f'<general name="thrust{k + 1}" site="rotor{k + 1}" gear="0 0 1 0 0 {drag!r}"/>'
        )
    return sites, actuators


def _fmt(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=float))


class MujocoRobot:
    """A MuJoCo model of ``spec`` and our-coordinates wrappers around it."""

    def __init__(self, spec: AerialManipulatorSpec) -> None:
        import mujoco

        self.mujoco = mujoco
        self.spec = spec
        self.xml, overwrite = mjcf(spec)
        model = mujoco.MjModel.from_xml_string(self.xml)
        for body_id, moments in overwrite.items():
            model.body_inertia[body_id] = moments
        self.model = model
        self.data = mujoco.MjData(model)
        self.overwritten = sorted(overwrite)

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C q̇ + G, G) in our coordinates, from mj_fullM and qfrc_bias."""
        mujoco, model, data = self.mujoco, self.model, self.data
        t, tdot_qd = velocity_map(q, qd, linear_body=False)
        data.qpos[:] = np.concatenate([q[0:3], quaternion_wxyz(_rot(q[3:6])), q[6:]])
        data.qvel[:] = t @ qd
        mujoco.mj_forward(model, data)
        m_eng = np.zeros((model.nv, model.nv))
        if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(model, m_eng, data.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mujoco.mj_fullM(model, data, m_eng)
        bias = data.qfrc_bias.copy()
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        grav = data.qfrc_bias.copy()
        return t.T @ m_eng @ t, t.T @ (bias + m_eng @ tdot_qd), t.T @ grav

    def actuation(self, q: np.ndarray, thrusts: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """The generalised force of rotor thrusts and joint torques in our coordinates:
        Tᵀ qfrc_actuator (the virtual work is the same in both coordinates)."""
        mujoco, model, data = self.mujoco, self.model, self.data
        t, _ = velocity_map(q, np.zeros_like(q), linear_body=False)
        data.qpos[:] = np.concatenate([q[0:3], quaternion_wxyz(_rot(q[3:6])), q[6:]])
        data.qvel[:] = 0.0
        data.ctrl[:] = np.concatenate([thrusts, torques])
        mujoco.mj_forward(model, data)
        return t.T @ data.qfrc_actuator
