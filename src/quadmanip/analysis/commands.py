"""The ``quadmanip animate`` command (registered on the main parser by cli.build_parser)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from quadmanip.analysis.animation import DEFAULT_FPS, FORMATS, GIF_FPS, GIF_MAX_MB

__all__ = ["add_animate_command", "cmd_animate"]


def cmd_animate(args: argparse.Namespace) -> int:
    from quadmanip.analysis.animation import (
        animate_run,
        check_format,
        default_output,
        option_run_dir,
    )
    from quadmanip.io.results import check_out_file

    # Before rendering (minutes for a long run): DIR is a run, the output can be written.
    run_dir = option_run_dir(args.dir)
    fmt = check_format(args.format, args.out)
    check_out_file(Path(args.out) if args.out else default_output(run_dir, fmt))
    options: dict[str, Any] = {
        "speed": args.speed,
        "agents": args.agents,
        "fps": args.fps,
        "spheres": args.spheres,
        "trails": not args.no_trails,
        "robot_scale": args.robot_scale,
        "progress": not args.quiet,
    }
    if args.size is not None:
        options["size"] = args.size
    if args.max_mb is not None:
        options["max_mb"] = args.max_mb
    path = animate_run(args.dir, args.format, args.out, **options)
    print(f"wrote {path}")
    return 0


def add_animate_command(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``animate DIR --format mp4|gif|html …`` to the CLI's subparsers."""
    p = subparsers.add_parser(
        "animate",
        help="render a finished run as mp4, gif or an interactive HTML viewer",
        description="Render the run in DIR (written by `quadmanip run --out DIR`) as an mp4 "
        "or gif 3-D animation or as one self-contained HTML file with an interactive "
        "3-D viewer and the pair-distance plot.",
    )
    p.add_argument("dir", metavar="DIR", help="a run folder written by `quadmanip run`")
    p.add_argument(
        "--format",
        choices=FORMATS,
        default=None,
        help="mp4, gif or html (default: from --out's suffix, else mp4)",
    )
    p.add_argument("--out", metavar="FILE", help="output file (default DIR/animation.FORMAT)")
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="run seconds per video second (default 1; the viewer's initial speed)",
    )
    p.add_argument(
        "--agents",
        metavar="LIST",
        help="agents to draw, numbered from 1 as in the paper, e.g. 1,3 or 2-4",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=None,
        metavar="N",
        help=f"video frames per second (default {DEFAULT_FPS} for mp4, {GIF_FPS} for gif; a gif "
        "frame lasts whole hundredths of a second, so gif rates are 100/n: 50, 33.3, 25, 20, …)",
    )
    p.add_argument(
        "--spheres",
        action="store_true",
        help="draw each agent's detection (R) and safe (r) spheres",
    )
    p.add_argument("--no-trails", action="store_true", help="do not draw the paths")
    p.add_argument("--size", metavar="WxH", help="video size in pixels (mp4 960x720, gif 640x480)")
    p.add_argument(
        "--max-mb",
        type=float,
        metavar="MB",
        help=f"gif only: keep every k-th frame so the file stays under MB megabytes "
        f"(default {GIF_MAX_MB:g}; 0: no bound)",
    )
    p.add_argument(
        "--robot-scale",
        type=float,
        metavar="S",
        help="draw robots S times larger than life (default: automatic)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)
    return p
