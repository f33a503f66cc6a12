"""Animations of a finished run: mp4 (imageio-ffmpeg), gif (Pillow) and the HTML viewer.

``animate_run(DIR, "mp4")`` reads ``DIR/trajectories.nc`` (written by ``quadmanip run``)
and writes ``DIR/animation.mp4``. Each robot is drawn in 3-D as in the paper's Figs. 11-12
(:mod:`quadmanip.analysis.geometry`): the '+' frame with its four rotors, the arm links
and any carried plate, with the trail of its path, optionally its detection (R) and safe
(r) spheres, and a clock.

Speed: the figure is drawn once; every frame only restores the saved background, moves
the few collections that make the robots (one per kind of part, for all agents together)
and redraws those (blitting), and the Agg buffer goes straight to ffmpeg's pipe, which
encodes on another core. Frames sample the log at the nearest logged time: video time
``k / fps`` shows run time ``t0 + k · speed / fps``.

Large teams: above :data:`POINTS_ABOVE` agents each agent is a dot and trails are
subsampled to :data:`POINTS_TRAIL_POINTS` points. The HTML viewer has its own rules
(:mod:`quadmanip.analysis.viewer`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    Skeleton,
    nice_bounds,
    robot_for_scenario,
    robot_reach,
    rotor_rings,
    scenario_get,
    skeleton,
    sphere_wireframe,
)
from quadmanip.errors import QuadmanipInputError

FORMATS = ("mp4", "gif", "html")
DEFAULT_FPS = 30
DEFAULT_SIZE = {"mp4": (960, 720), "gif": (640, 480)}
DPI = 100
POINTS_ABOVE = 200  # more agents than this are drawn as dots
POINTS_TRAIL_POINTS = 50  # trail points per agent when drawn as dots
MAX_TRAIL_POINTS = 2000  # trail points per agent otherwise
ROBOT_SCREEN_FRACTION = 0.1  # auto robot scale: a robot spans about this much of the box
MAX_LEGEND_AGENTS = 12
RING_POINTS = 12
GIF_COLORS = 128

__all__ = [
    "DEFAULT_FPS",
    "FORMATS",
    "RunData",
    "SceneData",
    "animate_run",
    "auto_robot_scale",
    "default_output",
    "frame_samples",
    "open_run",
    "parse_agents",
    "prepare_scene",
    "render_frame",
    "render_video",
]


# ----------------------------------------------------------------- reading a run
@dataclass
class RunData:
    """A run folder opened lazily: ``time`` is loaded, everything else on demand."""

    path: Path
    dataset: Any  # xarray.Dataset, lazily loaded
    time: np.ndarray  # (T,)
    scenario: Any  # the Scenario as a dict (from scenario_json), or None
    name: str
    status: str
    detection_radius: float
    safe_distance: float
    n_agents: int
    n_dof: int

    def q(self, samples: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """(len(samples), len(agents), n_dof) coordinates at the given sample indices."""
        return _take(self.dataset["q"], samples, agents)

    def positions(self, samples: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """(len(samples), len(agents), 3) quadrotor centres."""
        return _take(self.dataset["q"], samples, agents, dof=slice(0, 3))


def _take(var: Any, samples: np.ndarray, agents: np.ndarray, dof: Any = None) -> np.ndarray:
    """Read var[samples, agents(, dof)] without loading the whole variable."""
    samples = np.asarray(samples, dtype=np.int64)
    agents = np.asarray(agents, dtype=np.int64)
    sel: dict[str, Any] = {"time": samples, "agent": agents}
    if dof is not None:
        sel["dof"] = dof
    if agents.size == var.sizes["agent"] and np.array_equal(agents, np.arange(agents.size)):
        del sel["agent"]  # all agents: plain slicing reads faster
    return np.asarray(var.isel(sel).values, dtype=float)


def _option_run_dir(run_dir: str | os.PathLike[str]) -> Path:
    from quadmanip.io.results import TRAJECTORIES_NAME

    path = Path(run_dir)
    hint = "pass the folder that `quadmanip run NAME --out DIR` wrote"
    if not path.exists():
        raise QuadmanipInputError(f"animate DIR: {path} does not exist; {hint}")
    if not path.is_dir():
        raise QuadmanipInputError(f"animate DIR: {path} is a file, not a run folder; {hint}")
    if not (path / TRAJECTORIES_NAME).is_file():
        raise QuadmanipInputError(
            f"animate DIR: {path} holds no {TRAJECTORIES_NAME}, so it is not a run folder; {hint}"
        )
    return path


@contextlib.contextmanager
def open_run(run_dir: str | os.PathLike[str]) -> Iterator[RunData]:
    """Open ``run_dir``'s trajectories.nc lazily (closed when the block ends)."""
    import xarray as xr

    from quadmanip.io.results import TRAJECTORIES_NAME, netcdf_engine

    path = _option_run_dir(run_dir)
    file = path / TRAJECTORIES_NAME
    try:
        ds = xr.open_dataset(file, engine=netcdf_engine())
    except (OSError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise QuadmanipInputError(
            f"animate DIR: {file} cannot be read ({first}); run `quadmanip run` again"
        ) from None
    try:
        if "q" not in ds or set(ds["q"].dims) != {"time", "agent", "dof"}:
            raise QuadmanipInputError(
                f"animate DIR: {file} has no q(time, agent, dof); is it a quadmanip run?"
            )
        time = np.asarray(ds["time"].values, dtype=float)
        if time.size == 0:
            raise QuadmanipInputError(
                f"animate DIR: {file} holds no samples; run the scenario for longer"
            )
        attrs = ds.attrs
        try:
            scenario = json.loads(attrs.get("scenario_json", "null"))
        except (TypeError, ValueError):
            scenario = None
        name = str(attrs.get("scenario_name") or scenario_get(scenario, "name", default=""))
        radius = attrs.get(
            "detection_radius", scenario_get(scenario, "avoidance", "detection_radius", default=0)
        )
        safe = attrs.get(
            "safe_distance", scenario_get(scenario, "avoidance", "safe_distance", default=0)
        )
        yield RunData(
            path=path,
            dataset=ds,
            time=time,
            scenario=scenario,
            name=name or path.name,
            status=str(attrs.get("status", "")),
            detection_radius=float(radius),
            safe_distance=float(safe),
            n_agents=int(ds.sizes["agent"]),
            n_dof=int(ds.sizes["dof"]),
        )
    finally:
        ds.close()


# ----------------------------------------------------------------- options
def parse_agents(agents: str | Sequence[int] | None, n_agents: int) -> np.ndarray:
    """0-based indices of the agents to draw, from 1-based ``"1,3"`` / ``"2-4"`` / [1, 3]."""
    if agents is None or (isinstance(agents, str) and not agents.strip()):
        return np.arange(n_agents)
    example = "e.g. --agents 1,3" if n_agents >= 3 else "e.g. --agents 1"
    picked: list[int] = []
    if isinstance(agents, str):
        for part in agents.split(","):
            part = part.strip()
            lo_s, dash, hi_s = part.partition("-")
            try:
                lo = int(lo_s)
                hi = int(hi_s) if dash else lo
            except ValueError:
                raise QuadmanipInputError(
                    f"--agents {agents}: {part!r} is not an agent number; give 1-based "
                    f"numbers or ranges, {example}"
                ) from None
            if hi < lo:
                raise QuadmanipInputError(
                    f"--agents {agents}: range {part!r} runs backwards; write {hi}-{lo}"
                )
            picked.extend(range(lo, hi + 1))
    else:
        picked = [int(a) for a in agents]
    bad = [a for a in picked if not 1 <= a <= n_agents]
    if bad:
        raise QuadmanipInputError(
            f"--agents: no agent {bad[0]} in this run, which has agents 1 to {n_agents} "
            f"(numbered from 1 as in the paper); {example}"
        )
    if not picked:
        raise QuadmanipInputError(f"--agents: no agent picked; {example}")
    return np.array(sorted(set(picked)), dtype=np.int64) - 1


def _check_positive(value: float, option: str, example: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise QuadmanipInputError(f"{option} {value}: must be a positive number, e.g. {example}")
    return float(value)


def _check_format(fmt: str | None, out: str | os.PathLike[str] | None) -> str:
    if fmt is None:
        suffix = Path(out).suffix.lower().lstrip(".") if out is not None else ""
        fmt = suffix if suffix in FORMATS else "mp4"
    fmt = str(fmt).lower().lstrip(".")
    if fmt not in FORMATS:
        raise QuadmanipInputError(f"--format {fmt}: unknown; choose one of {', '.join(FORMATS)}")
    if out is not None:
        suffix = Path(out).suffix.lower().lstrip(".")
        if suffix != fmt:
            other = f" or pass --format {suffix}" if suffix in FORMATS else ""
            raise QuadmanipInputError(
                f"--out {out}: --format {fmt} writes a .{fmt} file; name it *.{fmt}{other}"
            )
    return fmt


def _check_size(size: Sequence[int] | str | None, fmt: str) -> tuple[int, int]:
    if size is None:
        return DEFAULT_SIZE.get(fmt, DEFAULT_SIZE["mp4"])
    if isinstance(size, str):
        w_s, _, h_s = size.lower().partition("x")
        try:
            size = (int(w_s), int(h_s))
        except ValueError:
            raise QuadmanipInputError(
                f"--size {size}: expected WIDTHxHEIGHT in pixels, e.g. --size 960x720"
            ) from None
    w, h = (int(v) for v in size)
    if not (64 <= w <= 4096 and 64 <= h <= 4096):
        raise QuadmanipInputError(
            f"--size {w}x{h}: each side must be 64 to 4096 pixels, e.g. --size 960x720"
        )
    return w - w % 16, h - h % 16  # whole macroblocks: ffmpeg would otherwise resize


def default_output(run_dir: str | os.PathLike[str], fmt: str) -> Path:
    return Path(run_dir) / f"animation.{fmt}"


def frame_samples(
    time: np.ndarray, fps: float, speed: float, max_frames: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(frame times, index of the nearest logged sample of each) for ``fps`` at ``speed``.

    Frame k shows run time t0 + k · speed / fps up to the last sample; with ``max_frames``
    the step grows so no more than that many frames are made.
    """
    time = np.asarray(time, dtype=float)
    t0, t1 = float(time[0]), float(time[-1])
    step = speed / fps
    n = int(math.floor((t1 - t0) / step + 1e-9)) + 1
    if max_frames is not None and n > max_frames:
        n = max(int(max_frames), 1)
        step = (t1 - t0) / max(n - 1, 1)
    times = t0 + step * np.arange(n)
    idx = np.clip(np.searchsorted(time, times), 1, max(time.size - 1, 1))
    if time.size == 1:
        return times[:1], np.zeros(1, dtype=np.int64)
    before = np.abs(times - time[idx - 1]) <= np.abs(time[idx] - times)
    idx = np.where(before, idx - 1, idx)
    return times, idx.astype(np.int64)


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
    from quadmanip.analysis.figures import _colors

    return np.asarray(_colors(n_total), dtype=float)[np.asarray(agents)]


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
            scale = _check_positive(robot_scale, "--robot-scale", "--robot-scale 2")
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


class _VideoScene:
    """A 3-D Agg figure drawn once; :meth:`render` moves the robots and blits them."""

    def __init__(
        self,
        data: SceneData,
        size: tuple[int, int],
        spheres: bool,
        trails: bool,
        title: str | None = None,
        clip: bool = False,
    ):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.ticker import MaxNLocator
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        self.data = data
        self.trails = trails
        clip = clip or data.clip
        self.spheres = spheres and data.detection_radius + data.safe_distance > 0
        w, h = size
        fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        ax: Any = fig.add_axes((0.0, 0.0, 1.0, 0.92), projection="3d")
        self.ax = ax
        lo, hi = data.lo, data.hi
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(float(v) for v in (hi - lo)), zoom=1.1)
        ax.view_init(elev=28.0, azim=-60.0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(5))
        small = max(6.0, 9.0 * h / 720)
        ax.tick_params(labelsize=small)
        ax.set_xlabel("x [m]", fontsize=small)
        ax.set_ylabel("y [m]", fontsize=small)
        ax.set_zlabel("z [m]", fontsize=small)
        if title is None:
            title = data.name + (f"  ({data.status})" if data.status else "")
        fig.text(0.5, 0.965, title, ha="center", va="center", fontsize=small + 3)
        notes = []
        if data.robot_scale != 1.0:
            notes.append(f"robots drawn ×{data.robot_scale:g}")
        if len(data.agents) < data.n_total:
            notes.append(f"{len(data.agents)} of {data.n_total} agents")
        if self.spheres:
            notes.append(f"spheres: R = {data.detection_radius:g} m, r = {data.safe_distance:g} m")
        if notes:
            fig.text(0.99, 0.015, "   ".join(notes), ha="right", va="bottom", fontsize=small)
        n = len(data.agents)
        if n <= MAX_LEGEND_AGENTS:
            handles = [
                Line2D([], [], color=data.colors[i], lw=3, label=f"agent {a + 1}")
                for i, a in enumerate(data.agents)
            ]
            ax.legend(
                handles=handles, loc="upper left", fontsize=small, ncol=min(n, 4), frameon=False
            )
        self.clock = fig.text(
            0.01,
            0.015,
            "",
            ha="left",
            va="bottom",
            family="monospace",
            fontsize=small + 2,
            animated=True,
        )
        colors = data.colors
        self.artists: list[Any] = []

        def add(artist: Any) -> Any:
            artist.set_animated(True)
            ax.add_collection3d(artist)
            self.artists.append(artist)
            return artist

        empty = [np.zeros((2, 3))]
        self.trail = add(
            Line3DCollection(empty, colors=colors, linewidths=1.0, alpha=0.7, axlim_clip=clip)
        )
        if self.spheres:
            self.sphere_shapes = [
                sphere_wireframe(r, 32) for r in (data.detection_radius, data.safe_distance)
            ]
            self.sphere_lines = [
                add(Line3DCollection(empty, colors=[(0.45, 0.45, 0.45, 0.35)], linewidths=0.6)),
                add(Line3DCollection(empty, colors=[(0.85, 0.1, 0.1, 0.45)], linewidths=0.7)),
            ]
        if data.skeleton is None:
            c0 = data.centres[0]
            self.dots: Any = ax.scatter(
                c0[:, 0], c0[:, 1], c0[:, 2], c=colors, s=9.0, depthshade=False, linewidths=0
            )
            self.dots.set_animated(True)
            self.artists.append(self.dots)
        else:
            sk = data.skeleton
            self.links = add(
                Line3DCollection(empty, colors=colors, linewidths=3.5, capstyle="round")
            )
            self.plates = None
            if sk.plate is not None:
                face = colors.copy()
                face[:, 3] = 0.45
                self.plates = add(
                    Poly3DCollection(
                        [np.zeros((4, 3))] * n, facecolors=face, edgecolors="k", linewidths=0.6
                    )
                )
            self.frames = add(Line3DCollection(empty, colors="k", linewidths=1.6))
            self.rings = add(
                Line3DCollection(empty, colors=np.repeat(colors, 4, axis=0), linewidths=1.0)
            )
        max_trail = POINTS_TRAIL_POINTS if data.skeleton is None else MAX_TRAIL_POINTS
        self.trail_stride = max(1, math.ceil(len(data.times) / max_trail))
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(fig.bbox)

    def _update(self, k: int) -> None:
        d = self.data
        c = d.centres[k]
        if self.trails:
            upto = np.r_[np.arange(0, k, self.trail_stride), k]
            self.trail.set_segments(list(np.swapaxes(d.centres[upto], 0, 1)))
        else:
            self.trail.set_segments([])
        if self.spheres:
            for shape, lines in zip(self.sphere_shapes, self.sphere_lines, strict=True):
                rings = c[:, None, None, :] + shape[None]
                lines.set_segments(list(rings.reshape(-1, *shape.shape[1:])))
        if d.skeleton is None:
            self.dots.set_offsets(c[:, :2])
            self.dots.set_3d_properties(c[:, 2], "z")
            return
        sk = d.skeleton
        self.links.set_segments(list(sk.links[k]))
        if self.plates is not None and sk.plate is not None:
            self.plates.set_verts(list(sk.plate[k]))
        rotors = sk.rotors[k]
        self.frames.set_segments(list(np.concatenate([rotors[:, 0::2], rotors[:, 1::2]])))
        one = Skeleton(sk.centre[k], sk.ex[k], sk.ey[k], rotors, sk.links[k], None)
        rings = rotor_rings(one, d.rotor_radius, RING_POINTS)
        self.rings.set_segments(list(rings.reshape(-1, RING_POINTS + 1, 3)))

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as an (H, W, 4) uint8 view of the canvas (valid until the next call)."""
        self._update(k)
        self.canvas.restore_region(self.background)
        for artist in self.artists:
            if hasattr(artist, "do_3d_projection"):
                artist.do_3d_projection()
            self.ax.draw_artist(artist)
        d = self.data
        speed = f"   ×{d.speed:g}" if d.speed != 1.0 else ""
        self.clock.set_text(f"t = {d.times[k]:7.2f} s{speed}")
        self.fig.draw_artist(self.clock)
        return np.asarray(self.canvas.buffer_rgba())


# ----------------------------------------------------------------- writers
class _GifWriter:
    """Streams frames into a GIF with Pillow: one global palette, changed rectangles only."""

    def __init__(
        self, path: Path, fps: float, palette_frame: np.ndarray, colors: np.ndarray
    ) -> None:
        from PIL import Image

        self.Image = Image
        self.fps = fps
        # The palette: a full frame plus large swatches of the exact agent colours, so
        # median cut keeps those colours exact and spends the rest on the blends.
        frame = np.ascontiguousarray(palette_frame[..., :3])
        swatch_colors = np.vstack([colors[:, :3], [[0, 0, 0], [1, 1, 1]]])
        swatch = np.repeat((255 * swatch_colors).round().astype(np.uint8), 8, axis=0)
        band = np.resize(swatch, (frame.shape[0] // 3, frame.shape[1], 3))
        rgb = Image.fromarray(np.vstack([frame, band]))
        self.palette = rgb.quantize(colors=GIF_COLORS, method=Image.Quantize.MEDIANCUT)
        self.handle = open(path, "wb")  # noqa: SIM115 - closed in close()
        self.previous: np.ndarray | None = None
        self.pending: tuple[Any, tuple[int, int]] | None = None
        self.pending_ms = 0
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        from PIL import GifImagePlugin

        Image = self.Image
        rgb = Image.fromarray(np.ascontiguousarray(frame[..., :3]))
        im = rgb.quantize(palette=self.palette, dither=Image.Dither.NONE)
        idx = np.asarray(im)
        if self.previous is None:
            header, _ = GifImagePlugin.getheader(im.copy(), None, {"loop": 0})
            for part in header:
                self.handle.write(part)
            self._queue(im, (0, 0))
        else:
            changed = idx != self.previous
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(0))
            if rows.size == 0:  # identical: the last frame just lasts longer
                self.pending_ms += self._duration()
                self.frames += 1
                self.previous = idx
                return
            box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
            self._queue(im.crop(box), box[:2])
        self.previous = idx

    def _queue(self, im: Any, offset: tuple[int, int]) -> None:
        self._flush()
        self.pending = (im, offset)
        self.pending_ms = self._duration()
        self.frames += 1

    def _duration(self) -> int:
        """Frame ``self.frames``'s delay in ms: GIF counts centiseconds, so 30 fps alternates
        30 and 40 ms and keeps the clock; never under 20 ms (browsers slow those down)."""
        k = self.frames
        start = round(k * 100.0 / self.fps) * 10
        end = round((k + 1) * 100.0 / self.fps) * 10
        return max(20, end - start)

    def _flush(self) -> None:
        from PIL import GifImagePlugin

        if self.pending is None:
            return
        im, offset = self.pending
        for part in GifImagePlugin.getdata(im, offset, duration=self.pending_ms, disposal=1):
            self.handle.write(part)
        self.pending = None

    def close(self) -> None:
        try:
            self._flush()
            self.handle.write(b";")
        finally:
            self.handle.close()


def _need(module: str, fmt: str, package: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise QuadmanipInputError(
            f"--format {fmt}: needs {package}; pip install 'quadmanip[animate]'"
        ) from None


def _progress(total: int, enabled: bool, what: str) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, unit="frame", desc=what, disable=not enabled, dynamic_ncols=True, leave=False
    )


def render_video(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    fmt: str | None = None,
    *,
    speed: float = 1.0,
    agents: str | Sequence[int] | None = None,
    fps: float = DEFAULT_FPS,
    spheres: bool = False,
    trails: bool = True,
    size: Sequence[int] | str | None = None,
    robot_scale: float | None = None,
    progress: bool = True,
) -> Path:
    """Write an mp4 or gif of the run in ``run_dir``; return its path."""
    from quadmanip.io.results import atomic_output

    fmt = _check_format(fmt, out)
    if fmt == "html":
        raise QuadmanipInputError("--format html: use quadmanip.analysis.viewer.write_viewer")
    speed = _check_positive(speed, "--speed", "--speed 2")
    fps = _check_positive(fps, "--fps", "--fps 30")
    width, height = _check_size(size, fmt)
    if fmt == "gif":
        _need("PIL.GifImagePlugin", "gif", "pillow")
    target = Path(out) if out is not None else default_output(run_dir, fmt)
    with open_run(run_dir) as run:
        chosen = parse_agents(agents, run.n_agents)
        times, samples = frame_samples(run.time, fps, speed)
        data = prepare_scene(run, samples, times, chosen, robot_scale, spheres, speed)
    scene = _VideoScene(data, (width, height), spheres, trails)
    n = len(times)
    bar = _progress(n, progress, f"{fmt} {target.name}")
    try:
        with atomic_output(target) as tmp:
            if fmt == "mp4":
                imageio_ffmpeg = _need("imageio_ffmpeg", "mp4", "imageio-ffmpeg")

                writer = imageio_ffmpeg.write_frames(
                    str(tmp),
                    (width, height),
                    pix_fmt_in="rgba",
                    fps=fps,
                    codec="libx264",
                    quality=7,
                    macro_block_size=16,
                    ffmpeg_log_level="error",
                    output_params=["-preset", "veryfast", "-movflags", "+faststart"],
                )
                writer.send(None)
                try:
                    for k in range(n):
                        writer.send(scene.render(k))
                        bar.update(1)
                finally:
                    writer.close()
            else:
                gif = _GifWriter(tmp, fps, scene.render(n - 1).copy(), data.colors)
                try:
                    for k in range(n):
                        gif.write(scene.render(k))
                        bar.update(1)
                finally:
                    gif.close()
    finally:
        bar.close()
        scene.fig.clear()
    return target


def render_frame(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    time: float | None = None,
    *,
    agents: str | Sequence[int] | None = None,
    spheres: bool = False,
    trails: bool = True,
    size: Sequence[int] | str | None = None,
    robot_scale: float | None = None,
    fit: str = "run",
    title: str | None = None,
) -> Path:
    """One frame of the animation (at run ``time``, default the last sample) as a PNG.

    ``fit="run"`` keeps the animation's box around the whole run; ``fit="frame"`` zooms
    onto the robots at that time (trails are clipped to the box).
    """
    from PIL import Image

    from quadmanip.io.results import atomic_output

    width, height = _check_size(size, "mp4")
    with open_run(run_dir) as run:
        chosen = parse_agents(agents, run.n_agents)
        t = float(run.time[-1]) if time is None else float(time)
        if not run.time[0] <= t <= run.time[-1]:
            raise QuadmanipInputError(
                f"--time {t:g}: the run spans {run.time[0]:g} to {run.time[-1]:g} s"
            )
        # Every logged sample up to the one nearest t (for the trail), ending there.
        end = int(np.argmin(np.abs(run.time - t)))
        samples = np.arange(end + 1)
        times = run.time[samples]
        data = prepare_scene(run, samples, times, chosen, robot_scale, spheres)
    if fit not in ("run", "frame"):
        raise QuadmanipInputError(f"fit={fit!r}: choose 'run' or 'frame'")
    if fit == "frame":
        now = data.centres[-1] if data.skeleton is None else data.skeleton.points()[-1]
        data.lo, data.hi = nice_bounds(now, pad=0.12)
    scene = _VideoScene(data, (width, height), spheres, trails, title, clip=fit == "frame")
    try:
        frame = scene.render(len(times) - 1)
        with atomic_output(out) as tmp:
            Image.fromarray(np.ascontiguousarray(frame[..., :3])).save(tmp, format="PNG")
    finally:
        scene.fig.clear()
    return Path(out)


def animate_run(
    run_dir: str | os.PathLike[str],
    fmt: str | None = "mp4",
    out: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Path:
    """Write ``run_dir``'s animation as mp4, gif or html (default ``run_dir/animation.FMT``)."""
    fmt = _check_format(fmt, out)
    if fmt == "html":
        from quadmanip.analysis.viewer import write_viewer

        allowed = {"speed", "agents", "spheres", "trails", "robot_scale", "progress", "fps"}
        return write_viewer(run_dir, out, **{k: v for k, v in options.items() if k in allowed})
    return render_video(run_dir, out, fmt, **options)
