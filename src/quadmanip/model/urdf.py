"""An :class:`AerialManipulatorSpec` from a URDF file (parsed by ``yourdfpy``).

The root link is the flying base; the revolute joints below it form the arm, in chain
order. As rigid-body libraries do, a link hung by a ``fixed`` joint is merged into the
body it hangs from (mass, centre of mass and inertia combined, eq. 23's sums unchanged),
except the one named ``component``, which becomes the grasped part (Remark 3.1). A joint's
origin ``xyz`` and ``rpy`` (and those of the fixed joints above it) give ``Joint.origin``
and ``Joint.rotation``; an inertial's own origin and ``rpy`` place and turn its inertia.
Σ_b sits at the base's centre of mass (eq. 7), so everything hung from the base is shifted
by that point (the base link's frame origin is ``−c_b`` in Σ_b). The URDF says nothing of
rotors: ``rotors`` names a layout of :mod:`quadmanip.model.rotors` (with ``arm_length``
and ``drag_factor``) or gives the :class:`~quadmanip.model.spec.Rotor` tuple itself.

Every problem is a :class:`~quadmanip.errors.QuadmanipInputError` of one line naming the
element: a file that is not URDF, a closed loop, no revolute joint, a branching arm, a
prismatic/continuous/floating/planar joint, a moving link without ``<inertial>``, a mass
that is not positive or an inertia that is not positive definite.
"""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import ModelError, QuadmanipInputError, one_line
from quadmanip.model.rotors import LAYOUTS
from quadmanip.model.spec import (
    AerialManipulatorSpec,
    Joint,
    Link,
    Mat3,
    Quadrotor,
    RigidBody,
    Rotor,
    Vec3,
    inertia_problem,
)

__all__ = ["PAPER_COMPONENT_URDF", "PAPER_URDF", "spec_from_urdf", "urdf_robot_name"]

#: The paper's robot (Table 1) as URDF, shipped with the package (``urdf_writer``'s text):
#: ``from_urdf(PAPER_URDF, arm_length=0.4, physical_inertia="warn")`` is ``paper()``.
PAPER_URDF = Path(__file__).parent / "data" / "paper.urdf"
#: With Example 2's plate as the fixed link ``component`` (``component="component"``).
PAPER_COMPONENT_URDF = Path(__file__).parent / "data" / "paper-component.urdf"

#: Joint types quadmanip refuses, with the fix named in the message.
UNSUPPORTED = {
    "prismatic": "quadmanip's arms have revolute joints only",
    "continuous": "give it type='revolute' (limits are not modelled, so it turns freely)",
    "floating": "only the root link floats; use a fixed or revolute joint",
    "planar": "quadmanip's arms have revolute joints only",
}


@dataclass
class _Mass:
    """A body's mass, centre of mass and inertia about it, in one frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @staticmethod
    def empty() -> _Mass:
        return _Mass(0.0, np.zeros(3), np.zeros((3, 3)))

    def add(self, other: _Mass) -> _Mass:
        """The two bodies as one (parallel axis theorem about the common centre)."""
        if other.mass == 0.0:
            return self
        if self.mass == 0.0:
            return other
        total = self.mass + other.mass
        com = (self.mass * self.com + other.mass * other.com) / total
        inertia = np.zeros((3, 3))
        for part in (self, other):
            d = part.com - com
            inertia += part.inertia + part.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return _Mass(total, com, inertia)


def _v3(a: np.ndarray) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))


def _m3(a: np.ndarray) -> Mat3:
    return (_v3(a[0]), _v3(a[1]), _v3(a[2]))


def _transform(origin: Any) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a yourdfpy 4x4 origin (None: the identity)."""
    if origin is None:
        return np.eye(3), np.zeros(3)
    m = np.asarray(origin, dtype=float)
    return m[:3, :3], m[:3, 3]


def _parse(path: Path) -> Any:
    """The yourdfpy robot of ``path``, or one line on why it is not a URDF file."""
    where = one_line(str(path))
    try:
        import yourdfpy
    except ImportError:
        raise QuadmanipInputError(
            f"{where}: reading URDF needs the yourdfpy package; pip install 'quadmanip[urdf]'"
        ) from None
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise QuadmanipInputError(f"{where}: cannot read the URDF file ({exc.strerror})") from None
    if b"<robot" not in text:
        raise QuadmanipInputError(f"{where}: not a URDF file (no <robot> element)")
    quiet = logging.getLogger("yourdfpy")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            urdf = yourdfpy.URDF.load(
                str(path),
                build_scene_graph=False,
                load_meshes=False,
                build_collision_scene_graph=False,
                load_collision_meshes=False,
            )
    except Exception as exc:  # lxml, KeyError, TypeError: all mean "not a URDF"
        detail = one_line(str(exc))[:120] or type(exc).__name__
        raise QuadmanipInputError(f"{where}: not a URDF file ({detail})") from None
    finally:
        quiet.setLevel(level)
    robot = urdf.robot
    if robot is None or not robot.links:
        raise QuadmanipInputError(f"{where}: not a URDF file (no <link> in <robot>)")
    return robot


def _link_mass(link: Any, where: str, moving: bool) -> _Mass:
    """A link's inertial in its own frame; checked (a moving link must have one)."""
    name = one_line(link.name)
    inertial = link.inertial
    if inertial is None:
        if moving:
            raise QuadmanipInputError(
                f"{where}: link '{name}' has no <inertial>; give its mass and inertia "
                "(only links hung by fixed joints may be massless frames)"
            )
        return _Mass.empty()
    mass = float(inertial.mass if inertial.mass is not None else 0.0)
    if not np.isfinite(mass) or mass < 0.0 or (moving and mass == 0.0):
        raise QuadmanipInputError(
            f"{where}: link '{name}' <mass value='{mass:g}'> must be a positive number of kg"
        )
    rot, com = _transform(inertial.origin)
    raw = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)))
    if mass > 0.0:
        problem = inertia_problem(raw)
        if problem is not None and "triangle" not in problem:
            raise QuadmanipInputError(
                f"{where}: link '{name}' <inertia> {problem}; give ixx, iyy, izz > 0 "
                "(about the centre of mass) with a positive definite matrix"
            )
    inertia = raw if np.array_equal(rot, np.eye(3)) else rot @ raw @ rot.T
    return _Mass(mass, com, inertia)


def _chain(robot: Any, where: str) -> tuple[str, list[Any]]:
    """The root link's name and the joints below it in tree order; refuses loops."""
    names = [link.name for link in robot.links]
    parent_of: dict[str, Any] = {}
    for joint in robot.joints:
        jname = one_line(joint.name)
        for end in (joint.parent, joint.child):
            if end not in names:
                raise QuadmanipInputError(
                    f"{where}: joint '{jname}' names link '{one_line(str(end))}', "
                    "which the file does not define"
                )
        if joint.child in parent_of:
            other = one_line(parent_of[joint.child].name)
            raise QuadmanipInputError(
                f"{where}: link '{one_line(joint.child)}' is the child of joints '{other}' and "
                f"'{jname}', a closed loop; quadmanip needs a tree (one parent per link)"
            )
        parent_of[joint.child] = joint
    roots = [n for n in names if n not in parent_of]
    if len(roots) != 1:
        what = "no link without a parent" if not roots else f"{len(roots)} root links"
        raise QuadmanipInputError(
            f"{where}: <robot> has {what} ({', '.join(map(one_line, roots[:3]))}); the joints "
            "form a closed loop or leave parts unconnected: give one root link (the base)"
        )
    order: list[Any] = []
    frontier = [roots[0]]
    while frontier:
        link = frontier.pop(0)
        for joint in robot.joints:
            if joint.parent == link:
                order.append(joint)
                frontier.append(joint.child)
    if len(order) != len(robot.joints):
        raise QuadmanipInputError(
            f"{where}: the joints form a closed loop not reached from root link "
            f"'{one_line(roots[0])}'; quadmanip needs a tree"
        )
    return roots[0], order


def urdf_robot_name(path: str | Path) -> str:
    """The ``name`` of a URDF file's ``<robot>`` (one line on why it is no URDF file)."""
    return one_line(str(_parse(Path(path)).name or Path(path).stem))


def spec_from_urdf(
    path: str | Path,
    *,
    rotors: str | tuple[Rotor, ...] = "+",
    arm_length: float | None = None,
    drag_factor: float = 0.05,
    component: str | None = None,
    thrust_min: float | None = None,
    thrust_max: float | None = None,
    gravity: float = 9.81,
    name: str | None = None,
    physical_inertia: str = "error",
) -> AerialManipulatorSpec:
    """The spec of a URDF robot (see the module's docstring).

    ``rotors``: a layout name (``"+"``, ``"x"``, ``"hex"``) built from ``arm_length`` (d,
    m; required then) and ``drag_factor`` (c), or a tuple of rotors (in Σ_b, the base's
    centre of mass). ``component``: the fixed link kept as the grasped part. ``name``: the
    spec's name (default the URDF's robot name).
    """
    file = Path(path)
    where = one_line(str(file))
    robot = _parse(file)
    root, joints = _chain(robot, where)
    links = {link.name: link for link in robot.links}
    for joint in joints:
        if joint.type in UNSUPPORTED:
            raise QuadmanipInputError(
                f"{where}: joint '{one_line(joint.name)}' has type='{joint.type}', which "
                f"quadmanip does not support; {UNSUPPORTED[joint.type]}"
            )
        if joint.type not in ("revolute", "fixed"):
            raise QuadmanipInputError(
                f"{where}: joint '{one_line(joint.name)}' has an unknown type "
                f"'{one_line(str(joint.type))}'; use 'revolute' or 'fixed'"
            )
    if not any(j.type == "revolute" for j in joints):
        raise QuadmanipInputError(
            f"{where}: <robot> has no revolute joint; quadmanip needs an arm of at least "
            "one revolute joint below the root link (the flying base)"
        )
    if component is not None and component not in links:
        raise QuadmanipInputError(
            f"{where}: component '{one_line(component)}' is not a link of the file; name the "
            "fixed link that is the grasped part"
        )

    # Each link's place: (moving body index, R, t) from that body's frame to the link's.
    place: dict[str, tuple[int, np.ndarray, np.ndarray]] = {root: (0, np.eye(3), np.zeros(3))}
    bodies = [_link_mass(links[root], where, moving=True)]
    arm: list[tuple[Any, np.ndarray, np.ndarray]] = []  # (joint, R₀, origin) in the parent
    comp: _Mass | None = None
    for joint in joints:
        body, rot, org = place[joint.parent]
        jrot, jorg = _transform(joint.origin)
        rot_j = jrot if np.array_equal(rot, np.eye(3)) else rot @ jrot
        org_j = org + rot @ jorg
        if joint.type == "revolute":
            if body != len(bodies) - 1:
                raise QuadmanipInputError(
                    f"{where}: joint '{one_line(joint.name)}' starts a second branch of the "
                    "arm; quadmanip models one serial chain of revolute joints"
                )
            arm.append((joint, rot_j, org_j))
            place[joint.child] = (len(bodies), np.eye(3), np.zeros(3))
            bodies.append(_link_mass(links[joint.child], where, moving=True))
            continue
        place[joint.child] = (body, rot_j, org_j)
        part = _link_mass(links[joint.child], where, moving=False)
        if part.mass == 0.0 and joint.child != component:
            continue
        moved = _Mass(part.mass, org_j + rot_j @ part.com, rot_j @ part.inertia @ rot_j.T)
        if joint.child == component:
            if body != len(bodies) - 1 or any(j.parent == joint.child for j in joints):
                raise QuadmanipInputError(
                    f"{where}: component '{one_line(joint.child)}' must hang by fixed joints "
                    "from the arm's last link and carry nothing"
                )
            comp = moved
        else:
            bodies[body] = bodies[body].add(moved)
    if component is not None and comp is None:
        raise QuadmanipInputError(
            f"{where}: component '{one_line(component)}' is not hung by a fixed joint"
        )
    return _spec(
        robot, root, where, bodies, arm, comp, rotors, arm_length, drag_factor, thrust_min,
        thrust_max, gravity, name, physical_inertia,
    )  # fmt: skip


def _spec(
    robot: Any,
    root: str,
    where: str,
    bodies: list[_Mass],
    arm: list[tuple[Any, np.ndarray, np.ndarray]],
    comp: _Mass | None,
    rotors: str | tuple[Rotor, ...],
    arm_length: float | None,
    drag_factor: float,
    thrust_min: float | None,
    thrust_max: float | None,
    gravity: float,
    name: str | None,
    physical_inertia: str,
) -> AerialManipulatorSpec:
    """Assemble the spec: Σ_b at the base's centre of mass, the rotors, the links."""
    base = bodies[0]
    shift = base.com  # the base frame's origin is −shift in Σ_b
    if isinstance(rotors, str):
        if rotors not in LAYOUTS:
            raise QuadmanipInputError(
                f"rotors: '{one_line(rotors)}' is not a layout; choose one of "
                f"{', '.join(LAYOUTS)} or give a tuple of Rotor"
            )
        if arm_length is None:
            raise QuadmanipInputError(
                f"arm_length: the '{rotors}' layout needs the rotor arm length d in m"
            )
        layout = () if rotors == "+" else LAYOUTS[rotors](arm_length, drag_factor)
    else:
        layout = tuple(rotors)
    d = arm_length if arm_length is not None else max(np.hypot(*r.position[:2]) for r in layout)
    out: list[Link] = []
    try:
        quad = Quadrotor(
            mass=base.mass,
            inertia=_m3(base.inertia),
            arm_length=float(d),
            drag_factor=drag_factor,
            thrust_min=thrust_min,
            thrust_max=thrust_max,
            rotors=layout,
        )
        for j, (joint, rot0, origin) in enumerate(arm):
            if j == 0 and shift.any():
                origin = origin - shift
            body = bodies[j + 1]
            nxt = arm[j + 1][2] if j + 1 < len(arm) else 2.0 * body.com
            out.append(
                Link(
                    joint=Joint(axis=_v3(joint.axis), origin=_v3(origin), rotation=_m3(rot0)),
                    body=RigidBody(body.mass, _v3(body.com), _m3(body.inertia)),
                    length=float(np.linalg.norm(nxt)),
                    name=joint.child,
                    joint_name=joint.name,
                )
            )
        component = None if comp is None else RigidBody(comp.mass, _v3(comp.com), _m3(comp.inertia))
        return AerialManipulatorSpec(
            quadrotor=quad,
            links=tuple(out),
            component=component,
            gravity=gravity,
            name=name or robot.name,
            physical_inertia=physical_inertia,
        )
    except ModelError as exc:
        field, _, detail = str(exc).partition(": ")
        owner = _owner(field, arm, root)
        raise QuadmanipInputError(f"{where}: {owner} {detail or exc}") from None


def _owner(field: str, arm: list[tuple[Any, np.ndarray, np.ndarray]], root: str) -> str:
    """The URDF element a spec field came from (``links[1].inertia`` → link 'forearm')."""
    if field.startswith("links["):
        k = int(field[6 : field.index("]")])
        return f"link '{one_line(arm[k][0].child)}' ({field})"
    if field.startswith("quadrotor"):
        return f"root link '{one_line(root)}' ({field})"
    return field
