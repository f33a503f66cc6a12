"""Will a run fit in memory? Estimates made before anything is allocated (issue 10).

Two estimates, each refused with one line naming the estimate and the machine's available
memory when it does not fit:

* :func:`check_team_size`: a generated team (``--agents N``) costs about
  :data:`BYTES_PER_AGENT` to generate, validate and simulate, before its log;
* :func:`check_log_memory`: the log of a run is samples × agents × channels × 8 bytes
  (:func:`quadmanip.sim.fast.record.sample_bytes`). The fast path streams it to disk
  (``output.stream``), keeping one chunk and a few numbers per sample; the reference path
  keeps every sample in lists and then copies them into arrays (about twice the log).
"""

from __future__ import annotations

import math
import os
from typing import Any

from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario.messages import ScenarioError

#: Generating, validating and simulating one agent of a generated team, log aside: the
#: raw table and the typed scenario (2.4 kB measured with tracemalloc), the team's arrays,
#: graphs and pair search (5 kB from peak RSS at 10,000 agents), with a margin.
BYTES_PER_AGENT = 12 * 2**10
#: Per logged sample of a streamed run: closest-pair statistics (24 B) and the time grid
#: (8 B, built twice over), with a margin.
STREAMED_SAMPLE_BYTES = 64
#: Per logged sample on the reference path: the per-sample arrays' headers in the lists.
REFERENCE_SAMPLE_OVERHEAD = 8 * 112


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now (None if it cannot be known)."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:  # psutil missing or unsupported here
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def show_bytes(n: float) -> str:
    """1536 → "1.5 kB", 3.2e12 → "3.2 TB" (powers of 1024)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1024 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PB"  # pragma: no cover - the loop returns


def check_team_size(n: int, what: str = "--agents") -> None:
    """Refuse a generated team of ``n`` agents that cannot fit in the available memory."""
    need = n * BYTES_PER_AGENT
    avail = available_memory()
    if avail is not None and need > avail:
        most = max(2, avail // BYTES_PER_AGENT)
        raise QuadmanipInputError(
            f"{what}: {n} agents need about {show_bytes(need)} of memory "
            f"({show_bytes(BYTES_PER_AGENT)} each to generate, validate and simulate), but "
            f"this machine has {show_bytes(avail)} available; use at most about {most} agents"
        )


def log_samples(scn: Any) -> int:
    """How many samples the run logs at most (arithmetic: no time grid is built)."""
    ctl, out = scn.control, scn.output
    if ctl.rate is None:
        return int(math.floor(scn.duration / out.sample_dt + 1e-9)) + 3
    n_periods = int(math.floor(scn.duration * ctl.rate + 1e-9))
    every = max(1, int(round(out.sample_dt * ctl.rate)))
    return n_periods // every + 2


def _fast_path_possible(scn: Any) -> bool:
    from quadmanip.scenario.runnable import fast_path_obstacle

    return fast_path_obstacle(scn) is None


def log_bytes(scn: Any, n_joints: int) -> tuple[int, int, bool]:
    """(bytes the run needs for its log, bytes of the log itself, whether it is streamed)."""
    from quadmanip.sim.fast.record import AUTO_STREAM_BYTES, CHUNK_BYTES, sample_bytes

    n_dof = 6 + n_joints
    width = 2 * n_dof
    if scn.control.rate is None:  # the φ_d filter and the law's memory are logged too
        from quadmanip.control.laws import make_law

        width += 3 + make_law(scn.control.law).memory_size(n_dof)
    samples = log_samples(scn)
    per_sample = sample_bytes(scn.n_agents, width, n_joints)
    total = samples * per_sample
    stream = scn.output.stream
    if _fast_path_possible(scn):
        streamed = stream is True or (stream == "auto" and total > AUTO_STREAM_BYTES)
        if streamed:
            return min(total, CHUNK_BYTES) + samples * STREAMED_SAMPLE_BYTES, total, True
        return total, total, False
    return 2 * total + samples * REFERENCE_SAMPLE_OVERHEAD, total, False


def check_log_memory(scn: Any, n_joints: int) -> None:
    """Refuse a run whose log (samples × agents × channels) cannot fit in memory."""
    need, total, streamed = log_bytes(scn, n_joints)
    avail = available_memory()
    if avail is None or need <= avail:
        return
    samples = log_samples(scn)
    how = (
        f"streamed to disk ({show_bytes(total)} in all), it still keeps {show_bytes(need)} "
        "of per-sample statistics in memory"
        if streamed
        else f"the log needs about {show_bytes(need)} in memory"
    )
    fit = scn.output.sample_dt * need / (0.5 * avail)
    can_stream = not streamed and _fast_path_possible(scn)
    raise ScenarioError(
        "output.sample_dt",
        f"{samples} logged samples ({scn.duration:g} s every {scn.output.sample_dt:g} s) of "
        f"{scn.n_agents} agents: {how}, but this machine has {show_bytes(avail)} available; "
        f"log less often (sample_dt >= {fit:.3g} s), shorten duration"
        + (", or stream the log to disk (output.stream = true)" if can_stream else ""),
    )
