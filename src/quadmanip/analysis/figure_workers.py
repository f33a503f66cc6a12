"""Drawing a run's figures in worker processes, started before the run (issue 12).

matplotlib's import and the drawing of nine figures took longer than the simulation of
``quadmanip run example1``. :class:`FigureWorkers` forks one process per core *before*
the run, and each imports matplotlib and the figure code while the run computes (on the
other core); after the run :meth:`FigureWorkers.draw` hands them the result (one pickle in
a temporary file, read once per process; a result that does not pickle is drawn in the
caller) and the figures' names, the costliest first, and
each process draws whichever figure is next (:class:`concurrent.futures.ProcessPoolExecutor`).
Each figure is drawn by the same code as in one process (:func:`quadmanip.analysis.figures.
figure_jobs`), so the files are the same.

Forking needs Linux (fork is not safe on macOS, absent on Windows) and two usable cores,
and pays off only when a core is idle (:func:`idle_cores`); otherwise
:attr:`FigureWorkers.parallel` is False and the figures are drawn in the caller.
A worker that dies (out of memory, say) only costs time: the figures it did not draw are
drawn in the caller.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import tempfile
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from types import TracebackType
from typing import Any

__all__ = ["DRAW_FIRST", "FigureWorkers", "idle_cores", "usable_cores"]

#: Drawn first, being the costliest (many panels), so that no process is left with one
#: long figure at the end while the others wait.
DRAW_FIRST = ("thrusts", "start_3d", "end_3d")

_loaded: dict[str, Any] = {}  # in a worker: the result of the last pickle it read


def usable_cores() -> int:
    """The cores this process may run on (its affinity), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def idle_cores() -> int:
    """:func:`usable_cores` less the machine's load (1-minute average), at least 0.

    Workers pay off only on idle cores: on a machine that other work already keeps busy
    they add a second matplotlib import and no speed (measured in docs/performance.md).
    """
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average here: assume the cores are free
        load = 0.0
    return max(0, usable_cores() - int(load))


def _warm_up() -> None:
    """A worker's start: ignore Ctrl-C (the parent decides) and import the figure code."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import quadmanip.analysis.figures  # noqa: F401  (matplotlib, while the run computes)


def _ready() -> int:
    return os.getpid()


def _draw_one(result_file: str, out: str, content: str) -> str:
    """In a worker: draw the figure ``content`` of the pickled result into ``out``."""
    from quadmanip.analysis.figures import figure_jobs

    if result_file not in _loaded:
        _loaded.clear()
        with open(result_file, "rb") as handle:
            _loaded[result_file] = pickle.load(handle)
    return str(figure_jobs(_loaded[result_file], Path(out))[content]())


class FigureWorkers:
    """Processes that draw figures; start them before the run, :meth:`close` after.

    ``processes`` defaults to :func:`usable_cores` when at least one of them is idle
    besides this process's own (:func:`idle_cores` ≥ 1), else none; fewer than two, or a
    platform other than Linux, gives no processes (:attr:`parallel` False).
    """

    def __init__(self, processes: int | None = None) -> None:
        if processes is None:
            processes = usable_cores() if idle_cores() >= 1 else 0
        count = processes
        self.executor: ProcessPoolExecutor | None = None
        if count >= 2 and sys.platform.startswith("linux"):
            import multiprocessing

            self.executor = ProcessPoolExecutor(
                count, mp_context=multiprocessing.get_context("fork"), initializer=_warm_up
            )
            self.executor.submit(_ready)  # forks every process now, not after the run
        self.processes = count if self.executor is not None else 0

    @property
    def parallel(self) -> bool:
        return self.executor is not None

    def draw(self, result: Any, out: Path, contents: list[str]) -> dict[str, Path]:
        """Draw the figures ``contents`` of ``result`` into ``out``; their paths by content."""
        from quadmanip.analysis.figures import figure_jobs

        order = sorted(contents, key=lambda c: DRAW_FIRST.index(c) if c in DRAW_FIRST else 99)
        handle, name = tempfile.mkstemp(prefix="quadmanip-figures-", suffix=".pickle")
        drawn: dict[str, Path] = {}
        try:
            futures: dict[str, Future[str]] = {}
            with os.fdopen(handle, "wb") as file:
                try:
                    pickle.dump(result, file, protocol=pickle.HIGHEST_PROTOCOL)
                except (pickle.PicklingError, TypeError, AttributeError):
                    self.close()  # something in it does not pickle: draw them all here
            if self.executor is not None:
                with contextlib.suppress(BrokenProcessPool, RuntimeError):
                    for content in order:
                        futures[content] = self.executor.submit(_draw_one, name, str(out), content)
            for content, future in futures.items():
                try:
                    drawn[content] = Path(future.result())
                except BrokenProcessPool:  # a worker died: draw the rest here
                    break
        finally:
            with contextlib.suppress(OSError):
                os.unlink(name)
        if len(drawn) < len(contents):
            self.close()
            jobs = figure_jobs(result, out)
            for content in contents:
                if content not in drawn:
                    drawn[content] = jobs[content]()
        return drawn

    def close(self) -> None:
        """Stop the processes (at once: nothing they hold is needed any more)."""
        if self.executor is not None:
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = None

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
