"""trajectories.nc: its layout, written once, and the two ways to write it.

:func:`dataset_parts` is the file's layout (coordinates, data variables, attributes);
:func:`to_dataset` makes an :class:`xarray.Dataset` of it and :func:`write_netcdf` writes
it with h5netcdf directly (the same file, without xarray's import). Re-exported by
:mod:`quadmanip.io.results`, where the rest of a run folder's files are.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.io.derived import DENSE_PAIRS_MAX, event_to_dict, pair_minimum, plain_value

NETCDF_ENGINE = "h5netcdf"  # preferred; needs h5py (h5netcdf >= 1.8 no longer pulls it in)

__all__ = [
    "NETCDF_ENGINE",
    "Variable",
    "dataset_parts",
    "netcdf_engine",
    "to_dataset",
    "write_netcdf",
]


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
    from quadmanip.version import __version__

    return str(__version__)


#: (dims, values, attributes) of one variable, as xarray's Dataset constructor takes it.
Variable = tuple[tuple[str, ...], np.ndarray, dict[str, str]]


def dataset_parts(
    result: Any,
) -> tuple[dict[str, Variable], dict[str, Variable], dict[str, Any]]:
    """The layout of trajectories.nc, once: (coordinates, data variables, attributes).

    ``q`` and ``qd`` run over ``dof`` = x, y, z, phi, theta, psi, alpha1 … (xarray cannot
    name a dimension coordinate like the data variable ``q``); ``rotor`` is 1..N,
    ``joint`` alpha1 …, ``euler`` phi, theta, psi, and ``pair_distance`` is
    time × agent × agent2. Above ``derived.DENSE_PAIRS_MAX`` agents ``pair_distance`` is
    replaced by ``min_pair_distance`` (time) and ``min_pair`` (time × pair), and the
    adjacency attribute by an edge list (``position_edges_json``).
    """
    time = np.asarray(result.time, dtype=float)
    q = np.asarray(result.q, dtype=float)
    n = q.shape[1]
    p = q.shape[2] - 6
    joints = [f"alpha{k + 1}" for k in range(p)]
    rotors = np.shape(result.rotor_thrusts)[-1]  # 4, or any layout's (issue 15)
    coords: dict[str, Variable] = {
        "time": (("time",), time, {"units": "s"}),
        "agent": (("agent",), np.arange(n, dtype=np.int64), {}),
        "agent2": (("agent2",), np.arange(n, dtype=np.int64), {}),
        # The dimension of q and qd: a data variable and a coordinate cannot share "q".
        "dof": (
            ("dof",),
            np.array(["x", "y", "z", "phi", "theta", "psi", *joints], dtype=object),
            {},
        ),
        "euler": (("euler",), np.array(["phi", "theta", "psi"], dtype=object), {}),
        "rotor": (("rotor",), np.arange(1, rotors + 1, dtype=np.int64), {}),
        "joint": (("joint",), np.array(joints, dtype=object), {}),
    }
    data: dict[str, Variable] = {
        "q": (
            ("time", "agent", "dof"),
            q,
            {"long_name": "generalised coordinates", "units": "m (x,y,z), rad"},
        ),
        "qd": (
            ("time", "agent", "dof"),
            np.asarray(result.qd, dtype=float),
            {"long_name": "generalised velocities", "units": "m/s, rad/s"},
        ),
        "euler_desired": (
            ("time", "agent", "euler"),
            np.asarray(result.euler_desired, dtype=float),
            {"long_name": "desired roll, pitch, yaw", "units": "rad"},
        ),
        "rotor_thrusts": (
            ("time", "agent", "rotor"),
            np.asarray(result.rotor_thrusts, dtype=float),
            {"long_name": "rotor thrusts after limits", "units": "N"},
        ),
        "joint_torques": (
            ("time", "agent", "joint"),
            np.asarray(result.joint_torques, dtype=float).reshape(len(time), n, p),
            {"long_name": "joint torques", "units": "N m"},
        ),
        "joint_targets": (
            ("time", "agent", "joint"),
            np.asarray(result.joint_targets, dtype=float).reshape(len(time), n, p),
            {"long_name": "joint targets alpha_d(t)", "units": "rad"},
        ),
        "saturated": (
            ("time", "agent", "rotor"),
            np.asarray(result.saturated, dtype=bool).astype(np.int8),
            {"long_name": "rotor at a thrust limit (1) or not (0)"},
        ),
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
            ("time",),
            dmin,
            {"long_name": "smallest distance between two quadrotor centres", "units": "m"},
        )
        data["min_pair"] = (
            ("time", "pair"),
            pair.astype(np.int64),
            {"long_name": "agents (i < j) of the closest pair, -1 if none"},
        )
    else:
        data["pair_distance"] = (
            ("time", "agent", "agent2"),
            np.asarray(result.pair_distances(), dtype=float),
            {"long_name": "distance between quadrotor centres", "units": "m"},
        )
    attrs: dict[str, Any] = {
        "title": "quadmanip closed-loop run",
        "quadmanip_version": _version(),
        "status": str(result.status),
        "scenario_json": json.dumps(_scenario_dict(result.scenario)),
        "offsets_json": json.dumps(plain_value(np.asarray(result.offsets, dtype=float))),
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
    return coords, data, attrs


def to_dataset(result: Any) -> Any:
    """The run as an :class:`xarray.Dataset` (the layout of :func:`dataset_parts`)."""
    import xarray as xr

    coords, data, attrs = dataset_parts(result)
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def write_netcdf(result: Any, path: str | os.PathLike[str], unlimited_time: bool = False) -> Path:
    """Write the run to the NetCDF-4 file ``path`` with h5netcdf, without xarray.

    The file is the one ``to_dataset(result).to_netcdf(path, engine="h5netcdf")`` writes
    (:func:`dataset_parts`, floats with xarray's default ``_FillValue`` NaN; the test
    compares both), at a fraction of the cost: xarray's import and its Dataset
    (which imports dask to look for dask arrays) took longer than the run's writing.
    ``unlimited_time`` makes ``time`` an unlimited dimension (a stream appends to it).
    Needs h5py (:func:`netcdf_engine`).
    """
    if netcdf_engine() != NETCDF_ENGINE:  # only netCDF4 installed: let xarray drive it
        to_dataset(result).to_netcdf(
            path, engine="netcdf4", unlimited_dims=["time"] if unlimited_time else None
        )
        return Path(path)
    import h5netcdf
    import h5py

    coords, data, attrs = dataset_parts(result)
    with h5netcdf.File(path, "w") as handle:
        sizes: dict[str, int | None] = {}
        for dims, values, _ in (*coords.values(), *data.values()):
            sizes.update(zip(dims, np.shape(values), strict=True))
        if unlimited_time:
            sizes["time"] = None
        handle.dimensions = sizes
        if unlimited_time:
            handle.resize_dimension("time", len(coords["time"][1]))
        for name, (dims, values, var_attrs) in (*coords.items(), *data.items()):
            array = np.asarray(values)
            text = array.dtype == object  # names: variable-length strings, as xarray's
            variable = handle.create_variable(
                name,
                dims,
                dtype=h5py.string_dtype() if text else array.dtype,
                fillvalue=np.nan if array.dtype.kind == "f" else None,
            )
            variable[...] = array
            for key, value in var_attrs.items():
                variable.attrs[key] = value
        for key, value in attrs.items():
            handle.attrs[key] = value
    return Path(path)


def _adjacency_attr(adjacency: Any, n: int) -> dict[str, str]:
    """``position_adjacency_json`` (n x n) for small teams; ``position_edges_json``, the
    list of [i, j, a_ij] with i < j and a_ij > 0, above DENSE_PAIRS_MAX agents."""
    if n <= DENSE_PAIRS_MAX and not hasattr(adjacency, "tocoo"):
        matrix = plain_value(np.asarray(adjacency, dtype=float))
        return {"position_adjacency_json": json.dumps(matrix)}
    if hasattr(adjacency, "tocoo"):
        coo = adjacency.tocoo()
        rows, cols, vals = coo.row, coo.col, coo.data
    else:
        dense = np.asarray(adjacency, dtype=float)
        rows, cols = np.nonzero(dense)
        vals = dense[rows, cols]
    keep = (rows < cols) & (vals > 0)
    order = np.lexsort((cols[keep], rows[keep]))
    edges = [
        [int(i), int(j), float(w)]
        for i, j, w in zip(rows[keep][order], cols[keep][order], vals[keep][order], strict=True)
    ]
    return {"position_edges_json": json.dumps(edges)}
