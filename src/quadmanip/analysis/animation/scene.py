"""What the renderers draw: frames × agents of robot skeletons in one fixed scene box."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadmanip.analysis.animation.options import check_positive
from quadmanip.analysis.animation.run import RunData
from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    Skeleton,
    nice_bounds,
    robot_for_scenario,
    robot_reach,
    skeleton,
)
from quadmanip.errors import QuadmanipInputError

POINTS_ABOVE = 200  # more agents than this are drawn as dots
ROBOT_SCREEN_FRACTION = 0.1  # auto robot scale: a robot spans about this much of the box

__all__ = [
    "POINTS_ABOVE",
    "SceneData",
    "agent_colors",
    "auto_robot_scale",
    "prepare_scene",
    "sane_mask",
    "sane_points",
    "sane_region",
]


def sane_region(centres: np.ndarray, factor: float = 100.0) -> tuple[np.ndarray, float]:
    """(middle, radius) of the region a scene box should hold for centres (F, A, 3).

    A diverged run ends with huge coordinates; a box around them would shrink the rest
    of the run to a dot. The region is the first frame's middle and ``factor`` times (its
    extent + 10 m): whatever flies farther is left out of the box.
    """
    arr = np.asarray(centres, dtype=float)
    pts = arr.reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    first = arr[0][np.all(np.isfinite(arr[0]), axis=1)] if arr.size else pts
    if first.size == 0:
        first = pts
    if first.size == 0:
        return np.zeros(3), math.inf
    middle = np.median(first, axis=0)
    return middle, factor * (float(np.ptp(first, axis=0).max()) + 10.0)


def sane_mask(points: np.ndarray, region: tuple[np.ndarray, float]) -> np.ndarray:
    """Which points (..., 3) are finite and inside ``region`` (see :func:`sane_region`)."""
    middle, radius = region
    pts = np.asarray(points, dtype=float)
    with np.errstate(invalid="ignore"):
        inside = np.linalg.norm(pts - middle, axis=-1) <= radius
    return inside & np.all(np.isfinite(pts), axis=-1)


def sane_points(centres: np.ndarray) -> np.ndarray:
    """The centres (F, A, 3) a scene box should hold, as (k, 3); see :func:`sane_region`."""
    pts = np.asarray(centres, dtype=float).reshape(-1, 3)
    keep = sane_mask(pts, sane_region(centres))
    return pts[keep] if keep.any() else pts[np.all(np.isfinite(pts), axis=1)]


def auto_robot_scale(span: float, reach: float) -> float:
    """How much larger than life to draw robots so each spans ~10 % of the scene (≥ 1)."""
    if reach <= 0 or not math.isfinite(span):
        return 1.0
    want = ROBOT_SCREEN_FRACTION * span / reach
    if want < 1.5:
        return 1.0
    for nice in (1000, 500, 200, 100, 50, 20, 10, 5, 3, 2):
        if want >= nice:
            return float(nice)
    return 1.0


def agent_colors(n_total: int, agents: np.ndarray) -> np.ndarray:
    """(len(agents), 4) RGBA: each agent keeps the colour the static figures give it."""
    from quadmanip.analysis.figures import series_colors

    return np.asarray(series_colors(n_total), dtype=float)[np.asarray(agents)]


# ----------------------------------------------------------------- the scene
@dataclass
class SceneData:
    """What the renderers draw: frames × agents, already in world coordinates."""

    times: np.ndarray  # (F,) run time of each frame
    agents: np.ndarray  # (A,) 0-based agent indices
    n_total: int
    centres: np.ndarray  # (F, A, 3)
    skeleton: Skeleton | None  # (F, A, ...) scaled, or None when drawn as dots
    colors: np.ndarray  # (A, 4)
    lo: np.ndarray  # (3,) scene box
    hi: np.ndarray
    robot_scale: float
    auto_scale: float  # what auto_robot_scale picks for this scene
    reach: float  # robot_reach of the spec, unscaled (0 for dots)
    rotor_radius: float  # scaled
    detection_radius: float
    safe_distance: float
    name: str
    status: str
    speed: float
    clip: bool = False  # some centres fly far off the box (a diverged run): clip trails

    @property
    def points_mode(self) -> bool:
        return self.skeleton is None


def prepare_scene(
    run: RunData,
    samples: np.ndarray,
    times: np.ndarray,
    agents: np.ndarray,
    robot_scale: float | None = None,
    spheres: bool = False,
    speed: float = 1.0,
    points: bool | None = None,
) -> SceneData:
    """Read the frames' coordinates and turn them into robot skeletons and a scene box."""
    points = len(agents) > POINTS_ABOVE if points is None else points
    centres = run.positions(samples, agents)
    sk = None
    scale, auto, rotor_radius, reach = 1.0, 1.0, 0.0, 0.0
    if not points:
        robot = robot_for_scenario(run.scenario)
        if robot.n_dof != run.n_dof:
            raise QuadmanipInputError(
                f"animate DIR: {run.path}'s q has {run.n_dof} coordinates but its robot "
                f"preset has {robot.n_dof}; was the run written by another version?"
            )
        spec = robot.spec
        reach = robot_reach(spec)
        lo, hi = nice_bounds(sane_points(centres), pad=0.04)
        auto = auto_robot_scale(float((hi - lo).max()), reach)
        if robot_scale is None:
            scale = auto
        else:
            scale = check_positive(robot_scale, "--robot-scale", "--robot-scale 2")
        sk = skeleton(robot, run.q(samples, agents)).scaled(scale)
        rotor_radius = scale * ROTOR_RADIUS_FRACTION * float(spec.quadrotor.arm_length)
    margin = scale * reach
    if spheres:
        margin = max(margin, run.safe_distance)
    lo, hi = nice_bounds(sane_points(centres), pad=0.04, margin=margin)
    finite = np.all(np.isfinite(centres), axis=-1)
    flown_off = bool((finite & ~sane_mask(centres, sane_region(centres))).any())
    return SceneData(
        times=np.asarray(times, dtype=float),
        agents=np.asarray(agents),
        n_total=run.n_agents,
        centres=centres,
        skeleton=sk,
        colors=agent_colors(run.n_agents, agents),
        lo=lo,
        hi=hi,
        robot_scale=scale,
        auto_scale=auto,
        reach=reach,
        rotor_radius=rotor_radius,
        detection_radius=run.detection_radius,
        safe_distance=run.safe_distance,
        name=run.name,
        status=run.status,
        speed=speed,
        clip=flown_off,
    )
