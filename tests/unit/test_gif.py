"""The gif writer: even whole-centisecond delays, exact frames back, the size estimate.

Frames are synthetic: coloured squares that move across a light background (as robots
over the 3-D axes), with some frames repeated so the writer merges them.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from quadmanip.analysis.animation.gif import (
    GifPalette,
    GifWriter,
    choose_stride,
    estimate_bytes,
    gif_delay_cs,
)

COLORS = np.array([[0.12, 0.47, 0.71, 1.0], [1.0, 0.5, 0.05, 1.0], [0.17, 0.63, 0.17, 1.0]])


def frame(k: int, h: int = 48, w: int = 64) -> np.ndarray:
    """RGBA uint8: three squares moving right by k pixels, on a light grey background."""
    out = np.full((h, w, 4), 245, dtype=np.uint8)
    for i, color in enumerate(COLORS):
        x, y = (3 * k + 10 * i) % (w - 8), 5 + 14 * i
        out[y : y + 8, x : x + 8, :3] = (255 * color[:3]).astype(np.uint8)
        out[y + 3, : x + 1, :3] = 90  # its trail so far
    return out


def decode(data: bytes) -> tuple[list[np.ndarray], list[int]]:
    """The composited RGB frames and their delays in ms, as a viewer shows them."""
    frames, delays = [], []
    with Image.open(io.BytesIO(data)) as im:
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
            delays.append(im.info["duration"])
    return frames, delays


def write(frames: list[np.ndarray], delay_ms: int, palette: GifPalette) -> bytes:
    buffer = io.BytesIO()
    gif = GifWriter(buffer, delay_ms, palette)
    for f in frames:
        gif.write(f)
    gif.close()
    return buffer.getvalue()


@pytest.mark.parametrize(
    ("fps", "cs"), [(25, 4), (30, 4), (100 / 3, 3), (50, 2), (60, 2), (20, 5), (10, 10), (7, 15)]
)
def test_gif_delay_is_whole_centiseconds_not_faster_than_asked(fps: float, cs: int) -> None:
    assert gif_delay_cs(fps) == cs
    assert 100.0 / cs <= fps + 1e-9 or cs == 2  # 20 ms is the shortest browsers keep


def test_frames_come_back_exactly_with_even_delays() -> None:
    ks = [0, 1, 2, 2, 2, 3, 4, 5, 5, 6, 7, 8, 9, 10, 11]  # repeats merge into one frame
    frames = [frame(k) for k in ks]
    palette = GifPalette(frames[-1], COLORS, n_colors=32)
    data = write(frames, 40, palette)
    got, delays = decode(data)
    expected = [k for j, k in enumerate(ks) if j == 0 or k != ks[j - 1]]
    assert len(got) == len(expected)
    assert sum(delays) == 40 * len(frames)  # plays exactly as long as the frames given
    assert delays[2] == 3 * 40 and set(delays) == {40, 80, 120}
    colours = np.asarray(palette.colours, dtype=np.uint8).reshape(-1, 3)
    for k, picture in zip(expected, got, strict=True):
        np.testing.assert_array_equal(picture, colours[palette.index(frame(k))])
    # The agent colours are in the palette exactly, and transparency is never drawn.
    for color in COLORS:
        assert ((colours[: palette.transparent] == (255 * color[:3]).astype(int)).all(1)).any()
    assert palette.index(frame(3)).max() < palette.transparent


def test_size_estimate_and_stride() -> None:
    frames = [frame(k, 96, 128) for k in range(60)]
    palette = GifPalette(frames[-1], COLORS)
    actual = len(write(frames, 40, palette))
    estimate = estimate_bytes(lambda k: frames[k], len(frames), 1, palette)
    assert 0.7 * actual < estimate < 1.3 * actual
    stride, fitted = choose_stride(lambda k: frames[k], len(frames), palette, actual / 2.5)
    assert stride >= 2 and fitted <= actual / 2.5
    kept = frames[::stride]
    assert len(write(kept, 40 * stride, palette)) < actual / 2
    assert choose_stride(lambda k: frames[k], len(frames), palette, 10 * actual)[0] == 1
