"""A team of aerial manipulators as MuJoCo's MJCF (docs/mujoco.md), and the state map.

:func:`team_mjcf` writes n copies of one :class:`~quadmanip.model.spec.AerialManipulatorSpec`
as one MJCF model: per agent a free-jointed quadrotor body ("a{i}/base") at Σ_b (its
centre of mass, eq. 7), the arm's links as nested bodies (``pos`` = the joint origin,
``quat`` = the joint's fixed rotation, a hinge about ``axis``), the grasped component
welded to the last link (Remark 3.1), a site at every rotor hub and the actuators:

* rotor k: a ``motor`` on its site with ``gear = [a_k, s_k c_k a_k]`` (site frame = Σ_b
  orientation), i.e. the force F_k a_k at the hub r_k and the drag torque s_k c_k F_k a_k:
  the wrench [a_k; r_k × a_k + s_k c_k a_k] F_k of column k of Ω (35), in the body frame;
* joint j: a ``motor`` on its hinge, gear 1: τ_αj as a generalised force (22).

Actuators are ordered agent by agent, rotors then joints, so ``ctrl`` is
``[thrusts, joint torques]`` per agent, flattened. No library speaks MJCF's writing side;
it is plain XML text, like the crosscheck's independent builder (tests/crosscheck).

MuJoCo refuses an inertia that breaks the triangle inequality (the paper's quadrotor,
diag(1, 1, 2.48), errata 4). Such a body is written with a placeholder (its largest
moment lowered to the sum of the other two) and :attr:`TeamMJCF.inertia_overrides` holds
the true principal moments, which the plant writes into ``model.body_inertia`` after
compiling (MuJoCo's dynamics read body_inertia at run time). The file says so in a comment.

The state map: MuJoCo's free joint has qpos = [p, quaternion (w, x, y, z)], qvel =
[ṗ (world), ω_b (body)]; ours q = [p, φ, θ, ψ] with R_b = Rz(ψ)Rx(φ)Ry(θ) (2) and
ω_b = Q(φ, θ) φ̇ (3). :func:`quaternion_of_euler`, :func:`euler_of_quaternion`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadmanip.model.rotations import euler_rate_matrix
from quadmanip.model.rotors import rotor_layout
from quadmanip.model.spec import AerialManipulatorSpec, RigidBody

__all__ = [
    "TeamMJCF",
    "euler_of_quaternion",
    "quaternion_of_euler",
    "quaternion_of_matrix",
    "team_mjcf",
]


@dataclass(frozen=True)
class TeamMJCF:
    """An MJCF text and what MuJoCo's compiler cannot be told.

    ``inertia_overrides``: body name → the true principal moments (3,) to write into
    ``model.body_inertia`` after compiling (bodies whose moments break the triangle
    inequality). ``n_agents``, ``n_rotors``, ``n_joints``: the layout of qpos, qvel and ctrl.
    """

    xml: str
    n_agents: int
    n_rotors: int
    n_joints: int
    inertia_overrides: dict[str, np.ndarray] = field(default_factory=dict)


def quaternion_of_euler(euler: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of R_b = Rz(ψ)Rx(φ)Ry(θ) (2), batched over ``[..., (φ, θ, ψ)]``."""
    euler = np.asarray(euler, dtype=float)
    hf, ht, hp = euler[..., 0] / 2.0, euler[..., 1] / 2.0, euler[..., 2] / 2.0
    cf, sf, ct, st, cp, sp = np.cos(hf), np.sin(hf), np.cos(ht), np.sin(ht), np.cos(hp), np.sin(hp)
    # q_z(ψ) ⊗ q_x(φ) = (cp cf, cp sf, sp sf, sp cf), then ⊗ q_y(θ) = (ct, 0, st, 0)
    w0, x0, y0, z0 = cp * cf, cp * sf, sp * sf, sp * cf
    return np.stack(
        [w0 * ct - y0 * st, x0 * ct - z0 * st, w0 * st + y0 * ct, z0 * ct + x0 * st], axis=-1
    )


def euler_of_quaternion(quat: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """(φ, θ, ψ) of a unit quaternion (w, x, y, z), batched: φ = asin R₃₂ ∈ [−π/2, π/2],
    θ = atan2(−R₃₁, R₃₃), ψ = atan2(−R₁₂, R₂₂); with ``near``, θ and ψ are moved by 2πk
    to the branch nearest those angles (so a yaw past ±π stays continuous)."""
    quat = np.asarray(quat, dtype=float)
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    r21 = 2.0 * (y * z + w * x)
    r20 = 2.0 * (x * z - w * y)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r01 = 2.0 * (x * y - w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    euler = np.stack(
        [np.arcsin(np.clip(r21, -1.0, 1.0)), np.arctan2(-r20, r22), np.arctan2(-r01, r11)],
        axis=-1,
    )
    if near is not None:
        ref = np.asarray(near, dtype=float)[..., 1:3]
        turns = np.round((ref - euler[..., 1:3]) / (2.0 * np.pi))
        euler[..., 1:3] += 2.0 * np.pi * turns
    return euler


def quaternion_of_matrix(rot: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of one rotation matrix (Shepperd's method, w ≥ 0)."""
    m = np.asarray(rot, dtype=float)
    trace = float(np.trace(m))
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [s / 4.0, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = s / 4.0
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    out = np.array(q) * (1.0 if q[0] >= 0.0 else -1.0)
    return np.asarray(out / np.linalg.norm(out))


def _fmt(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(np.asarray(values, dtype=float)))


def _principal(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and the (w, x, y, z) of the principal axes (identity if diagonal,
    so a diagonal inertia is written exactly as given)."""
    if not np.any(inertia - np.diag(np.diag(inertia))):
        return np.diag(inertia).copy(), np.array([1.0, 0.0, 0.0, 0.0])
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] = -axes[:, 0]
    return moments, quaternion_of_matrix(axes)


class _Writer:
    """Collects one team's XML lines and the inertia overrides."""

    def __init__(self, contacts: bool) -> None:
        self.lines: list[str] = []
        self.overrides: dict[str, np.ndarray] = {}
        self.contacts = contacts

    def inertial(
        self, name: str, body: RigidBody, indent: str, extent: float | None = None
    ) -> None:
        moments, quat = _principal(np.array(body.inertia, dtype=float))
        shown = moments
        a, b, c = np.sort(moments)
        if a + b < c:  # MuJoCo refuses it: a placeholder now, the true moments after compiling
            self.overrides[name] = moments
            shown = moments.copy()
            shown[int(np.argmax(moments))] = a + b
            self.lines.append(
                f"{indent}<!-- {name}: principal moments {_fmt(moments)} break the triangle "
                f"inequality (no rigid body has them; the paper's, errata 4): MuJoCo refuses them, "
                f"so {_fmt(shown)} stands here and quadmanip writes the true ones into "
                f"model.body_inertia after compiling -->"
            )
        self.lines.append(
            f'{indent}<inertial pos="{_fmt(body.com)}" mass="{body.mass!r}" '
            f'quat="{_fmt(quat)}" diaginertia="{_fmt(shown)}"/>'
        )
        # a box of the same mass and (valid) moments, to see the body and, with contacts, to touch
        half = np.sqrt(np.maximum(1.5 / body.mass * (shown.sum() - 2.0 * shown), 1e-6))
        if extent is not None:  # the airframe: a flat box to its rotor hubs
            half = np.array([extent, extent, 0.02])
        hit = 'contype="1" conaffinity="1"' if self.contacts else 'contype="0" conaffinity="0"'
        self.lines.append(
            f'{indent}<geom type="box" size="{_fmt(half)}" pos="{_fmt(body.com)}" '
            f'quat="{_fmt(quat)}" {hit} mass="0"/>'
        )

    def agent(
        self, i: int, spec: AerialManipulatorSpec, position: np.ndarray, quat: np.ndarray
    ) -> None:
        tag = f"a{i}"
        self.lines.append(
            f'    <body name="{tag}/base" pos="{_fmt(position)}" quat="{_fmt(quat)}">'
        )
        self.lines.append(f'      <freejoint name="{tag}/base"/>')
        rotors = rotor_layout(spec.quadrotor)
        extent = max(float(np.max(np.abs(r.position[0:2]))) for r in rotors)
        self.inertial(f"{tag}/base", spec.quadrotor.body, "      ", extent)
        for k, rotor in enumerate(rotors):
            self.lines.append(
                f'      <site name="{tag}/rotor{k + 1}" pos="{_fmt(rotor.position)}" size="0.02"/>'
            )
        indent = "      "
        for j, link in enumerate(spec.links):
            joint = link.joint
            quat_j = quaternion_of_matrix(np.array(joint.rotation))
            self.lines.append(
                f'{indent}<body name="{tag}/link{j + 1}" pos="{_fmt(joint.origin)}" '
                f'quat="{_fmt(quat_j)}">'
            )
            indent += "  "
            self.lines.append(
                f'{indent}<joint name="{tag}/joint{j + 1}" type="hinge" pos="0 0 0" '
                f'axis="{_fmt(joint.axis)}" damping="0" armature="0" limited="false"/>'
            )
            self.inertial(f"{tag}/link{j + 1}", link.body, indent)
        if spec.component is not None:  # welded to the last link (no joint)
            self.lines.append(f'{indent}<body name="{tag}/component">')
            self.inertial(f"{tag}/component", spec.component, indent + "  ")
            self.lines.append(f"{indent}</body>")
        for _ in spec.links:
            indent = indent[:-2]
            self.lines.append(f"{indent}  </body>")
        self.lines.append("    </body>")


def team_mjcf(
    spec: AerialManipulatorSpec,
    q0: np.ndarray,
    qd0: np.ndarray | None = None,
    timestep: float = 1e-4,
    contacts: bool = False,
    name: str = "team",
) -> TeamMJCF:
    """The MJCF of ``len(q0)`` agents of ``spec`` starting at q0 (n, 6 + p) (and q̇0),
    integrated by MuJoCo's RK4 at ``timestep`` s; the keyframe "initial" holds the start.

    ``contacts``: every body's box collides (with the other agents' and a ground plane at
    z = 0); off, MuJoCo's contact stage is disabled, as in quadmanip's own plant.
    """
    q0 = np.atleast_2d(np.asarray(q0, dtype=float))
    n, p = q0.shape[0], spec.n_joints
    if q0.shape[1] != 6 + p:
        raise ValueError(f"q0 must be (n, {6 + p}) for {spec.name!r}, got {q0.shape}")
    qd0 = np.zeros_like(q0) if qd0 is None else np.atleast_2d(np.asarray(qd0, dtype=float))
    rotors = rotor_layout(spec.quadrotor)
    quat = quaternion_of_euler(q0[:, 3:6])
    w = _Writer(contacts)
    for i in range(n):
        w.agent(i, spec, q0[i, 0:3], quat[i])
    flag = "" if contacts else '<flag contact="disable"/>'
    head = [
        f'<mujoco model="{name}">',
        "  <!-- written by quadmanip (model/mjcf.py); docs/mujoco.md has the mapping -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{timestep!r}" integrator="RK4" gravity="0 0 {-spec.gravity!r}">'
        f"{flag}</option>",
        "  <worldbody>",
    ]
    if contacts:
        head.append(
            '    <geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="1"/>'
        )
    act = ["  <actuator>"]
    for i in range(n):
        for k, rotor in enumerate(rotors):
            a = np.array(rotor.axis)
            gear = np.concatenate([a, rotor.spin * rotor.drag * a])
            act.append(
                f'    <motor name="a{i}/rotor{k + 1}" site="a{i}/rotor{k + 1}" '
                f'gear="{_fmt(gear)}"/>'
            )
        for j in range(p):
            act.append(f'    <motor name="a{i}/joint{j + 1}" joint="a{i}/joint{j + 1}" gear="1"/>')
    act.append("  </actuator>")
    qpos = np.concatenate([q0[:, 0:3], quat, q0[:, 6:]], axis=1)
    omega = np.einsum("nij,nj->ni", euler_rate_matrix(q0[:, 3:6]), qd0[:, 3:6])
    qvel = np.concatenate([qd0[:, 0:3], omega, qd0[:, 6:]], axis=1)
    key = [f'  <keyframe><key name="initial" qpos="{_fmt(qpos)}" qvel="{_fmt(qvel)}"/></keyframe>']
    xml = "\n".join([*head, *w.lines, "  </worldbody>", *act, *key, "</mujoco>", ""])
    return TeamMJCF(xml, n, len(rotors), p, w.overrides)
