"""Convex shapes of one robot's bodies and the exact distances between them.

Each robot is covered by swept-sphere volumes (a core swept by a ball: capsules and
rounded rectangles) taken from its spec and posed by the same forward kinematics as the
figures and the viewer (:func:`quadmanip.analysis.geometry.skeleton`, on
:meth:`AerialManipulator.body_poses`):

* the airframe with its rotors: two crossed capsules, rotor 1 to rotor 3 and rotor 2 to
  rotor 4 (length 2d, d the arm length of eq. 35), of the drawn rotor radius
  (:data:`~quadmanip.analysis.geometry.ROTOR_RADIUS_FRACTION` · d), so every rotor disc
  lies inside them;
* each arm link: a capsule from its joint to the next (the last one to its tip), of the
  radius of the solid cylinder its inertia describes, r = √(2 I_zz / m);
* the grasped component (Remark 3.1): the square plate of side a = √(6 I_xx / m), swept
  by half the thickness its in-plane moment gives, √(12 I_yy / m − a²), at least
  :data:`PLATE_MIN_THICKNESS` (the paper's plate is infinitely thin): a box of that
  thickness with rounded edges.

The clearance of two bodies is the distance between their cores less both radii: its
sign is exact (negative: they overlap), and it is the overlap depth while the cores stay
apart. Core distances are closed forms, vectorised over pairs: segment–segment
(:func:`segment_distance`), segment–rectangle and rectangle–rectangle; coal (GJK/EPA)
checks them in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    plate_half_diagonal,
    rotor_drawing,
    skeleton,
)

PLATE_MIN_THICKNESS = 0.005  # m: a real plate has some; two flat ones could never overlap

__all__ = [
    "PLATE_MIN_THICKNESS",
    "BodyShapes",
    "PosedBodies",
    "pose_bodies",
    "rectangle_distance",
    "robot_shapes",
    "segment_distance",
    "segment_rectangle_distance",
]


@dataclass(frozen=True)
class BodyShapes:
    """The shapes of one robot: capsules first, then the component's plate (if any)."""

    names: tuple[str, ...]  # (B,) the frame's segments ("airframe 1-3", …), links, "component"
    radius: np.ndarray  # (B,) swept radius of each body
    length: np.ndarray  # (C,) capsule segment lengths
    plate_half: np.ndarray | None  # (2,) half sides of the component's square

    @property
    def n_capsules(self) -> int:
        return int(self.length.size)

    @property
    def n_bodies(self) -> int:
        return len(self.names)

    @property
    def bound(self) -> np.ndarray:
        """(B,) radius of each body's bounding sphere about its centre."""
        caps = self.length / 2.0 + self.radius[: self.n_capsules]
        if self.plate_half is None:
            return caps
        return np.append(caps, float(np.linalg.norm(self.plate_half)) + self.radius[-1])


def _link_radius(link: Any) -> float:
    """The radius of the solid cylinder along z with this link's I_zz: √(2 I_zz / m)."""
    izz = float(link.body.inertia[2][2])
    return math.sqrt(max(2.0 * izz / float(link.body.mass), 0.0))


def robot_shapes(spec: Any) -> BodyShapes:
    """The shapes of a robot described by ``spec`` (an AerialManipulatorSpec)."""
    d = float(spec.quadrotor.arm_length)
    drawing = rotor_drawing(spec)  # the frame as drawn: hub to hub, or centre to hub
    ends = np.vstack([drawing.hubs, np.zeros(3)])
    names, radius, length = [], [], []
    for a, b in drawing.arms:
        names.append(f"airframe {a + 1}-{b + 1}" if a >= 0 else f"airframe arm {b + 1}")
        radius.append(ROTOR_RADIUS_FRACTION * d)
        length.append(float(np.linalg.norm(ends[a] - ends[b])))
    for j, link in enumerate(spec.links):
        names.append(link.name or f"link{j + 1}")
        radius.append(_link_radius(link))
        length.append(float(link.length))
    half = None
    if spec.component is not None:
        body = spec.component
        side = math.sqrt(2.0) * plate_half_diagonal(body)
        thick2 = 12.0 * float(body.inertia[1][1]) / float(body.mass) - side**2
        half = np.array([side / 2.0, side / 2.0])
        radius.append(max(math.sqrt(max(thick2, 0.0)), PLATE_MIN_THICKNESS) / 2.0)
        names.append("component")
    return BodyShapes(tuple(names), np.array(radius), np.array(length), half)


@dataclass(frozen=True)
class PosedBodies:
    """World poses of every body; leading shape (..., n) of the coordinates given."""

    segments: np.ndarray  # (..., C, 2, 3) capsule end points
    box_centre: np.ndarray | None  # (..., 3)
    box_rotation: np.ndarray | None  # (..., 3, 3) columns: edge 1, edge 2, normal
    corners: np.ndarray | None  # (..., 4, 3) plate corners, in order round the edge

    @property
    def centres(self) -> np.ndarray:
        """(..., B, 3) the centre of each body's bounding sphere."""
        mid = self.segments.mean(axis=-2)
        if self.box_centre is None:
            return mid
        return np.concatenate([mid, self.box_centre[..., None, :]], axis=-2)


def pose_bodies(robot: Any, q: np.ndarray) -> PosedBodies:
    """The bodies of ``robot`` (an AerialManipulator) at coordinates ``q`` (..., n_dof)."""
    sk = skeleton(robot, q)
    frame = sk.frame()  # (..., S, 2, 3): the airframe's segments as drawn (any layout)
    arm = np.stack([sk.links[..., :-1, :], sk.links[..., 1:, :]], axis=-2)
    segments = np.concatenate([frame, arm[..., : robot.n_joints, :, :]], axis=-3)
    if sk.plate is None:
        return PosedBodies(segments, None, None, None)
    c = sk.plate  # corners m + h u, m + h w, m − h u, m − h w
    centre = c.mean(axis=-2)
    e1 = c[..., 1, :] - c[..., 0, :]
    e2 = c[..., 3, :] - c[..., 0, :]
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = e2 / np.linalg.norm(e2, axis=-1, keepdims=True)
    rot = np.stack([e1, e2, np.cross(e1, e2)], axis=-1)
    return PosedBodies(segments, centre, rot, c)


def segment_distance(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments [p1, q1] and [p2, q2] (..., 3): (distance, c1, c2).

    The clamped closed form (Ericson, Real-Time Collision Detection, 5.1.9), exact for
    parallel and zero-length segments too; vectorised over the leading axes.
    """
    eps = 1e-12
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    denom = a * e - b * b
    safe_a, safe_e = np.where(a > eps, a, 1.0), np.where(e > eps, e, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(denom > eps * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / safe_e
        s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0), s)
        s = np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
    # Degenerate segments (points).
    point1, point2 = a <= eps, e <= eps
    s = np.where(point1, 0.0, s)
    t = np.where(point1 & ~point2, np.clip(f / safe_e, 0.0, 1.0), t)
    s = np.where(point2 & ~point1, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(point2, 0.0, t)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1), c1, c2


def _rectangle_corners(centre: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(M, 4, 3) corners of rectangles, in order round the edge."""
    sx = np.array([1.0, -1.0, -1.0, 1.0])[:, None] * half[0]
    sy = np.array([1.0, 1.0, -1.0, -1.0])[:, None] * half[1]
    return centre[:, None] + sx * rot[:, None, :, 0] + sy * rot[:, None, :, 1]


def segment_rectangle_distance(
    p: np.ndarray, q: np.ndarray, centre: np.ndarray, rot: np.ndarray, half: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (M,) between segments [p, q] (M, 3) and rectangles, and closest points.

    A rectangle: ``centre`` (M, 3), in the plane of ``rot``'s first two columns (M, 3, 3),
    half sides ``half`` (2,). Exact: the closest points lie on an edge of the rectangle,
    or join an end point of the segment to its projection inside the rectangle, or the
    segment pierces it (distance 0).
    """
    corners = _rectangle_corners(centre, rot, half)
    ends = np.roll(corners, -1, axis=1)
    d, cs, cr = segment_distance(p[:, None], q[:, None], corners, ends)  # (M, 4)
    best = np.argmin(d, axis=1)
    pick = np.arange(p.shape[0])
    dist, on_seg, on_rect = d[pick, best], cs[pick, best], cr[pick, best]
    local_p = np.einsum("mki,mk->mi", rot, p - centre)
    local_q = np.einsum("mki,mk->mi", rot, q - centre)
    for local, point in ((local_p, p), (local_q, q)):
        inside = (np.abs(local[:, 0]) <= half[0]) & (np.abs(local[:, 1]) <= half[1])
        face = np.where(inside, np.abs(local[:, 2]), np.inf)
        closer = face < dist
        dist = np.where(closer, face, dist)
        on_seg = np.where(closer[:, None], point, on_seg)
        foot = point - local[:, 2:3] * rot[:, :, 2]
        on_rect = np.where(closer[:, None], foot, on_rect)
    zp, zq = local_p[:, 2], local_q[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(zp / (zp - zq), 0.0, 1.0)
    hit = local_p + s[:, None] * (local_q - local_p)
    pierce = (zp * zq < 0.0) & (np.abs(hit[:, 0]) <= half[0]) & (np.abs(hit[:, 1]) <= half[1])
    x = p + s[:, None] * (q - p)
    dist = np.where(pierce, 0.0, dist)
    on_seg = np.where(pierce[:, None], x, on_seg)
    on_rect = np.where(pierce[:, None], x, on_rect)
    return dist, on_seg, on_rect


def rectangle_distance(
    centre_a: np.ndarray,
    rot_a: np.ndarray,
    centre_b: np.ndarray,
    rot_b: np.ndarray,
    half: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (M,) between two rectangles of half sides ``half`` and closest points.

    Exact: two convex polygons that do not meet have a closest point on an edge of one
    of them, so the distance is the least of each edge's distance to the other.
    """
    m = centre_a.shape[0]
    ca = _rectangle_corners(centre_a, rot_a, half)
    cb = _rectangle_corners(centre_b, rot_b, half)
    starts = np.concatenate([ca, cb], axis=1).reshape(-1, 3)  # edges of a, then of b
    ends = np.concatenate([np.roll(ca, -1, 1), np.roll(cb, -1, 1)], axis=1).reshape(-1, 3)
    other_c = np.repeat(np.stack([centre_b, centre_a], 1), 4, axis=1).reshape(-1, 3)
    other_r = np.repeat(np.stack([rot_b, rot_a], 1), 4, axis=1).reshape(-1, 3, 3)
    d, on_edge, on_other = segment_rectangle_distance(starts, ends, other_c, other_r, half)
    d = d.reshape(m, 8)
    best = np.argmin(d, axis=1)
    pick = np.arange(m)
    on_edge, on_other = on_edge.reshape(m, 8, 3), on_other.reshape(m, 8, 3)
    of_a = (best < 4)[:, None]
    pa = np.where(of_a, on_edge[pick, best], on_other[pick, best])
    pb = np.where(of_a, on_other[pick, best], on_edge[pick, best])
    return d[pick, best], pa, pb
