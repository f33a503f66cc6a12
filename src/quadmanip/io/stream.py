"""Streaming a run's samples into trajectories.nc while it runs (long or large runs).

A :class:`TrajectoryStream` is handed to :func:`quadmanip.simulate` (``sink=``). The
simulator gives it the logged samples chunk by chunk, each chunk as a partial
:class:`~quadmanip.sim.result.Result`; the first one creates the NetCDF file through
:func:`quadmanip.io.results.write_netcdf` (so the variables, dims and attributes are those
of an in-memory run) with ``time`` unlimited, and every later one is appended with
h5netcdf. The simulator then keeps only one chunk in memory, however long the run.

The file is a hidden temporary beside the final ``trajectories.nc``;
:func:`quadmanip.runfolder.write_run` writes the run's final attributes into it and moves
it into place with ``os.replace``, so readers still never see a half-written file. Until
then the finished run's series are read back lazily (:class:`LazySeries`): the summary
reads only what it needs.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Any

import numpy as np

#: A Result's logged series, one sample per time.
SAMPLE_SERIES = (
    "time",
    "q",
    "qd",
    "euler_desired",
    "rotor_thrusts",
    "joint_torques",
    "joint_targets",
    "saturated",
    "joint_saturated",
)
#: Variables with a time axis that a chunk appends.
TIME_VARIABLES = (*SAMPLE_SERIES, "min_pair_distance", "min_pair", "pair_distance")


class LazySeries:
    """One variable of a streamed run, read from the file on demand (h5py).

    Indexing reads only the selected hyperslab (``series[..., 0:3]``); ``np.asarray``
    reads it all. Shape, ndim, dtype and len are those of the stored array.
    """

    def __init__(self, path: Path, name: str, dtype: Any = None) -> None:
        import h5py

        self.path, self.name = Path(path), name
        with h5py.File(self.path, "r") as handle:
            ds = handle[name]
            self.shape = tuple(ds.shape)
            self.dtype = np.dtype(dtype) if dtype is not None else ds.dtype
        self.ndim = len(self.shape)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        import h5py

        with h5py.File(self.path, "r") as handle:
            return np.asarray(handle[self.name][key]).astype(self.dtype, copy=False)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = self[()]
        return out if dtype is None else out.astype(dtype, copy=False)

    def __repr__(self) -> str:
        return f"LazySeries({self.name!r}, shape={self.shape}, file={self.path.name!r})"


class TrajectoryStream:
    """The sink for one run's samples: a temporary NetCDF file in ``out_dir``."""

    def __init__(self, out_dir: str | os.PathLike[str]) -> None:
        from quadmanip.io.results import TRAJECTORIES_NAME

        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        stem = Path(TRAJECTORIES_NAME).stem
        self.path = self.out_dir / f".{stem}.{secrets.token_hex(6)}.stream.nc"
        self.samples = 0
        self.closed = False

    def append(self, chunk: Any) -> None:
        """Add the samples of ``chunk`` (a partial Result) to the file."""
        from quadmanip.io.results import dataset_parts, write_netcdf

        count = len(np.asarray(chunk.time))
        if count == 0:
            return
        if self.samples == 0:
            write_netcdf(chunk, self.path, unlimited_time=True)
        else:
            import h5netcdf

            coords, data, _ = dataset_parts(chunk)
            variables = {**coords, **data}
            with h5netcdf.File(self.path, "a") as handle:
                start = self.samples
                handle.resize_dimension("time", start + count)
                for name in TIME_VARIABLES:
                    if name in variables and name in handle.variables:
                        values = np.asarray(variables[name][1])
                        if values.dtype == bool:
                            values = values.astype(np.int8)
                        handle.variables[name][start : start + count] = values
        self.samples += count

    def finish(self) -> dict[str, LazySeries]:
        """Close the stream; the time series, read lazily from the file."""
        self.closed = True
        if self.samples == 0:
            return {}
        import h5py

        with h5py.File(self.path, "r") as handle:
            names = [n for n in TIME_VARIABLES if n in handle]
        types = {"saturated": bool, "joint_saturated": bool}
        return {name: LazySeries(self.path, name, types.get(name)) for name in names}

    def finalize(self, result: Any, target: Path) -> Path:
        """Write the run's final attributes and move the file onto ``target`` atomically."""
        import h5netcdf

        from quadmanip.io.results import dataset_parts

        # the attributes of a one-sample view of the finished run are its final ones
        attrs = dataset_parts(_head(result))[2]
        with h5netcdf.File(self.path, "a") as handle:
            for key, value in attrs.items():
                handle.attrs[key] = value
        target = Path(target)
        if self.path.parent.resolve() == target.parent.resolve():
            os.replace(self.path, target)
        else:  # another file system, maybe: copy beside the target, then replace
            import shutil

            from quadmanip.io.results import atomic_output

            with atomic_output(target) as tmp:
                shutil.copyfile(self.path, tmp)
            self.discard()
        self.path = target
        return target

    def discard(self) -> None:
        with contextlib.suppress(OSError):
            self.path.unlink()


def stream_for(scenario: Any, out_dir: str | os.PathLike[str]) -> TrajectoryStream | None:
    """A stream into ``out_dir`` when the scenario's ``output.stream`` asks for one
    (True, or "auto" and the log would exceed 256 MB in memory), else None."""
    from quadmanip.scenario.build import wants_stream

    return TrajectoryStream(out_dir) if wants_stream(scenario) else None


def _head(result: Any) -> Any:
    """The first sample of a (streamed) run as an in-memory Result: for its attributes."""
    import dataclasses

    fields = {}
    for name in SAMPLE_SERIES:
        value = getattr(result, name)
        fields[name] = None if value is None else np.asarray(value[0:1])
    extra = dict(result.extra)
    extra.pop("pair_stats", None)
    extra.pop("stream", None)
    return dataclasses.replace(result, **fields, extra=extra)
