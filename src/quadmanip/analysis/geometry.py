"""World-frame geometry of the robots, shared by the 3-D figures, the animations and the viewer.

A robot is drawn as a *skeleton* of world points computed from its generalised
coordinates with :meth:`AerialManipulator.body_poses`: the airframe's centre, its rotor
hubs where the spec's layout puts them (:func:`quadmanip.model.rotors.rotor_layout`: the
paper's '+' of eq. (35) has rotors 1-4 at body +x, +y, −x, −y), the chain of arm joints
ending at the tip of the last link, and, when a component is carried, the four corners of
the plate. The frame is drawn as diameters between opposite hubs (the '+' and the flat
hexarotor) or else as arms from the centre, and each rotor's ring lies in its disc, across
its thrust axis (:class:`RotorDrawing`). Everything here is vectorised over any leading
shape of ``q``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

ROTOR_RADIUS_FRACTION = 0.3  # rotor circle radius as a fraction of the arm length
DEFAULT_PLATE_HALF_DIAGONAL = 0.5

__all__ = [
    "ROTOR_RADIUS_FRACTION",
    "RotorDrawing",
    "Skeleton",
    "has_component",
    "nice_bounds",
    "plate_half_diagonal",
    "robot_for_scenario",
    "robot_reach",
    "rotor_drawing",
    "rotor_rings",
    "scenario_get",
    "skeleton",
    "sphere_wireframe",
]


def scenario_get(scenario: Any, *keys: str, default: Any = None) -> Any:
    """scenario.robot.component and the like, for a Scenario, a dict or None."""
    value = scenario
    for key in keys:
        if value is None:
            return default
        value = value.get(key) if isinstance(value, dict) else getattr(value, key, None)
    return default if value is None else value


def has_component(scenario: Any) -> bool:
    return bool(scenario_get(scenario, "robot", "component", default=False))


def robot_for_scenario(scenario: Any) -> Any:
    """The :class:`AerialManipulator` a scenario (object, dict or None) names; default paper.

    A robot from a URDF file or with a rotor layout (``robot.urdf``, ``robot.rotors``,
    issue 15) is built as the run built it (:func:`quadmanip.scenario.build.robot_spec`).
    """
    from quadmanip.errors import PhysicalConsistencyWarning
    from quadmanip.model import presets
    from quadmanip.sim.setup import robot_for

    component = has_component(scenario)
    preset = scenario_get(scenario, "robot", "preset", default="paper")
    custom = any(scenario_get(scenario, "robot", key) is not None for key in ("urdf", "rotors"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        if custom:
            spec = _custom_spec(scenario_get(scenario, "robot"))
        elif preset == "physical":
            spec = presets.physical_spec(component=component)
        elif preset == "three-joint":
            spec = presets.three_joint_spec(component=component)
        else:
            spec = presets.paper_spec(component=component)
    return robot_for(spec)  # cached per spec: building one compiles its dynamics


def _custom_spec(robot: Any) -> Any:
    """The spec of a scenario's ``[robot]`` (a RobotConfig or its dict) with a URDF or a
    rotor layout, as :func:`~quadmanip.scenario.build.robot_spec` builds it for the run."""
    from types import SimpleNamespace

    from quadmanip.scenario.build import robot_spec
    from quadmanip.scenario.schema import RobotConfig

    cfg = robot if isinstance(robot, RobotConfig) else RobotConfig.model_validate(robot)
    return robot_spec(SimpleNamespace(robot=cfg))


def plate_half_diagonal(body: Any) -> float:
    """Half the diagonal of a thin square plate whose normal is its frame's x axis.

    Its moment about the normal is m a²/6, so the side is a = √(6 I_xx / m) and the half
    diagonal a/√2 (0.5 m for the paper's plate of side 1/√2).
    """
    try:
        side = math.sqrt(6.0 * float(body.inertia[0][0]) / float(body.mass))
    except (AttributeError, TypeError, ValueError, ZeroDivisionError):
        return DEFAULT_PLATE_HALF_DIAGONAL
    return side / math.sqrt(2.0) if side > 0 else DEFAULT_PLATE_HALF_DIAGONAL


def robot_reach(spec: Any) -> float:
    """An upper bound of how far any drawn point lies from the quadrotor's centre."""
    d = float(spec.quadrotor.arm_length)
    far = float(np.linalg.norm(rotor_drawing(spec).hubs, axis=1).max())
    ring = ROTOR_RADIUS_FRACTION * d  # the rings' radius, as the figures draw them
    reach = far + ring if far > d * (1.0 + 1e-9) else d * (1.0 + ROTOR_RADIUS_FRACTION)
    arm = sum(float(link.length) for link in spec.links)
    plate = plate_half_diagonal(spec.component) if spec.component is not None else 0.0
    return max(reach, arm + plate)


@dataclass(frozen=True)
class RotorDrawing:
    """How a rotor layout is drawn, in the body frame Σ_b (constant for a robot).

    ``hubs`` (N, 3): the rotor positions; ``discs`` (N, 2, 3): two unit vectors spanning
    each rotor's disc (across its thrust axis), or None when every axis is body z (the
    rings lie in the body x-y plane); ``arms``: the frame's segments as pairs of hub
    indices, -1 for the centre.
    """

    hubs: np.ndarray
    discs: np.ndarray | None
    arms: tuple[tuple[int, int], ...]


def _disc_vectors(axes: np.ndarray) -> np.ndarray:
    """(N, 2, 3): body x and y turned by the shortest rotation taking body z onto each axis."""
    ax, ay, az = axes[:, 0], axes[:, 1], axes[:, 2]
    k = 1.0 / np.maximum(1.0 + az, 1e-12)
    u = np.stack([1.0 - ax * ax * k, -ax * ay * k, -ax], axis=-1)
    v = np.stack([-ax * ay * k, 1.0 - ay * ay * k, -ay], axis=-1)
    down = az < -1.0 + 1e-9  # a thrust axis along −z: the half turn about body x
    u[down], v[down] = (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
    return np.stack([u, v], axis=1)


def rotor_drawing(spec: Any) -> RotorDrawing:
    """The :class:`RotorDrawing` of a spec's rotor layout (model/rotors.py, eq. (35))."""
    from quadmanip.model.rotors import rotor_layout

    layout = rotor_layout(spec.quadrotor)
    hubs = np.array([r.position for r in layout], dtype=float).reshape(-1, 3)
    axes = np.array([r.axis for r in layout], dtype=float).reshape(-1, 3)
    flat = bool(np.all(axes == (0.0, 0.0, 1.0)))
    n, half = len(hubs), len(hubs) // 2
    scale = max(float(np.abs(hubs).max(initial=0.0)), 1e-12)
    opposite = n >= 2 and n % 2 == 0 and np.allclose(hubs[half:], -hubs[:half], atol=1e-9 * scale)
    if opposite:  # diameters: the '+' frame is rotor 1 to 3 and 2 to 4
        arms = tuple((k, k + half) for k in range(half))
    else:
        arms = tuple((-1, k) for k in range(n))
    return RotorDrawing(hubs, None if flat else _disc_vectors(axes), arms)


@dataclass
class Skeleton:
    """World points of robots; every array has the leading shape of ``q`` without n_dof."""

    centre: np.ndarray  # (..., 3) quadrotor centre of mass
    ex: np.ndarray  # (..., 3) body x axis
    ey: np.ndarray  # (..., 3) body y axis
    rotors: np.ndarray  # (..., N, 3) rotor hubs (the '+': +x, +y, -x, -y)
    links: np.ndarray  # (..., p + 1, 3) arm chain: link 1's origin ... last link's tip
    plate: np.ndarray | None  # (..., 4, 3) corners of the carried plate, or None
    discs: np.ndarray | None = None  # (..., N, 2, 3) each rotor's disc; None: ex, ey
    arms: tuple[tuple[int, int], ...] = ((0, 2), (1, 3))  # frame: hub pairs, -1 the centre

    def scaled(self, factor: float) -> Skeleton:
        """The robots drawn ``factor`` times larger about their own centres."""
        if factor == 1.0:
            return self
        c = self.centre[..., None, :]
        return Skeleton(
            centre=self.centre,
            ex=self.ex,
            ey=self.ey,
            rotors=c + factor * (self.rotors - c),
            links=c + factor * (self.links - c),
            plate=None if self.plate is None else c + factor * (self.plate - c),
            discs=self.discs,
            arms=self.arms,
        )

    def take(self, index: Any) -> Skeleton:
        """The skeleton at ``index`` of the leading axes (e.g. one frame of an animation)."""

        def pick(a: np.ndarray | None) -> Any:
            return None if a is None else a[index]

        return Skeleton(
            self.centre[index],
            self.ex[index],
            self.ey[index],
            self.rotors[index],
            self.links[index],
            pick(self.plate),
            pick(self.discs),
            self.arms,
        )

    def frame(self) -> np.ndarray:
        """(..., S, 2, 3): the airframe's segments (:attr:`arms`), each from end to end."""
        ends = np.concatenate([self.rotors, self.centre[..., None, :]], axis=-2)
        index = np.array(self.arms, dtype=int).reshape(-1, 2)
        return ends[..., np.where(index < 0, ends.shape[-2] - 1, index), :]

    def points(self) -> np.ndarray:
        """(..., K, 3): centre, rotors, links and plate corners stacked (the viewer layout)."""
        parts = [self.centre[..., None, :], self.rotors, self.links]
        if self.plate is not None:
            parts.append(self.plate)
        return np.concatenate(parts, axis=-2)


def skeleton(robot: Any, q: np.ndarray) -> Skeleton:
    """The skeleton of ``robot`` at coordinates ``q`` (shape (..., n_dof))."""
    q = np.asarray(q, dtype=float)
    lead = q.shape[:-1]
    flat = q.reshape(-1, q.shape[-1])
    spec = robot.spec
    drawing = rotor_drawing(spec)
    n_rotors = len(drawing.hubs)
    if flat.shape[0] == 0:
        p = robot.n_joints
        empty = np.zeros((*lead, 3))
        return Skeleton(
            empty,
            empty,
            empty,
            np.zeros((*lead, n_rotors, 3)),
            np.zeros((*lead, p + 1, 3)),
            np.zeros((*lead, 4, 3)) if spec.component is not None else None,
            None if drawing.discs is None else np.zeros((*lead, n_rotors, 2, 3)),
            drawing.arms,
        )
    poses = robot.body_poses(flat)
    quad = poses["quadrotor"]
    centre, rot = quad["origin"], quad["rotation"]
    ex, ey = rot[..., :, 0], rot[..., :, 1]
    # hub k at centre + R_b r_k: for the '+' (±d on one axis) exactly centre ± d·e
    rotors = centre[:, None, :] + np.einsum("aij,kj->aki", rot, drawing.hubs)
    discs = None
    if drawing.discs is not None:
        discs = np.einsum("aij,kmj->akmi", rot, drawing.discs)
    # Links: each from its origin to the next one's, the last along its frame's -z.
    names = robot.body_names[1 : 1 + robot.n_joints]
    chain = [poses[name]["origin"] for name in names]
    if names:
        last = poses[names[-1]]
        length = float(spec.links[len(names) - 1].length)
        chain.append(last["origin"] - length * last["rotation"][..., :, 2])
    links = np.stack(chain, 1) if chain else centre[:, None, :]
    plate = None
    if "component" in poses and spec.component is not None:
        comp = poses["component"]
        h = plate_half_diagonal(spec.component)
        middle, rc = comp["com"], comp["rotation"]
        u, w = -rc[..., :, 2], rc[..., :, 1]  # diagonals: along the last link and across it
        plate = np.stack([middle + h * u, middle + h * w, middle - h * u, middle - h * w], 1)

    def shape(a: np.ndarray, tail: tuple[int, ...]) -> np.ndarray:
        return a.reshape(*lead, *tail)

    return Skeleton(
        centre=shape(centre, (3,)),
        ex=shape(ex, (3,)),
        ey=shape(ey, (3,)),
        rotors=shape(rotors, (n_rotors, 3)),
        links=shape(links, (links.shape[1], 3)),
        plate=None if plate is None else shape(plate, (4, 3)),
        discs=None if discs is None else shape(discs, (n_rotors, 2, 3)),
        arms=drawing.arms,
    )


def rotor_rings(sk: Skeleton, radius: float, m: int = 16, closed: bool = True) -> np.ndarray:
    """(..., N, m (+1 if closed), 3): a circle of ``radius`` around each rotor hub, in its
    disc (the body x-y plane for rotors that thrust along body z)."""
    theta = np.linspace(0.0, 2.0 * math.pi, m + 1 if closed else m, endpoint=closed)
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    if sk.discs is None:
        ex, ey = sk.ex[..., None, None, :], sk.ey[..., None, None, :]
    else:
        ex, ey = sk.discs[..., :, None, 0, :], sk.discs[..., :, None, 1, :]
    return sk.rotors[..., None, :] + radius * (cos * ex + sin * ey)


def sphere_wireframe(radius: float, m: int = 32) -> np.ndarray:
    """(5, m + 1, 3): three great circles and two parallels (±45°) of a sphere at the origin."""
    t = np.linspace(0.0, 2.0 * math.pi, m + 1)
    c, s, z = np.cos(t), np.sin(t), np.zeros_like(t)
    k = 1.0 / math.sqrt(2.0)
    rings = [
        np.stack([c, s, z], -1),
        np.stack([c, z, s], -1),
        np.stack([z, c, s], -1),
        np.stack([k * c, k * s, np.full_like(t, k)], -1),
        np.stack([k * c, k * s, np.full_like(t, -k)], -1),
    ]
    return radius * np.stack(rings)


def nice_bounds(
    points: np.ndarray, pad: float = 0.08, margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) around finite ``points`` (..., 3), padded so no axis collapses.

    Each axis spans what it needs plus ``pad`` (a fraction), but at least 15 % of the
    largest span plus 0.1 m, and ``margin`` more either side: the same metre can go on
    every axis and a flat formation still gets a readable height.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        return np.full(3, -1.0), np.full(3, 1.0)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid = (lo + hi) / 2.0
    half = np.maximum((hi - lo) / 2.0 * (1.0 + pad), 0.15 * float((hi - lo).max()) + 0.1)
    half = half + margin
    return mid - half, mid + half
