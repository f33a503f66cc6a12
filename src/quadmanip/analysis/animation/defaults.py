"""The animation's defaults, as plain constants (no NumPy), so the command line's
``quadmanip animate --help`` shows them without importing the renderer."""

from __future__ import annotations

__all__ = ["DEFAULT_FPS", "DEFAULT_SIZE", "FORMATS", "GIF_COLORS", "GIF_FPS", "GIF_MAX_MB"]

FORMATS = ("mp4", "gif", "html")
DEFAULT_FPS = 30  # mp4; a gif's default is GIF_FPS
#: Video sizes without --size (a gif's is bounded by GIF_MAX_MB).
DEFAULT_SIZE = {"mp4": (960, 720), "gif": (640, 480)}
GIF_FPS = 25  # the default: 40 ms a frame
GIF_COLORS = 128
GIF_MAX_MB = 8.0  # the default bound on a gif's size, in MB (10^6 bytes)
