"""Agents over threads: the OpenMP part of the compiled batch drivers (:mod:`.native`).

Each batch driver of a library (``batch_f`` over agents, ``batch_rk4``) runs its loop over
agents under ``#pragma omp parallel for`` when the library is built with ``-fopenmp``: the
default wherever the compiler accepts the flag (a probe, once per compiler), serial where
it does not or with ``QUADMANIP_OPENMP=0``. Agents are independent and each agent's code
is the same on whichever thread runs it, so the results are bitwise those of the serial
loop (tests/integration/test_kernel_threads.py).

* **Threads**: ``OMP_NUM_THREADS`` (its first entry) if it is a positive integer, else the
  cores this process may run on (``os.sched_getaffinity``, else ``os.cpu_count()``); read
  when a library is loaded. :func:`set_threads` changes it for every library of the
  process (``set_threads(1)``: serial, e.g. one process per core in a sweep). A forked
  child is serial (GNU OpenMP does not survive fork(); a spawned process is not affected).
* **Threshold**: a call stays serial below ``PARALLEL_MIN_WORK`` units of work, one unit
  an agent's evaluation (an agent's RK4 sub-step for ``batch_rk4``): two threads lost at
  64 (0.72-0.97x) and won from 256 on (1.16-1.39x, 1.5-1.9x from 1000; benchmarks/threads.py
  at load 2.2-2.6, docs/performance.md).
* **Idle threads sleep** (``OMP_WAIT_POLICY=passive`` for the runtime that the first
  library starts, unless the variable is set: :func:`passive_waits`).
* **Schedule**: dynamic, ``CHUNK`` agents at a time, so a thread that loses its core to
  another process delays the call by one chunk, not by half the batch.
* **Adaptive** (the default): on a machine shared with other work a threaded call can
  cost many times the serial one (the call waits for a thread that has no core:
  docs/performance.md), so each kernel times its large calls (:class:`Chooser`) and runs
  in whichever mode has cost less per unit of work lately, trying the other now and then
  at a cost of at most ``OVERHEAD`` (2 %) of the time. Either mode gives the same bits, so
  the choice changes only the speed.

The thread count and the threshold are C globals of each library (``quadmanip_parallel``,
``quadmanip_use``), not part of its C text: changing them needs no rebuild, and the cache
key holds only whether ``-fopenmp`` was used (with the other flags).
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
import time
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "CHUNK",
    "PARALLEL_MIN_WORK",
    "PARALLEL_SYMBOL",
    "USE_SYMBOL",
    "Chooser",
    "Switch",
    "openmp_available",
    "openmp_requested",
    "parallel_for",
    "parallel_source",
    "passive_waits",
    "set_threads",
    "switch_for",
    "thread_count",
    "track",
]

#: Units of work (agent evaluations) from which a batch call is split over threads.
PARALLEL_MIN_WORK = 256
#: Agents handed to a thread at a time (OpenMP's dynamic schedule).
CHUNK = 16
#: The C setters of a library's thread count and threshold (:func:`parallel_source`), and
#: of the threads its next call uses.
PARALLEL_SYMBOL, USE_SYMBOL = "quadmanip_parallel", "quadmanip_use"
#: Between two tries of the dearer mode: at least PROBE_MIN calls, and enough time in the
#: cheaper one that the last try's extra cost is at most OVERHEAD of it.
PROBE_MIN, OVERHEAD = 8, 0.02
#: The weight of a call's cost in its mode's running mean.
SMOOTHING = 0.25
T = TypeVar("T")

_PROBED: dict[str, bool] = {}
#: set_threads' (count or None, min_work), applied to every library of the process
_SETTING: list[Any] = [None, PARALLEL_MIN_WORK, True]
_LIBRARIES: weakref.WeakSet[Any] = weakref.WeakSet()


def track(library: Any) -> None:
    """Give a loaded library (``set_threads(count, min_work, adaptive)``) the process's
    setting."""
    _LIBRARIES.add(library)
    count, min_work, adaptive = _SETTING
    library.set_threads(thread_count() if count is None else count, min_work, adaptive)


def set_threads(
    count: int | None = None, min_work: int = PARALLEL_MIN_WORK, adaptive: bool = True
) -> None:
    """Every loaded and later library's batch calls from ``min_work`` agent evaluations on
    over ``count`` threads (1: serial; None: :func:`thread_count`); ``adaptive`` False:
    always threaded there, never timed (:class:`Chooser`)."""
    _SETTING[:] = [count, min_work, adaptive]
    for library in list(_LIBRARIES):
        track(library)


class Chooser:
    """One kernel's choice between serial (0) and threaded (1) calls.

    ``cost[m]``: mode m's seconds per unit of work, a running mean over the calls made in
    it (a try of the mode not in use replaces its stale mean). The kernel starts serial,
    runs in ``best`` and tries the other mode once ``countdown`` calls and ``due`` seconds
    have passed: a losing try that cost E seconds more than ``best`` would have sets
    ``due`` = E / OVERHEAD, so tries cost at most OVERHEAD of the time, however slow the
    losing mode (a thread without a core). A try that wins (perhaps by luck: a core free
    for a moment) switches, and for the next ``fresh`` calls the mode left behind, whose
    cost is still current, takes over again as soon as the new one's mean passes it
    (``due`` then from the window's extra cost, ``excess``).
    """

    __slots__ = ("best", "cost", "countdown", "due", "excess", "fresh")

    def __init__(self) -> None:
        self.cost = [math.nan, math.nan]
        self.best, self.countdown, self.due = 0, PROBE_MIN, 0.0  # serial, then a try
        self.fresh, self.excess = 0, 0.0

    def choose(self) -> int:
        return self.best if self.countdown > 0 or self.due > 0.0 else 1 - self.best

    def record(self, mode: int, seconds: float, work: int) -> None:
        cost, old = seconds / work, self.cost[mode]
        if mode == self.best:
            self.cost[mode] = cost if math.isnan(old) else old + SMOOTHING * (cost - old)
            self.countdown, self.due = self.countdown - 1, self.due - seconds
            if self.fresh > 0:  # just switched: the other mode's cost is current
                self.fresh -= 1
                self.excess += seconds - self.cost[1 - mode] * work
                if self.cost[1 - mode] < self.cost[mode]:
                    self.best, self.countdown, self.fresh = 1 - mode, PROBE_MIN, 0
                    self.due = max(self.excess, 0.0) / OVERHEAD
            return
        self.cost[mode] = cost  # a try
        if cost < self.cost[self.best]:
            self.best, self.countdown, self.due = mode, PROBE_MIN, 0.0
            self.fresh, self.excess = PROBE_MIN, 0.0
        else:
            self.countdown = PROBE_MIN
            self.due = (seconds - self.cost[self.best] * work) / OVERHEAD


class Switch:
    """A library's threads as its batch calls use them (one per library file: its C
    globals are shared by every handle on the file, :func:`switch_for`).

    ``configure(count, min_work)`` and ``use(count)`` are the library's C setters.
    """

    def __init__(self, configure: Callable[[int, int], int], use: Callable[[int], int]) -> None:
        self._configure, self._use = configure, use
        self.openmp, self.threads, self.current = False, 1, 1
        self.min_work, self.adaptive = PARALLEL_MIN_WORK, True

    def set(self, count: int, min_work: int, adaptive: bool) -> int:
        """Configure the library; returns the threads a large call gets (1: serial)."""
        used = int(self._configure(max(int(count), 1), int(min_work)))
        self.openmp, self.threads = used > 0, max(used, 1)
        self.current, self.min_work, self.adaptive = self.threads, int(min_work), adaptive
        return self.threads

    def run(self, chooser: Chooser, work: int, call: Callable[[], T]) -> T:
        """``call()`` (the C call of ``work`` units), threaded or not as ``chooser`` says."""
        if self.threads == 1 or work < self.min_work:
            return call()  # serial in C anyway (its if clause)
        mode = chooser.choose() if self.adaptive else 1
        want = self.threads if mode else 1
        if want != self.current:
            self._use(want)
            self.current = want
        if not self.adaptive:
            return call()
        start = time.perf_counter()
        out = call()
        chooser.record(mode, time.perf_counter() - start, work)
        return out


def _serial_after_fork() -> None:
    """A forked child runs its kernels serially: GNU OpenMP's thread pool does not survive
    fork(), and the child's first threaded call would wait for threads that are gone."""
    set_threads(1)


_SWITCHES: dict[str, Switch] = {}


@contextmanager
def passive_waits() -> Iterator[None]:
    """``OMP_WAIT_POLICY=passive`` (unless set) for the OpenMP runtime that loading a
    library starts: its idle threads sleep instead of spinning, which on a loaded machine
    took the cores the calls needed (a threaded call 4-8x the serial one, against 1.0x
    passive: docs/performance.md). The variable is gone again after the load, so another
    runtime started later (torch's own) sees the user's environment; one already running
    keeps its policy."""
    if "OMP_WAIT_POLICY" in os.environ:
        yield
        return
    os.environ["OMP_WAIT_POLICY"] = "passive"
    try:
        yield
    finally:
        os.environ.pop("OMP_WAIT_POLICY", None)


def switch_for(
    path: str, configure: Callable[[int, int], int], use: Callable[[int], int]
) -> Switch:
    """The one :class:`Switch` of the library file ``path`` (made on its first load)."""
    if path not in _SWITCHES:
        _SWITCHES[path] = Switch(configure, use)
    return _SWITCHES[path]


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_serial_after_fork)


def thread_count() -> int:
    """``OMP_NUM_THREADS`` (first entry) if a positive integer, else this process's cores."""
    text = os.environ.get("OMP_NUM_THREADS", "").split(",")[0].strip()
    if text.isdigit() and int(text) > 0:
        return int(text)
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def openmp_requested() -> bool:
    """Whether libraries are to be built with OpenMP: yes unless ``QUADMANIP_OPENMP=0``."""
    return os.environ.get("QUADMANIP_OPENMP", "").strip().lower() not in ("0", "no", "false")


def openmp_available(cc: str) -> bool:
    """Whether ``cc`` builds and links an OpenMP shared library (probed once per compiler)."""
    if cc not in _PROBED:
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp, "omp.c")
            src.write_text("#include <omp.h>\nint f(void){return omp_get_max_threads();}\n")
            try:
                res = subprocess.run(
                    [cc, "-fopenmp", "-fPIC", "-shared", str(src), "-o", str(Path(tmp, "o.so"))],
                    capture_output=True,
                    timeout=60,
                )
                _PROBED[cc] = res.returncode == 0
            except (OSError, subprocess.TimeoutExpired):
                _PROBED[cc] = False
    return _PROBED[cc]


def parallel_source() -> str:
    """C: the library's thread count and threshold, and their setter ``quadmanip_parallel``
    (returns the threads a parallel region then gets; 0: built without OpenMP)."""
    return f"""
#ifdef _OPENMP
#include <omp.h>
#endif
static int quadmanip_threads = 1;
static long long quadmanip_min_work = {PARALLEL_MIN_WORK};
CASADI_SYMBOL_EXPORT int {PARALLEL_SYMBOL}(int threads, long long min_work) {{
  quadmanip_threads = threads > 1 ? threads : 1;
  quadmanip_min_work = min_work;
  int used = 0;  /* the threads a region gets (0: no OpenMP) */
#ifdef _OPENMP
  #pragma omp parallel num_threads(quadmanip_threads)
  {{
    #pragma omp single
    used = omp_get_num_threads();
  }}
#endif
  return used;
}}
CASADI_SYMBOL_EXPORT int {USE_SYMBOL}(int threads) {{
  quadmanip_threads = threads > 1 ? threads : 1;
  return quadmanip_threads;
}}
"""


def parallel_for(work: str) -> str:
    """The pragma before a loop over agents whose call does ``work`` (a C expression) units."""
    return (
        f"#pragma omp parallel for schedule(dynamic, {CHUNK}) reduction(|:status) "
        f"num_threads(quadmanip_threads) "
        f"if(quadmanip_threads > 1 && ({work}) >= quadmanip_min_work)"
    )
