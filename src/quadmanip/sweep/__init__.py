"""Parameter sweeps and Monte Carlo campaigns on Dask distributed (``quadmanip sweep``).

* :mod:`~quadmanip.sweep.spec`: the sweep file → :class:`SweepSpec` and its runs
  (:mod:`~quadmanip.sweep.axes` the axes and the grid, :mod:`~quadmanip.sweep.values` the
  checks of every value, nesting and size, :mod:`~quadmanip.sweep.base` the base scenario);
* :mod:`~quadmanip.sweep.execute`: :func:`run_sweep` on a LocalCluster or a cluster,
  resumable from ``DIR/runs/<run_id>.json``, table ``DIR/runs.parquet``
  (:mod:`~quadmanip.sweep.worker` one run, :mod:`~quadmanip.sweep.table` rows and table,
  :mod:`~quadmanip.sweep.folder` whose folder it is);
* :mod:`~quadmanip.sweep.plot`: :func:`sweep_plot`, heatmaps and line plots of a metric.

Dask, pandas and pyarrow are the ``sweep`` extra (``pip install quadmanip[sweep]``); they
are imported only when a sweep runs.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported on first use: `quadmanip --help` must not load the scenario layer
    from quadmanip.sweep.spec import Axis, RunSpec, SweepSpec, load_sweep, parse_sweep

__all__ = [
    "Axis",
    "RunSpec",
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
    "read_table",
    "run_sweep",
    "sweep_plot",
]


def __getattr__(name: str) -> object:  # lazy: no Dask/pandas import for the spec alone
    if name in ("run_sweep", "read_table"):
        from quadmanip.sweep import execute

        return getattr(execute, name)
    if name in ("Axis", "RunSpec", "SweepSpec", "load_sweep", "parse_sweep"):
        from quadmanip.sweep import spec

        return getattr(spec, name)
    if name == "sweep_plot":
        from quadmanip.sweep.plot import sweep_plot

        return sweep_plot
    raise AttributeError(name)
