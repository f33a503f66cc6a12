"""The animation options: formats, frame rates, sizes, agent lists and frame sampling."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from quadmanip.analysis.animation.defaults import DEFAULT_FPS, DEFAULT_SIZE, FORMATS
from quadmanip.errors import QuadmanipInputError

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_SIZE",
    "FORMATS",
    "check_format",
    "check_positive",
    "check_size",
    "default_output",
    "frame_samples",
    "parse_agents",
]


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


def check_positive(value: float, option: str, example: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise QuadmanipInputError(f"{option} {value}: must be a positive number, e.g. {example}")
    return float(value)


def check_format(fmt: str | None, out: str | os.PathLike[str] | None) -> str:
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


def check_size(size: Sequence[int] | str | None, fmt: str) -> tuple[int, int]:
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
