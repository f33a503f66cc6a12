"""The 3-D Agg figure of an animation, drawn once and blitted frame by frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadmanip.analysis.animation.scene import SceneData
from quadmanip.analysis.geometry import rotor_rings, sphere_wireframe

DPI = 100
POINTS_TRAIL_POINTS = 50  # trail points per agent when drawn as dots
MAX_TRAIL_POINTS = 2000  # trail points per agent otherwise
MAX_LEGEND_AGENTS = 12
RING_POINTS = 12

__all__ = ["DPI", "VideoScene"]


class VideoScene:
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
            n_rotors = sk.rotors.shape[-2]
            self.rings = add(
                Line3DCollection(empty, colors=np.repeat(colors, n_rotors, axis=0), linewidths=1.0)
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
        one = sk.take(k)  # the airframe's segments (the '+': rotor 1 to 3, 2 to 4) and rings
        self.frames.set_segments(list(one.frame().reshape(-1, 2, 3)))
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
