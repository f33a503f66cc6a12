"""Animations of a finished run: mp4 (imageio-ffmpeg), gif (Pillow) and the HTML viewer.

``animate_run(DIR, "mp4")`` reads ``DIR/trajectories.nc`` (written by ``quadmanip run``)
and writes ``DIR/animation.mp4``. Each robot is drawn in 3-D as in the paper's Figs. 11-12
(:mod:`quadmanip.analysis.geometry`): the '+' frame with its four rotors, the arm links
and any carried plate, with the trail of its path, optionally its detection (R) and safe
(r) spheres, and a clock.

The package, by idea:

* :mod:`.run`: the run folder, opened lazily (:func:`open_run`, :class:`RunData`);
* :mod:`.options`: formats, sizes, ``--agents`` lists and frame sampling;
* :mod:`.scene`: robot skeletons and the scene box for every frame (:func:`prepare_scene`);
* :mod:`.draw`: the 3-D figure, drawn once and blitted per frame;
* :mod:`.gif`: whole-centisecond gif frames, one palette, the size bound (``--max-mb``);
* :mod:`.video`: :func:`render_video` (mp4, gif) and :func:`render_frame` (PNG).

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

import os
from pathlib import Path
from typing import Any

from quadmanip.analysis.animation.draw import DPI, POINTS_TRAIL_POINTS, VideoScene
from quadmanip.analysis.animation.gif import GIF_COLORS, GIF_FPS, GIF_MAX_MB, gif_delay_cs
from quadmanip.analysis.animation.options import (
    DEFAULT_FPS,
    DEFAULT_SIZE,
    FORMATS,
    check_format,
    check_positive,
    check_size,
    default_output,
    frame_samples,
    parse_agents,
)
from quadmanip.analysis.animation.run import RunData, open_run, option_run_dir
from quadmanip.analysis.animation.scene import (
    POINTS_ABOVE,
    SceneData,
    agent_colors,
    auto_robot_scale,
    prepare_scene,
    sane_mask,
    sane_points,
    sane_region,
)
from quadmanip.analysis.animation.video import default_fps, render_frame, render_video
from quadmanip.errors import QuadmanipInputError

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_SIZE",
    "DPI",
    "FORMATS",
    "GIF_COLORS",
    "GIF_FPS",
    "GIF_MAX_MB",
    "POINTS_ABOVE",
    "POINTS_TRAIL_POINTS",
    "RunData",
    "SceneData",
    "VideoScene",
    "agent_colors",
    "animate_run",
    "auto_robot_scale",
    "check_format",
    "check_positive",
    "check_size",
    "default_fps",
    "default_output",
    "frame_samples",
    "gif_delay_cs",
    "open_run",
    "option_run_dir",
    "parse_agents",
    "prepare_scene",
    "render_frame",
    "render_video",
    "sane_mask",
    "sane_points",
    "sane_region",
]


def animate_run(
    run_dir: str | os.PathLike[str],
    fmt: str | None = "mp4",
    out: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Path:
    """Write ``run_dir``'s animation as mp4, gif or html (default ``run_dir/animation.FMT``)."""
    fmt = check_format(fmt, out)
    if fmt == "html":
        from quadmanip.analysis.viewer import write_viewer

        if options.get("max_mb"):
            raise QuadmanipInputError(
                f"--max-mb {options['max_mb']:g}: only a gif is size-bounded; the html "
                "viewer decimates by its own rules (docs/animation.md)"
            )

        allowed = {"speed", "agents", "spheres", "trails", "robot_scale", "progress", "fps"}
        return write_viewer(run_dir, out, **{k: v for k, v in options.items() if k in allowed})
    return render_video(run_dir, out, fmt, **options)
