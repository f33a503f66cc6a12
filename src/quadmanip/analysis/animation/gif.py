"""GIF output: whole-centisecond frame delays, one palette, changed rectangles, a size bound.

A GIF stores each frame's delay in hundredths of a second, so only rates of 100/n fps
(50, 33.3, 25, 20, 16.7, …) keep an even pace: :func:`gif_delay_cs` picks the nearest of
those not above the requested rate, and every frame then lasts exactly that long, so the
file plays as long as the run (÷ speed) to within one frame.

Size: after the first frame only the rectangle that changed is stored, and inside it the
pixels that did not change are transparent (long runs of one index, which LZW packs
well), with one palette of :data:`GIF_COLORS` colours for the whole file. Before writing,
:func:`estimate_bytes` encodes a few frame pairs spread over the run to predict the size;
above the bound (``--max-mb``) :func:`choose_stride` keeps every k-th frame, each lasting
k times as long.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.animation.defaults import GIF_COLORS, GIF_FPS, GIF_MAX_MB

MIN_DELAY_CS = 2  # browsers slow down shorter delays (0 and 10 ms) to 100 ms
PROBES = 12  # frame pairs encoded to estimate a gif's size

__all__ = [
    "GIF_COLORS",
    "GIF_FPS",
    "GIF_MAX_MB",
    "GifPalette",
    "GifWriter",
    "choose_stride",
    "estimate_bytes",
    "gif_delay_cs",
]


def gif_delay_cs(fps: float) -> int:
    """Hundredths of a second per frame for ``fps``: the nearest 100/n rate not above it."""
    return max(MIN_DELAY_CS, math.ceil(100.0 / fps - 1e-9))


class GifPalette:
    """One palette for the whole file, from a frame plus swatches of the agent colours.

    ``n_colors - 1`` colours are drawn from the picture; index :attr:`transparent`, one
    past them, marks the pixels of a frame that did not change.
    """

    def __init__(self, frame: np.ndarray, colors: np.ndarray, n_colors: int = GIF_COLORS):
        from PIL import Image

        self.Image = Image
        # Large swatches of the exact agent colours, black and white, so median cut keeps
        # those exact and spends the rest of the palette on the blends.
        rgb = np.ascontiguousarray(frame[..., :3])
        swatch_colors = np.vstack([np.asarray(colors)[:, :3], [[0, 0, 0], [1, 1, 1]]])
        swatch = np.repeat((255 * swatch_colors).round().astype(np.uint8), 8, axis=0)
        band = np.resize(swatch, (max(rgb.shape[0] // 3, 1), rgb.shape[1], 3))
        image = Image.fromarray(np.vstack([rgb, band]))
        self.palette = image.quantize(colors=n_colors - 1, method=Image.Quantize.MEDIANCUT)
        colours = self.palette.getpalette() or []
        self.transparent = len(colours) // 3  # never produced by quantize()
        self.colours = colours + [255, 0, 255]  # the transparent slot's colour is not shown

    def image(self, index: np.ndarray) -> Any:
        """A palette image of ``index`` (H, W) uint8 with this palette."""
        im = self.Image.fromarray(np.ascontiguousarray(index, dtype=np.uint8), mode="P")
        im.putpalette(self.colours)
        return im

    def index(self, frame: np.ndarray) -> np.ndarray:
        """An RGB(A) frame as (H, W) palette indices (no dithering: it flickers and bloats)."""
        rgb = self.Image.fromarray(np.ascontiguousarray(frame[..., :3]))
        return np.asarray(rgb.quantize(palette=self.palette, dither=self.Image.Dither.NONE))


def _changed(
    previous: np.ndarray, current: np.ndarray, palette: GifPalette
) -> tuple[Any, tuple[int, int]] | None:
    """(the changed rectangle, unchanged pixels transparent; its offset), or None."""
    changed = current != previous
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    if rows.size == 0:
        return None
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    box = np.where(changed[r0:r1, c0:c1], current[r0:r1, c0:c1], palette.transparent)
    return palette.image(box), (c0, r0)


def _encode(im: Any, offset: tuple[int, int], ms: int, transparency: int | None) -> list[bytes]:
    from PIL import GifImagePlugin

    extra = {} if transparency is None else {"transparency": transparency}
    return list(GifImagePlugin.getdata(im, offset, duration=ms, disposal=1, **extra))


class GifWriter:
    """Streams frames into a GIF file, every frame ``delay_ms`` long (identical ones merge)."""

    def __init__(self, path: Path | io.BytesIO, delay_ms: int, palette: GifPalette) -> None:
        self.delay_ms = int(delay_ms)
        self.palette = palette
        self.handle: Any = path if isinstance(path, io.BytesIO) else open(path, "wb")  # noqa: SIM115
        self.previous: np.ndarray | None = None
        self.pending: tuple[Any, tuple[int, int], int | None] | None = None
        self.pending_ms = 0
        self.frames = 0  # frames written, merged ones included

    def write(self, frame: np.ndarray) -> None:
        from PIL import GifImagePlugin

        index = self.palette.index(frame)
        self.frames += 1
        if self.previous is None:
            im = self.palette.image(index)
            header, _ = GifImagePlugin.getheader(im, None, {"loop": 0})
            for part in header:
                self.handle.write(part)
            self._queue((im, (0, 0), None))
        else:
            change = _changed(self.previous, index, self.palette)
            if change is None:  # identical: the last frame just lasts longer
                self.pending_ms += self.delay_ms
                return
            self._queue((*change, self.palette.transparent))
        self.previous = index

    def _queue(self, frame: tuple[Any, tuple[int, int], int | None]) -> None:
        self._flush()
        self.pending = frame
        self.pending_ms = self.delay_ms

    def _flush(self) -> None:
        if self.pending is None:
            return
        im, offset, transparency = self.pending
        for part in _encode(im, offset, self.pending_ms, transparency):
            self.handle.write(part)
        self.pending = None

    def close(self) -> None:
        try:
            self._flush()
            self.handle.write(b";")
        finally:
            if not isinstance(self.handle, io.BytesIO):
                self.handle.close()


def estimate_bytes(
    render: Callable[[int], np.ndarray],
    n_frames: int,
    stride: int,
    palette: GifPalette,
    probes: int = PROBES,
) -> float:
    """Predicted size of the gif of frames 0, stride, 2·stride, … < ``n_frames``.

    The first frame is encoded in full; every later one stores what changed since the
    one before, so ``probes`` such pairs spread over the run give the mean of the rest.
    """
    kept = (n_frames - 1) // stride + 1
    first_im = palette.image(palette.index(render(0)))
    first = sum(len(p) for p in _encode(first_im, (0, 0), 40, None))
    header = 100 + len(palette.colours)  # signature, screen, palette, loop extension
    if kept == 1:
        return float(first + header)
    js = np.unique(np.linspace(1, kept - 1, min(probes, kept - 1)).round().astype(int))
    sizes = []
    for j in js:
        before = palette.index(render(int(j - 1) * stride))
        change = _changed(before, palette.index(render(int(j) * stride)), palette)
        if change is None:
            sizes.append(0)
        else:
            sizes.append(sum(len(p) for p in _encode(*change, 40, palette.transparent)))
    return float(first + header + np.mean(sizes) * (kept - 1))


def choose_stride(
    render: Callable[[int], np.ndarray],
    n_frames: int,
    palette: GifPalette,
    budget: float,
    stride: int = 1,
) -> tuple[int, float]:
    """(the smallest stride found whose estimated gif fits ``budget`` bytes, its estimate).

    The bytes of a frame grow as frames are dropped (more changes between the kept
    ones), so each step re-estimates at the stride the last estimate asks for.
    """
    estimate = estimate_bytes(render, n_frames, stride, palette)
    for _ in range(8):
        if estimate <= budget or stride >= n_frames - 1:
            break
        stride = min(max(stride + 1, math.ceil(stride * estimate / budget)), max(n_frames - 1, 1))
        estimate = estimate_bytes(render, n_frames, stride, palette)
    return stride, estimate
