"""Writing a run as an mp4 (imageio-ffmpeg) or gif (Pillow), or one frame as a PNG."""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.animation.draw import VideoScene
from quadmanip.analysis.animation.gif import (
    GIF_FPS,
    GIF_MAX_MB,
    GifPalette,
    GifWriter,
    choose_stride,
    estimate_bytes,
    gif_delay_cs,
)
from quadmanip.analysis.animation.options import (
    DEFAULT_FPS,
    check_format,
    check_positive,
    check_size,
    default_output,
    frame_samples,
    parse_agents,
)
from quadmanip.analysis.animation.run import open_run
from quadmanip.analysis.animation.scene import prepare_scene
from quadmanip.analysis.geometry import nice_bounds
from quadmanip.errors import QuadmanipInputError

__all__ = ["default_fps", "render_frame", "render_video"]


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


def default_fps(fmt: str) -> int:
    """The frame rate a format gets without ``--fps``: 30 for mp4, 25 (40 ms) for gif."""
    return GIF_FPS if fmt == "gif" else DEFAULT_FPS


def _check_max_mb(max_mb: float | None, fmt: str) -> float | None:
    """The size bound in bytes (None: unbounded) from ``--max-mb`` (None: the default)."""
    if max_mb is None:
        return GIF_MAX_MB * 1e6 if fmt == "gif" else None
    if not (isinstance(max_mb, (int, float)) and math.isfinite(max_mb) and max_mb >= 0):
        raise QuadmanipInputError(
            f"--max-mb {max_mb}: must be a size in MB, e.g. --max-mb 5 (0: no bound)"
        )
    if max_mb == 0:
        return None
    if fmt != "gif":
        raise QuadmanipInputError(
            f"--max-mb {max_mb:g}: only a gif is size-bounded (it drops frames); "
            "an mp4 is small already, or lower its --size"
        )
    return float(max_mb) * 1e6


class _TooBig(Exception):
    def __init__(self, size: int) -> None:
        self.size = size


def _write_gif(
    path: Path,
    scene: VideoScene,
    n: int,
    stride: int,
    delay_ms: int,
    palette: GifPalette,
    bar: Any,
) -> int:
    """Frames 0, stride, … < n into ``path``, each ``stride · delay_ms`` long; its bytes."""
    gif = GifWriter(path, stride * delay_ms, palette)
    try:
        for k in range(0, n, stride):
            gif.write(scene.render(k))
            bar.update(1)
    finally:
        gif.close()
    return path.stat().st_size


def render_video(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    fmt: str | None = None,
    *,
    speed: float = 1.0,
    agents: str | Sequence[int] | None = None,
    fps: float | None = None,
    spheres: bool = False,
    trails: bool = True,
    size: Sequence[int] | str | None = None,
    robot_scale: float | None = None,
    progress: bool = True,
    max_mb: float | None = None,
) -> Path:
    """Write an mp4 or gif of the run in ``run_dir``; return its path.

    ``fps`` defaults to :func:`default_fps`. A gif's frames last whole hundredths of a
    second (:func:`~quadmanip.analysis.animation.gif.gif_delay_cs`), and with ``max_mb``
    (default :data:`~quadmanip.analysis.animation.gif.GIF_MAX_MB` for gif; 0 for no bound)
    it keeps every k-th frame when the whole would be larger.
    """
    from quadmanip.io.results import atomic_output

    fmt = check_format(fmt, out)
    if fmt == "html":
        raise QuadmanipInputError("--format html: use quadmanip.analysis.viewer.write_viewer")
    speed = check_positive(speed, "--speed", "--speed 2")
    asked = None if fps is None else check_positive(fps, "--fps", "--fps 30")
    rate = float(default_fps(fmt) if asked is None else asked)
    width, height = check_size(size, fmt)
    budget = _check_max_mb(max_mb, fmt)
    if fmt == "gif":
        _need("PIL.GifImagePlugin", "gif", "pillow")
        delay_cs = gif_delay_cs(rate)
        if asked is not None and abs(100.0 / delay_cs - asked) > 1e-6 * asked:
            warnings.warn(
                f"--fps {asked:g}: a gif frame lasts whole hundredths of a second; wrote "
                f"{100 / delay_cs:.4g} fps ({10 * delay_cs} ms a frame) so it keeps the "
                "run's pace",
                stacklevel=2,
            )
        rate = 100.0 / delay_cs
    target = Path(out) if out is not None else default_output(run_dir, fmt)
    with open_run(run_dir) as run:
        chosen = parse_agents(agents, run.n_agents)
        times, samples = frame_samples(run.time, rate, speed)
        data = prepare_scene(run, samples, times, chosen, robot_scale, spheres, speed)
    scene = VideoScene(data, (width, height), spheres, trails)
    n = len(times)
    bar = _progress(n, progress, f"{fmt} {target.name}")
    try:
        if fmt == "mp4":
            with atomic_output(target) as tmp:
                _write_mp4(tmp, scene, n, rate, (width, height), bar)
        else:
            _gif(target, scene, n, delay_cs, budget, bar, rate)
    finally:
        bar.close()
        scene.fig.clear()
    return target


def _write_mp4(
    path: Path, scene: VideoScene, n: int, fps: float, size: tuple[int, int], bar: Any
) -> None:
    imageio_ffmpeg = _need("imageio_ffmpeg", "mp4", "imageio-ffmpeg")
    writer = imageio_ffmpeg.write_frames(
        str(path),
        size,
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


def _gif(
    target: Path,
    scene: VideoScene,
    n: int,
    delay_cs: int,
    budget: float | None,
    bar: Any,
    rate: float,
) -> None:
    """Write the gif, dropping frames (estimated first, checked after) to fit ``budget``."""
    from quadmanip.io.results import atomic_output

    palette = GifPalette(scene.render(n - 1).copy(), scene.data.colors)
    if budget is None:
        with atomic_output(target) as tmp:
            _write_gif(tmp, scene, n, 1, 10 * delay_cs, palette, bar)
        return
    stride, _ = choose_stride(scene.render, n, palette, budget)
    full = estimate_bytes(scene.render, n, 1, palette) if stride > 1 else 0.0
    for attempt in range(3):
        bar.reset(total=(n - 1) // stride + 1)
        try:
            with atomic_output(target) as tmp:
                written = _write_gif(tmp, scene, n, stride, 10 * delay_cs, palette, bar)
                if written > budget and stride < n - 1 and attempt < 2:
                    raise _TooBig(written)  # the estimate was low: drop more frames
            break
        except _TooBig as big:
            full = full or float(big.size)
            stride = min(n - 1, max(stride + 1, math.ceil(stride * big.size / budget * 1.05)))
    if stride > 1:
        warnings.warn(
            f"gif: all {n} frames at {rate:.4g} fps would be about {full / 1e6:.1f} MB, over "
            f"--max-mb {budget / 1e6:g}; kept 1 frame in {stride} ({rate / stride:.3g} fps, "
            f"{stride * 10 * delay_cs} ms each). For smoother motion lower --size or raise "
            "--speed; --max-mb 0 removes the bound",
            stacklevel=3,
        )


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

    width, height = check_size(size, "mp4")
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
    scene = VideoScene(data, (width, height), spheres, trails, title, clip=fit == "frame")
    try:
        frame = scene.render(len(times) - 1)
        with atomic_output(out) as tmp:
            Image.fromarray(np.ascontiguousarray(frame[..., :3])).save(tmp, format="PNG")
    finally:
        scene.fig.clear()
    return Path(out)
