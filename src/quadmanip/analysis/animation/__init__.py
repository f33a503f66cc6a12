"""Animations of a finished run: mp4 (imageio-ffmpeg), gif (Pillow) and the HTML viewer.

``animate_run(DIR, "mp4")`` reads ``DIR/trajectories.nc`` (written by ``quadmanip run``)
and writes ``DIR/animation.mp4``. Each robot is drawn in 3-D as in the paper's Figs. 11-12
(:mod:`quadmanip.analysis.geometry`): the airframe with each rotor where its layout puts
it (the paper's '+', a hexarotor, …), the arm links and any carried plate, with the trail
of its path, optionally its detection (R) and safe (r) spheres, and a clock.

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

import importlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadmanip.analysis.animation.defaults import (
    DEFAULT_FPS,
    DEFAULT_SIZE,
    FORMATS,
    GIF_COLORS,
    GIF_FPS,
    GIF_MAX_MB,
)
from quadmanip.errors import QuadmanipInputError

if TYPE_CHECKING:  # what mypy and editors see; at run time each comes from _LAZY
    from quadmanip.analysis.animation.draw import DPI, POINTS_TRAIL_POINTS, VideoScene
    from quadmanip.analysis.animation.gif import gif_delay_cs
    from quadmanip.analysis.animation.options import (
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

#: Public name -> its submodule, imported on first access (PEP 562): every one needs NumPy,
#: which ``quadmanip --help`` (it shows :mod:`.defaults`) should not load.
_LAZY = {
    **dict.fromkeys(("DPI", "POINTS_TRAIL_POINTS", "VideoScene"), "draw"),
    "gif_delay_cs": "gif",
    **dict.fromkeys(
        (
            "check_format",
            "check_positive",
            "check_size",
            "default_output",
            "frame_samples",
            "parse_agents",
        ),
        "options",
    ),
    **dict.fromkeys(("RunData", "open_run", "option_run_dir"), "run"),
    **dict.fromkeys(
        (
            "POINTS_ABOVE",
            "SceneData",
            "agent_colors",
            "auto_robot_scale",
            "prepare_scene",
            "sane_mask",
            "sane_points",
            "sane_region",
        ),
        "scene",
    ),
    **dict.fromkeys(("default_fps", "render_frame", "render_video"), "video"),
}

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


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first access and cache the name here."""
    module = _LAZY.get(name)
    if module is None:  # a submodule not yet imported, or a typo
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def animate_run(
    run_dir: str | os.PathLike[str],
    fmt: str | None = "mp4",
    out: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Path:
    """Write ``run_dir``'s animation as mp4, gif or html (default ``run_dir/animation.FMT``)."""
    from quadmanip.analysis.animation.options import check_format
    from quadmanip.analysis.animation.video import render_video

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
