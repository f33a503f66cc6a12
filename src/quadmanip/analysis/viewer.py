"""An interactive 3-D viewer of a finished run as one self-contained HTML file.

The page (template and script in ``quadmanip/analysis/viewer/``) needs no network: its
3-D view is drawn by a small script on a 2-D canvas (no WebGL, no library), so it opens
from disk in any browser, headless ones included. It offers orbit, pan and zoom, play and
pause, a time slider, per-agent toggles, trails, the detection and safe spheres, and the
pair-distance plot beside the view with a cursor at the current time.

Data and decimation (so that even a 1000-agent run opens quickly):

* Frames: at most :data:`MAX_FRAMES` (600) evenly spaced in time, and fewer when
  frames × agents × points would exceed :data:`VALUE_BUDGET` (1.5 M numbers).
* Agents: more than :data:`POINTS_ABOVE` (200) are drawn as dots (1 point each instead
  of 12 for the paper's robot: centre, rotor hubs, arm chain, plate), with trails through
  at most :data:`POINTS_TRAIL_POINTS` samples; more than :data:`MAX_AGENTS` (5000) keep
  every k-th agent.
* Coordinates are quantised to uint16 over the scene's box (≈ span / 65535, 0.5 mm for a
  30 m scene) and stored base64, 2 bytes a number.
* The pair-distance plot uses at most :data:`MAX_PLOT_POINTS` times; with up to 5
  agents it shows every pair, otherwise the minimum over all pairs and the
  :data:`CLOSEST_PAIRS` pairs that came closest.
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.animation import (
    POINTS_ABOVE,
    RunData,
    check_format,
    check_positive,
    default_output,
    open_run,
    parse_agents,
    prepare_scene,
    sane_mask,
    sane_points,
    sane_region,
)
from quadmanip.analysis.clearance_viewer import closest_bodies_payload
from quadmanip.analysis.geometry import nice_bounds, scenario_get
from quadmanip.analysis.reference_viewer import reference_payload

MAX_FRAMES = 600
VALUE_BUDGET = 1_500_000
MAX_AGENTS = 5000
POINTS_TRAIL_POINTS = 50
MAX_PLOT_POINTS = 1000
MAX_PLOT_POINTS_LARGE = 300  # above POINTS_ABOVE agents
ALL_PAIRS_UP_TO = 5  # agents
CLOSEST_PAIRS = 8
MISSING = 65535  # the uint16 code of a point that is not drawn

__all__ = [
    "MAX_AGENTS",
    "MAX_FRAMES",
    "VALUE_BUDGET",
    "render_html",
    "viewer_payload",
    "write_viewer",
]


def _hex(rgba: np.ndarray) -> str:
    r, g, b = (int(round(255 * float(v))) for v in rgba[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def _even_samples(time: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(times, sample indices): ``n`` evenly spaced times, each at its nearest sample."""
    if n >= time.size:
        idx = np.arange(time.size)
        return time[idx], idx
    want = np.linspace(float(time[0]), float(time[-1]), n)
    idx = np.clip(np.searchsorted(time, want), 1, time.size - 1)
    idx = np.where(np.abs(want - time[idx - 1]) <= np.abs(time[idx] - want), idx - 1, idx)
    idx = np.unique(idx)
    return time[idx], idx


def _distance_series(run: RunData, agents: np.ndarray, colors: list[str]) -> dict[str, Any]:
    """The pair-distance plot's data: times and series of centre-to-centre distances."""
    from scipy.spatial.distance import pdist

    n = len(agents)
    if n < 2:
        return {"t": [], "series": [], "note": "one agent: no pairs"}
    limit = MAX_PLOT_POINTS if n <= POINTS_ABOVE else MAX_PLOT_POINTS_LARGE
    t, idx = _even_samples(run.time, limit)
    pos = run.positions(idx, agents)  # (P, n, 3)

    def y_max(values: list[np.ndarray]) -> float:
        """Top of the plot: the largest distance, ignoring a diverged run's blow-up."""
        v = np.concatenate([np.ravel(x) for x in values])
        v = v[np.isfinite(v)]
        start = np.concatenate([x[: max(1, len(x) // 50)] for x in values])
        start = start[np.isfinite(start)]
        cap = 100.0 * (float(start.max()) if start.size else 1.0) + 10.0
        v = v[v <= cap]
        return float(v.max()) if v.size else 1.0

    def rounded(v: np.ndarray) -> list[float | None]:
        return [None if not math.isfinite(x) else round(float(x), 4) for x in v]

    def pair(i: int, j: int) -> np.ndarray:
        return np.linalg.norm(pos[:, i] - pos[:, j], axis=-1)

    def label(i: int, j: int) -> str:
        a, b = int(agents[i]) + 1, int(agents[j]) + 1
        return f"d{a}{b}" if max(a, b) < 10 else f"d({a},{b})"

    pair_colors = [
        "#1f77b4",
        "#ff7f0e",
        "#2ca02c",
        "#d62728",
        "#9467bd",
        "#8c564b",
        "#e377c2",
        "#7f7f7f",
        "#bcbd22",
        "#17becf",
    ]
    series: list[dict[str, Any]] = []
    if n <= ALL_PAIRS_UP_TO:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        arrays = [pair(i, j) for i, j in pairs]
        for k, ((i, j), v) in enumerate(zip(pairs, arrays, strict=True)):
            series.append(
                {
                    "label": label(i, j),
                    "i": i,
                    "j": j,
                    "color": pair_colors[k % len(pair_colors)],
                    "v": rounded(v),
                }
            )
        return {"t": rounded(t), "series": series, "note": "", "yMax": y_max(arrays)}
    # Many agents: the minimum over pairs at each time, and the pairs that came closest.
    iu, ju = np.triu_indices(n, k=1)
    closest = np.full(iu.size, np.inf)
    minimum = np.empty(len(t))
    for k in range(len(t)):
        d = pdist(pos[k])
        d = np.where(np.isfinite(d), d, np.inf)
        minimum[k] = d.min()
        np.minimum(closest, d, out=closest)
    top = np.argsort(closest, kind="stable")[:CLOSEST_PAIRS]
    series.append(
        {"label": "min over pairs", "i": -1, "j": -1, "color": "#000000", "v": rounded(minimum)}
    )
    arrays = [minimum]
    for k, p in enumerate(top):
        i, j = int(iu[p]), int(ju[p])
        arrays.append(pair(i, j))
        series.append(
            {
                "label": label(i, j),
                "i": i,
                "j": j,
                "color": colors[i] if n <= 10 else pair_colors[k % len(pair_colors)],
                "v": rounded(arrays[-1]),
            }
        )
    note = f"the {len(top)} pairs that came closest and the minimum over all {iu.size} pairs"
    return {"t": rounded(t), "series": series, "note": note, "yMax": y_max(arrays)}


def rotor_basis(drawing: Any) -> dict[str, Any] | None:
    """How the page turns each rotor's ring into its disc from two drawn hubs.

    With b_i, b_j the two hubs (body frame) least parallel, B = [b_i, b_j, b_i × b_j]
    and each rotor's disc vectors u, v (body), the page computes the world u as
    [e_i, e_j, e_i × e_j] B⁻¹ u from the drawn hubs' offsets e from the centre (the same
    linear map as R_b). None when the hubs span no plane (then no rings are drawn).
    """
    hubs = np.asarray(drawing.hubs, dtype=float)
    n = len(hubs)
    iu, ju = np.triu_indices(n, 1)
    areas = np.linalg.norm(np.cross(hubs[iu], hubs[ju]), axis=-1)
    scale = float(np.abs(hubs).max(initial=0.0))
    if areas.size == 0 or areas.max() <= 1e-9 * max(scale, 1e-12) ** 2:
        return None
    best = int(np.argmax(areas))  # the first of the largest: the '+' takes rotors 1 and 2
    i, j = int(iu[best]), int(ju[best])
    frame = np.stack([hubs[i], hubs[j], np.cross(hubs[i], hubs[j])], axis=1)
    if drawing.discs is None:
        discs = np.broadcast_to(np.eye(3)[:2], (n, 2, 3))
    else:
        discs = np.asarray(drawing.discs, dtype=float)
    coords = np.linalg.solve(frame, discs.reshape(-1, 3).T).T.reshape(n, 6)
    return {"i": i, "j": j, "m": [[round(float(v), 9) for v in row] for row in coords]}


def viewer_payload(
    run_dir: str | os.PathLike[str],
    *,
    agents: str | Sequence[int] | None = None,
    speed: float = 1.0,
    spheres: bool = False,
    trails: bool = True,
    robot_scale: float | None = None,
    max_frames: int = MAX_FRAMES,
    progress: bool = False,
    fps: float | None = None,
) -> dict[str, Any]:
    """Everything the page shows, as a JSON-ready dict (see the module notes)."""
    speed = check_positive(speed, "--speed", "--speed 2")
    if fps is not None:
        check_positive(fps, "--fps", "--fps 30")  # the page plays at the browser's rate
    with open_run(run_dir) as run:
        chosen = parse_agents(agents, run.n_agents)
        notes: list[str] = []
        if len(chosen) > MAX_AGENTS:
            step = math.ceil(len(chosen) / MAX_AGENTS)
            chosen = chosen[::step]
            notes.append(f"Every {step}th agent is shown ({len(chosen)} of {run.n_agents}).")
        points = len(chosen) > POINTS_ABOVE
        k_points = 1 if points else 0  # fixed below from the skeleton
        basis: dict[str, Any] | None = None
        if not points:
            from quadmanip.analysis.geometry import robot_for_scenario, rotor_drawing

            robot = robot_for_scenario(run.scenario)
            plate = robot.spec.component is not None
            drawing = rotor_drawing(robot.spec)
            basis = rotor_basis(drawing)
            k_points = 1 + len(drawing.hubs) + (robot.n_joints + 1) + (4 if plate else 0)
        per_frame = len(chosen) * k_points * 3
        n_frames = int(min(max_frames, run.time.size, max(2, VALUE_BUDGET // per_frame)))
        times, samples = _even_samples(run.time, n_frames)
        if len(times) < run.time.size:
            notes.append(f"{len(times)} of {run.time.size} logged samples are shown.")
        if points:
            notes.append(f"More than {POINTS_ABOVE} agents: drawn as dots.")
        data = prepare_scene(
            run,
            samples,
            times,
            chosen,
            robot_scale=1.0,
            spheres=spheres,
            speed=speed,
            points=points,
        )
        colors = [_hex(c) for c in data.colors]
        distance = _distance_series(run, chosen, colors)
        closest = {} if points else closest_bodies_payload(run, samples, chosen)  # issue 13
        reference = reference_payload(run.scenario, times, float(run.time[-1]))  # issue 14
        scenario = run.scenario
        name, status, n_total = run.name, run.status, run.n_agents
        big_r, small_r = run.detection_radius, run.safe_distance
    if data.skeleton is None:
        pts = data.centres[:, :, None, :]
        layout: dict[str, Any] = {"rotors": -1, "links": -1, "nLinks": 0, "plate": -1}
        rotor_radius = 0.0
        scale = 1.0
        trail_stride = max(1, math.ceil(len(times) / POINTS_TRAIL_POINTS))
    else:
        sk = data.skeleton
        pts = sk.points()
        n_links, n_rotors = sk.links.shape[-2], sk.rotors.shape[-2]
        layout = {
            "rotors": 1,
            "nRotors": n_rotors,
            "arms": [list(arm) for arm in sk.arms],  # hub pairs, -1 the centre
            "rotorBasis": basis,
            "links": 1 + n_rotors,
            "nLinks": n_links,
            "plate": 1 + n_rotors + n_links if sk.plate is not None else -1,
        }
        rotor_radius = data.rotor_radius  # true size: the scene was prepared at scale 1
        scale = float(robot_scale) if robot_scale is not None else data.auto_scale
        scale = check_positive(scale, "--robot-scale", "--robot-scale 2")
        trail_stride = 1
    # uint16 over the box of the sane points; 65535 marks a point that is missing
    # (not finite, or flown far off in a diverged run).
    ok = sane_mask(pts, sane_region(data.centres))
    good = pts[ok]
    qlo = good.min(axis=0) if good.size else np.zeros(3)
    qhi = good.max(axis=0) if good.size else np.ones(3)
    qhi = np.where(qhi - qlo < 1e-9, qlo + 1e-9, qhi)
    with np.errstate(invalid="ignore"):
        scaled = np.round((pts - qlo) / (qhi - qlo) * (MISSING - 1)).clip(0, MISSING - 1)
    q16 = np.where(ok[..., None], np.nan_to_num(scaled), MISSING).astype("<u2")
    margin = data.reach * scale + (small_r if spheres else 0.0)
    lo, hi = nice_bounds(sane_points(data.centres), pad=0.04, margin=margin)
    description = scenario_get(scenario, "description", default="")
    return {
        "version": 1,
        "title": f"{name} — quadmanip run viewer",
        "name": name,
        "description": str(description or ""),
        "status": status,
        "nTotal": n_total,
        "times": [round(float(t), 4) for t in times],
        "agents": [int(a) + 1 for a in chosen],
        "colors": colors,
        "mode": "points" if data.skeleton is None else "full",
        "K": int(pts.shape[2]),
        "layout": layout,
        "qlo": [float(v) for v in qlo],
        "qhi": [float(v) for v in qhi],
        "points": base64.b64encode(q16.tobytes()).decode("ascii"),
        "box": {"lo": [float(v) for v in lo], "hi": [float(v) for v in hi]},
        "rotorRadius": rotor_radius,
        "robotScale": scale,
        "R": float(big_r),
        "r": float(small_r),
        "trailStride": int(trail_stride),
        "speed": float(speed),
        "spheres": bool(spheres),
        "trails": bool(trails),
        "distance": distance,
        "closest": closest,
        "reference": reference,
        "notes": notes,
    }


def _asset(name: str) -> str:
    return (resources.files("quadmanip.analysis") / "viewer" / name).read_text("utf-8")


def render_html(payload: dict[str, Any]) -> str:
    """The viewer page for a payload: template, style, script and data in one string."""
    import html

    from quadmanip.version import __version__

    data = json.dumps(payload, separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # never close the data's <script> early
    page = _asset("template.html")
    for key, value in (
        ("{{TITLE}}", html.escape(str(payload.get("title", "quadmanip")))),
        ("{{VERSION}}", html.escape(str(__version__))),
        ("/*{{STYLE}}*/", _asset("viewer.css")),
        ("/*{{SCRIPT}}*/", _asset("viewer.js").replace("</script", "<\\/script")),
        ("{{DATA}}", data),
    ):
        page = page.replace(key, value, 1)
    return page


def write_viewer(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Path:
    """Write the viewer of ``run_dir`` (default ``run_dir/animation.html``); return its path."""
    from quadmanip.io.results import atomic_write_text

    check_format("html", out)
    target = Path(out) if out is not None else default_output(run_dir, "html")
    page = render_html(viewer_payload(run_dir, **options))
    return atomic_write_text(target, page)
