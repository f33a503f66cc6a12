"""Writing and reading one run's output folder.

``write_run`` produces, in ``out_dir``::

    trajectories.nc   every logged time series (xarray / netCDF4 via h5netcdf)
    figures/*.png     the paper's figures (quadmanip.analysis.figures)
    summary.json      quadmanip.analysis.metrics.summarize, written last

Every file goes to a temporary name in its own directory and is moved into place with
``os.replace``, so a reader never sees half a file, and ``summary.json`` appearing means the
folder is complete. A folder that already holds a run is refused unless ``overwrite``.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError

SUMMARY_NAME = "summary.json"
TRAJECTORIES_NAME = "trajectories.nc"
FIGURES_DIR = "figures"
#: Teams larger than this get no figures (they plot every agent and every pair).
FIGURES_MAX_AGENTS = 200
NETCDF_ENGINE = "h5netcdf"  # preferred; needs h5py (h5netcdf >= 1.8 no longer pulls it in)

__all__ = [
    "FIGURES_DIR",
    "SUMMARY_NAME",
    "TRAJECTORIES_NAME",
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_out_dir",
    "load_run",
    "load_summary",
    "netcdf_engine",
    "to_dataset",
    "write_run",
]


# ----------------------------------------------------------------- atomic files
@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The temporary file keeps ``path``'s suffix (so writers that look at the extension
    work) and is removed if the block raises. The parent directory is created.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Not tempfile.mkstemp: its 0600 mode would stick to the final file; this honours umask.
    while True:
        tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, os.replace)."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode(encoding))


# ----------------------------------------------------------------- dataset
def netcdf_engine() -> str:
    """``h5netcdf`` when h5py is installed, else ``netcdf4`` (same NETCDF4/HDF5 files)."""
    import importlib.util

    if importlib.util.find_spec("h5py") is not None:
        return NETCDF_ENGINE
    if importlib.util.find_spec("netCDF4") is not None:
        return "netcdf4"
    raise QuadmanipInputError(
        "trajectories.nc: writing netCDF needs h5py (pip install h5py) or netCDF4"
    )


def _scenario_dict(scenario: Any) -> Any:
    if scenario is None:
        return None
    if hasattr(scenario, "model_dump"):
        return scenario.model_dump(mode="json")
    return scenario


def _version() -> str:
    try:
        from quadmanip import __version__
    except ImportError:  # pragma: no cover
        return "unknown"
    return str(__version__)


def to_dataset(result: Any) -> Any:
    """The run as an :class:`xarray.Dataset`: dims time × agent × coordinate names.

    ``q`` and ``qd`` run over ``dof`` = x, y, z, phi, theta, psi, alpha1 … (xarray cannot
    name a dimension coordinate like the data variable ``q``); ``rotor`` is 1..4,
    ``joint`` alpha1 …, ``euler`` phi, theta, psi, and ``pair_distance`` is
    time × agent × agent2. Above ``metrics.DENSE_PAIRS_MAX`` agents ``pair_distance`` is
    replaced by ``min_pair_distance`` (time) and ``min_pair`` (time × pair), and the
    adjacency attribute by an edge list (``position_edges_json``).
    """
    import xarray as xr

    from quadmanip.analysis.metrics import DENSE_PAIRS_MAX, _plain, event_to_dict, pair_minimum

    time = np.asarray(result.time, dtype=float)
    q = np.asarray(result.q, dtype=float)
    n = q.shape[1]
    p = q.shape[2] - 6
    joints = [f"alpha{k + 1}" for k in range(p)]
    coords = {
        "time": ("time", time, {"units": "s"}),
        "agent": ("agent", np.arange(n, dtype=np.int64)),
        "agent2": ("agent2", np.arange(n, dtype=np.int64)),
        # The dimension of q and qd: a data variable and a coordinate cannot share "q".
        "dof": ("dof", np.array(["x", "y", "z", "phi", "theta", "psi", *joints], dtype=object)),
        "euler": ("euler", np.array(["phi", "theta", "psi"], dtype=object)),
        "rotor": ("rotor", np.arange(1, 5, dtype=np.int64)),
        "joint": ("joint", np.array(joints, dtype=object)),
    }
    data: dict[str, Any] = {
        "q": (("time", "agent", "dof"), q,
              {"long_name": "generalised coordinates", "units": "m (x,y,z), rad"}),
        "qd": (("time", "agent", "dof"), np.asarray(result.qd, dtype=float),
               {"long_name": "generalised velocities", "units": "m/s, rad/s"}),
        "euler_desired": (("time", "agent", "euler"),
                          np.asarray(result.euler_desired, dtype=float),
                          {"long_name": "desired roll, pitch, yaw", "units": "rad"}),
        "rotor_thrusts": (("time", "agent", "rotor"),
                          np.asarray(result.rotor_thrusts, dtype=float),
                          {"long_name": "rotor thrusts after limits", "units": "N"}),
        "joint_torques": (("time", "agent", "joint"),
                          np.asarray(result.joint_torques, dtype=float).reshape(len(time), n, p),
                          {"long_name": "joint torques", "units": "N m"}),
        "joint_targets": (("time", "agent", "joint"),
                          np.asarray(result.joint_targets, dtype=float).reshape(len(time), n, p),
                          {"long_name": "joint targets alpha_d(t)", "units": "rad"}),
        "saturated": (("time", "agent", "rotor"),
                      np.asarray(result.saturated, dtype=bool).astype(np.int8),
                      {"long_name": "rotor at a thrust limit (1) or not (0)"}),
    }
    joint_saturated = getattr(result, "joint_saturated", None)
    if joint_saturated is not None:
        data["joint_saturated"] = (
            ("time", "agent", "joint"),
            np.asarray(joint_saturated, dtype=bool).reshape(len(time), n, p).astype(np.int8),
            {"long_name": "joint torque at its limit (1) or not (0)"},
        )
    large = n > DENSE_PAIRS_MAX
    if large:  # (T, n, n) would be 8 GB at n = 1000, T = 1000: the closest pair instead
        dmin, pair = pair_minimum(result)
        data["min_pair_distance"] = (
            ("time",), dmin,
            {"long_name": "smallest distance between two quadrotor centres", "units": "m"},
        )
        data["min_pair"] = (
            ("time", "pair"), pair.astype(np.int64),
            {"long_name": "agents (i < j) of the closest pair, -1 if none"},
        )
    else:
        data["pair_distance"] = (
            ("time", "agent", "agent2"), np.asarray(result.pair_distances(), dtype=float),
            {"long_name": "distance between quadrotor centres", "units": "m"},
        )
    attrs = {
        "title": "quadmanip closed-loop run",
        "quadmanip_version": _version(),
        "status": str(result.status),
        "scenario_json": json.dumps(_scenario_dict(result.scenario)),
        "offsets_json": json.dumps(_plain(np.asarray(result.offsets, dtype=float))),
        **_adjacency_attr(result.position_adjacency, n),
        "events_json": json.dumps([event_to_dict(e) for e in result.events]),
        "detection_radius": float(result.detection_radius),
        "safe_distance": float(result.safe_distance),
        "wall_time": float(result.wall_time),
        "steps": int(result.steps),
        "rhs_evaluations": int(result.rhs_evaluations),
    }
    name = getattr(result.scenario, "name", None)
    if name is not None:
        attrs["scenario_name"] = str(name)
    if large:
        del coords["agent2"]
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def _adjacency_attr(adjacency: Any, n: int) -> dict[str, str]:
    """``position_adjacency_json`` (n x n) for small teams; ``position_edges_json``, the
    list of [i, j, a_ij] with i < j and a_ij > 0, above DENSE_PAIRS_MAX agents."""
    from quadmanip.analysis.metrics import DENSE_PAIRS_MAX, _plain

    if n <= DENSE_PAIRS_MAX and not hasattr(adjacency, "tocoo"):
        return {"position_adjacency_json": json.dumps(_plain(np.asarray(adjacency, dtype=float)))}
    if hasattr(adjacency, "tocoo"):
        coo = adjacency.tocoo()
        rows, cols, vals = coo.row, coo.col, coo.data
    else:
        dense = np.asarray(adjacency, dtype=float)
        rows, cols = np.nonzero(dense)
        vals = dense[rows, cols]
    keep = (rows < cols) & (vals > 0)
    order = np.lexsort((cols[keep], rows[keep]))
    edges = [[int(i), int(j), float(w)] for i, j, w in
             zip(rows[keep][order], cols[keep][order], vals[keep][order], strict=True)]
    return {"position_edges_json": json.dumps(edges)}


# ----------------------------------------------------------------- run folders
def check_out_dir(out_dir: str | os.PathLike[str], overwrite: bool = False) -> Path:
    """Refuse a folder that holds an earlier run (unless ``overwrite``); return it."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise QuadmanipInputError(f"{out}: is a file, not a folder; choose another --out")
    if not overwrite and any((out / name).exists() for name in (SUMMARY_NAME, TRAJECTORIES_NAME)):
        raise QuadmanipInputError(
            f"{out}: holds an earlier run; pass --overwrite to replace it or choose another --out"
        )
    return out


def write_run(
    result: Any,
    out_dir: str | os.PathLike[str],
    overwrite: bool = False,
    figures: bool = True,
) -> dict[str, Path]:
    """Write summary.json, trajectories.nc and (``figures``) figures/*.png into ``out_dir``.

    Returns the paths written: "summary", "trajectories", and with figures "figures" (the
    folder) and one entry per figure by file stem (e.g. "fig04_trajectory").
    """
    from quadmanip.analysis.metrics import summarize

    out = check_out_dir(out_dir, overwrite)
    summary = summarize(result)  # before anything is written: a bad result writes nothing
    extra = getattr(result, "extra", None)
    stream = extra.get("stream") if isinstance(extra, dict) else None
    dataset = None if stream is not None else to_dataset(result)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}

    trajectories = out / TRAJECTORIES_NAME
    if stream is not None:  # streamed during the run (quadmanip.io.stream): finish that file
        stream.finalize(result, trajectories)
    else:
        assert dataset is not None
        with atomic_output(trajectories) as tmp:
            dataset.to_netcdf(tmp, engine=netcdf_engine())
    written["trajectories"] = trajectories

    if figures and result.n_agents > FIGURES_MAX_AGENTS:
        import warnings

        warnings.warn(
            f"figures: skipped for {result.n_agents} agents (more than {FIGURES_MAX_AGENTS}: "
            "the paper's figures plot every agent and every pair); the data is in "
            f"{TRAJECTORIES_NAME}", stacklevel=2,
        )
        figures = False
    if figures:
        from quadmanip.analysis.figures import FIGURE_NAMES, paper_figures

        fig_dir = out / FIGURES_DIR
        paths = paper_figures(result, fig_dir)
        made = {path.name for path in paths}
        for stale in FIGURE_NAMES:  # an overwritten run may have had more figures
            if stale not in made:
                with contextlib.suppress(FileNotFoundError):
                    (fig_dir / stale).unlink()
        written["figures"] = fig_dir
        for path in paths:
            written[path.stem] = path

    summary_path = out / SUMMARY_NAME
    atomic_write_text(summary_path, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    written["summary"] = summary_path
    return written


def load_run(out_dir: str | os.PathLike[str]) -> Any:
    """The trajectories of a written run as an in-memory :class:`xarray.Dataset`."""
    import xarray as xr

    path = Path(out_dir) / TRAJECTORIES_NAME
    if not path.is_file():
        raise QuadmanipInputError(
            f"{Path(out_dir)}: no {TRAJECTORIES_NAME} here; is it a run folder?"
        )
    with xr.open_dataset(path, engine=netcdf_engine()) as ds:
        return ds.load()


def load_summary(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The summary.json of a written run."""
    path = Path(out_dir) / SUMMARY_NAME
    if not path.is_file():
        raise QuadmanipInputError(
            f"{Path(out_dir)}: no {SUMMARY_NAME} here; is it a run folder?"
        )
    return json.loads(path.read_text(encoding="utf-8"))
