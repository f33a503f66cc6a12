"""Reading a run folder for the animations: ``trajectories.nc`` opened lazily."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.geometry import scenario_get
from quadmanip.errors import QuadmanipInputError

__all__ = ["RunData", "open_run", "option_run_dir"]


# ----------------------------------------------------------------- reading a run
@dataclass
class RunData:
    """A run folder opened lazily: ``time`` is loaded, everything else on demand."""

    path: Path
    dataset: Any  # xarray.Dataset, lazily loaded
    time: np.ndarray  # (T,)
    scenario: Any  # the Scenario as a dict (from scenario_json), or None
    name: str
    status: str
    detection_radius: float
    safe_distance: float
    n_agents: int
    n_dof: int

    def q(self, samples: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """(len(samples), len(agents), n_dof) coordinates at the given sample indices."""
        return _take(self.dataset["q"], samples, agents)

    def positions(self, samples: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """(len(samples), len(agents), 3) quadrotor centres."""
        return _take(self.dataset["q"], samples, agents, dof=slice(0, 3))


def _take(var: Any, samples: np.ndarray, agents: np.ndarray, dof: Any = None) -> np.ndarray:
    """Read var[samples, agents(, dof)] without loading the whole variable."""
    samples = np.asarray(samples, dtype=np.int64)
    agents = np.asarray(agents, dtype=np.int64)
    sel: dict[str, Any] = {"time": samples, "agent": agents}
    if dof is not None:
        sel["dof"] = dof
    if agents.size == var.sizes["agent"] and np.array_equal(agents, np.arange(agents.size)):
        del sel["agent"]  # all agents: plain slicing reads faster
    return np.asarray(var.isel(sel).values, dtype=float)


def option_run_dir(run_dir: str | os.PathLike[str]) -> Path:
    from quadmanip.io.results import TRAJECTORIES_NAME

    path = Path(run_dir)
    hint = "pass the folder that `quadmanip run NAME --out DIR` wrote"
    if not path.exists():
        raise QuadmanipInputError(f"animate DIR: {path} does not exist; {hint}")
    if not path.is_dir():
        raise QuadmanipInputError(f"animate DIR: {path} is a file, not a run folder; {hint}")
    if not (path / TRAJECTORIES_NAME).is_file():
        raise QuadmanipInputError(
            f"animate DIR: {path} holds no {TRAJECTORIES_NAME}, so it is not a run folder; {hint}"
        )
    return path


@contextlib.contextmanager
def open_run(run_dir: str | os.PathLike[str]) -> Iterator[RunData]:
    """Open ``run_dir``'s trajectories.nc lazily (closed when the block ends)."""
    import xarray as xr

    from quadmanip.io.results import TRAJECTORIES_NAME, netcdf_engine

    path = option_run_dir(run_dir)
    file = path / TRAJECTORIES_NAME
    try:
        ds = xr.open_dataset(file, engine=netcdf_engine())
    except (OSError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise QuadmanipInputError(
            f"animate DIR: {file} cannot be read ({first}); run `quadmanip run` again"
        ) from None
    try:
        if "q" not in ds or set(ds["q"].dims) != {"time", "agent", "dof"}:
            raise QuadmanipInputError(
                f"animate DIR: {file} has no q(time, agent, dof); is it a quadmanip run?"
            )
        time = np.asarray(ds["time"].values, dtype=float)
        if time.size == 0:
            raise QuadmanipInputError(
                f"animate DIR: {file} holds no samples; run the scenario for longer"
            )
        attrs = ds.attrs
        try:
            scenario = json.loads(attrs.get("scenario_json", "null"))
        except (TypeError, ValueError):
            scenario = None
        name = str(attrs.get("scenario_name") or scenario_get(scenario, "name", default=""))
        radius = attrs.get(
            "detection_radius", scenario_get(scenario, "avoidance", "detection_radius", default=0)
        )
        safe = attrs.get(
            "safe_distance", scenario_get(scenario, "avoidance", "safe_distance", default=0)
        )
        yield RunData(
            path=path,
            dataset=ds,
            time=time,
            scenario=scenario,
            name=name or path.name,
            status=str(attrs.get("status", "")),
            detection_radius=float(radius),
            safe_distance=float(safe),
            n_agents=int(ds.sizes["agent"]),
            n_dof=int(ds.sizes["dof"]),
        )
    finally:
        ds.close()
