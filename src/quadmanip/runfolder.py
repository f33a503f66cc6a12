"""Writing one run's output folder: the data, the figures and the summary together.

``write_run`` produces, in ``out_dir``::

    trajectories.nc   every logged time series (quadmanip.io.results.write_netcdf)
    figures/*.png     the run's figures, named by content (quadmanip.analysis.figures)
    summary.json      quadmanip.analysis.metrics.summarize, written last

It composes the layers below it: :mod:`quadmanip.analysis` computes and draws,
:mod:`quadmanip.io` writes files (each atomically) and draws nothing. ``summary.json``
appearing means the folder is complete. A folder that already holds a run is refused
unless ``overwrite``.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from quadmanip.io.results import (
    FIGURES_DIR,
    SUMMARY_NAME,
    TRAJECTORIES_NAME,
    atomic_output,
    atomic_write_text,
    check_out_dir,
    write_netcdf,
)

#: Teams larger than this get no figures (they plot every agent and every pair).
FIGURES_MAX_AGENTS = 200

__all__ = ["FIGURES_MAX_AGENTS", "write_run"]


def write_run(
    result: Any,
    out_dir: str | os.PathLike[str],
    overwrite: bool = False,
    figures: bool = True,
    figure_workers: Any = None,
) -> dict[str, Path]:
    """Write summary.json, trajectories.nc and (``figures``) figures/*.png into ``out_dir``.

    Returns the paths written: "summary", "trajectories", and with figures "figures" (the
    folder) and one entry per figure by file stem (e.g. "trajectory", "thrusts").
    ``figure_workers``: a :class:`~quadmanip.analysis.figure_workers.FigureWorkers` to draw
    the figures in (started before the run); None draws them here, one by one.
    """
    from quadmanip.analysis.metrics import summarize

    out = check_out_dir(out_dir, overwrite)
    summary = summarize(result)  # before anything is written: a bad result writes nothing
    extra = getattr(result, "extra", None)
    stream = extra.get("stream") if isinstance(extra, dict) else None
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}

    trajectories = out / TRAJECTORIES_NAME
    if stream is not None:  # streamed during the run (quadmanip.io.stream): finish that file
        stream.finalize(result, trajectories)
    else:
        with atomic_output(trajectories) as tmp:
            write_netcdf(result, tmp)
    written["trajectories"] = trajectories

    if figures and result.n_agents > FIGURES_MAX_AGENTS:
        import warnings

        warnings.warn(
            f"figures: skipped for {result.n_agents} agents (more than {FIGURES_MAX_AGENTS}: "
            "the paper's figures plot every agent and every pair); the data is in "
            f"{TRAJECTORIES_NAME}",
            stacklevel=2,
        )
        figures = False
    if figures:
        from quadmanip.analysis.figures import (
            FIGURE_NAMES,
            LEGACY_FIGURE_NAMES,
            paper_figures,
        )

        fig_dir = out / FIGURES_DIR
        paths = paper_figures(result, fig_dir, workers=figure_workers)
        made = {path.name for path in paths}
        # An overwritten run may have had more figures, or an earlier version's names.
        for stale in FIGURE_NAMES + LEGACY_FIGURE_NAMES:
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
