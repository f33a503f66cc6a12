"""Figures drawn in worker processes are the files drawn in one process (issue 12)."""

from __future__ import annotations

import os
import sys

import pytest

from quadmanip.analysis.figure_workers import DRAW_FIRST, FigureWorkers
from quadmanip.analysis.figures import FIGURES, figure_jobs, paper_figures

from .test_figures import make_result

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork")


@linux
@pytest.mark.slow
def test_workers_draw_the_same_files_in_the_same_order(tmp_path) -> None:
    result = make_result("example2", spikes=True, component=True)
    alone = paper_figures(result, tmp_path / "alone")
    with FigureWorkers(processes=2) as workers:
        assert workers.parallel and workers.processes == 2
        together = paper_figures(result, tmp_path / "workers", workers=workers)
    assert [p.name for p in together] == [p.name for p in alone]
    # 3-D snapshots included; tracking.png is drawn only for a run with a [reference]
    assert {p.name for p in alone} == set(FIGURES.values()) - {"tracking.png"}
    for a, b in zip(alone, together, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


@linux
def test_a_worker_that_dies_leaves_its_figures_to_the_caller(tmp_path) -> None:
    result = make_result("r")
    with FigureWorkers(processes=2) as workers:
        assert workers.executor is not None
        workers.executor.submit(os._exit, 3).exception()  # a worker process dies: broken pool
        paths = paper_figures(result, tmp_path, workers=workers)
        assert not workers.parallel  # closed: the rest was drawn here
    assert [p.name for p in paths] == [FIGURES[c] for c in figure_jobs(result, tmp_path)]
    assert all(p.stat().st_size > 0 for p in paths)


def test_one_process_draws_in_the_caller() -> None:
    workers = FigureWorkers(processes=1)
    assert not workers.parallel and workers.processes == 0
    workers.close()
    assert set(DRAW_FIRST) <= set(FIGURES)


def test_no_workers_on_a_machine_that_is_already_busy(monkeypatch) -> None:
    import quadmanip.analysis.figure_workers as fw

    monkeypatch.setattr(fw, "usable_cores", lambda: 2)
    monkeypatch.setattr(fw.os, "getloadavg", lambda: (2.2, 2.0, 2.0))
    assert fw.idle_cores() == 0 and not FigureWorkers().parallel
    monkeypatch.setattr(fw.os, "getloadavg", lambda: (0.7, 1.0, 1.0))
    assert fw.idle_cores() == 2
    if sys.platform.startswith("linux"):
        with FigureWorkers() as workers:
            assert workers.parallel and workers.processes == 2


@linux
def test_a_result_that_does_not_pickle_is_drawn_in_the_caller(tmp_path) -> None:
    result = make_result("r")
    result.extra["callback"] = lambda: None  # not picklable
    with FigureWorkers(processes=2) as workers:
        paths = paper_figures(result, tmp_path, workers=workers)
        assert not workers.parallel
    assert [p.name for p in paths] == [FIGURES[c] for c in figure_jobs(result, tmp_path)]
