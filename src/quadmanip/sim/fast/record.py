"""Logged samples of a fast run, in preallocated arrays (no lists of per-sample arrays).

The number of samples is known before a run starts (the logging grid), so every series
is one ``(T, n, …)`` array filled in place and trimmed at the end: the log costs exactly
the memory of the result, never twice that. With a ``sink`` (a
:class:`quadmanip.io.stream.TrajectoryStream`, given by the caller: the simulator knows
no files) the arrays hold one chunk only and each full chunk goes to the sink, so the
memory of a run no longer grows with its length.

Per sample the recorder also keeps what the pair search found anyway: the closest pair
(distance and agents) and every pair within the safe distance r. A large team's summary
then needs no (T, n, n) distance array.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from quadmanip.sim.layout import POSITION, layout_of
from quadmanip.sim.result import Event
from quadmanip.sim.signals import Signals

if TYPE_CHECKING:  # the type only: importing the team would load its kernels and SciPy
    from quadmanip.sim.fast.team import Pairs

SERIES = (
    "time",
    "state",
    "euler_desired",
    "rotor_thrusts",
    "joint_torques",
    "joint_targets",
    "saturated",
    "joint_saturated",
)
#: A streamed run keeps at most about this many bytes of samples in memory.
CHUNK_BYTES = 64 * 2**20
#: output.stream = "auto" streams when the log would take more than this in memory.
AUTO_STREAM_BYTES = 256 * 2**20


@dataclass
class PairStats:
    """Per logged sample: the closest pair and the pairs within r."""

    min_distance: np.ndarray  # (T,) NaN for a single agent
    min_pair: np.ndarray  # (T, 2) int, −1 when undefined
    close: list[tuple[int, int, int, float]] = field(default_factory=list)  # (k, i, j, d)

    def window(self, start: int, stop: int) -> PairStats:
        """Samples start … stop − 1, renumbered from 0."""
        return PairStats(
            self.min_distance[start:stop],
            self.min_pair[start:stop],
            [(k - start, i, j, d) for k, i, j, d in self.close if start <= k < stop],
        )


def sample_bytes(n: int, width: int, p: int) -> int:
    """Bytes one logged sample of n agents takes in memory."""
    return n * (8 * (width + 3 + 4 + 2 * p) + 4 + p) + 8


class Recorder:
    """Samples of one run: ``record`` fills the next row of every series."""

    def __init__(
        self,
        capacity: int,
        n: int,
        width: int,
        n_dof: int,
        p: int,
        safe_distance: float,
        sink: Any = None,
        chunk_result: Callable[[dict[str, np.ndarray], PairStats], Any] | None = None,
        rotors: int = 4,
    ) -> None:
        self.n, self.width, self.n_dof, self.p = n, width, n_dof, p
        self.safe_distance = safe_distance
        self.sink, self.chunk_result = sink, chunk_result
        rows = capacity
        if sink is not None:
            rows = max(1, min(capacity, CHUNK_BYTES // sample_bytes(n, width, p)))
        self.rows = rows
        self.time = np.empty(rows)
        self.state = np.empty((rows, n, width))
        self.euler_desired = np.empty((rows, n, 3))
        self.rotor_thrusts = np.empty((rows, n, rotors))
        self.joint_torques = np.empty((rows, n, p))
        self.joint_targets = np.empty((rows, n, p))
        self.saturated = np.empty((rows, n, rotors), dtype=bool)
        self.joint_saturated = np.empty((rows, n, p), dtype=bool)
        self.pair_stats = PairStats(
            np.full(capacity, np.nan), np.full((capacity, 2), -1, dtype=np.int64)
        )
        self.count = 0  # samples logged
        self.flushed = 0  # of which already in the sink
        self._last_time = -math.inf
        self.events: list[Event] = []
        self.status = "completed"
        self.steps = 0
        self.rhs_evaluations = 0
        self.jacobian_evaluations = 0
        self.min_step_distance = math.inf

    @property
    def last_time(self) -> float:
        return self._last_time

    def _grow(self) -> None:
        """Double the rows (only if a run logs more than planned)."""
        extra = max(1, self.rows)
        for name in SERIES:
            arr = getattr(self, name)
            pad = np.empty((extra, *arr.shape[1:]), dtype=arr.dtype)
            setattr(self, name, np.concatenate([arr, pad]))
        self.rows += extra

    def _grow_stats(self) -> None:
        ps = self.pair_stats
        extra = max(1, len(ps.min_distance))
        ps.min_distance = np.concatenate([ps.min_distance, np.full(extra, np.nan)])
        ps.min_pair = np.concatenate([ps.min_pair, np.full((extra, 2), -1, dtype=np.int64)])

    def record(self, t: float, x: np.ndarray, sig: Signals, pairs: Pairs | None) -> None:
        k = self.count - self.flushed
        if k == self.rows:
            if self.sink is not None:
                self.flush()
                k = 0
            else:
                self._grow()
        if self.count == len(self.pair_stats.min_distance):
            self._grow_stats()
        self.time[k] = t
        self.state[k] = x
        self.euler_desired[k] = sig.control.euler_desired
        self.rotor_thrusts[k] = sig.actuation.rotor_thrusts
        self.joint_torques[k] = sig.actuation.joint_torques
        self.joint_targets[k] = sig.control.joint_targets
        self.saturated[k] = sig.actuation.saturated
        self.joint_saturated[k] = sig.actuation.joint_saturated
        if pairs is not None and self.n >= 2:
            self._pair_sample(self.count, x, pairs)
        self.count += 1
        self._last_time = float(t)

    def _pair_sample(self, k: int, x: np.ndarray, pairs: Pairs) -> None:
        ps = self.pair_stats
        if pairs.d2.size:
            c = pairs.closest()
            d2_min = float(pairs.d2[c])
            ps.min_distance[k] = math.sqrt(d2_min)
            ps.min_pair[k] = (pairs.i[c], pairs.j[c])
            r2 = self.safe_distance * self.safe_distance
            if not d2_min > r2:  # else no pair is within r (the usual sample); NaN: search
                for idx in np.flatnonzero(pairs.d2 <= r2):
                    d = math.sqrt(pairs.d2[idx])
                    ps.close.append((k, int(pairs.i[idx]), int(pairs.j[idx]), d))
        elif np.all(np.isfinite(x[:, POSITION])):
            from scipy.spatial import cKDTree

            tree = pairs.tree if pairs.tree is not None else cKDTree(x[:, POSITION])
            d, idx = tree.query(x[:, POSITION], k=2)
            i = int(np.argmin(d[:, 1]))
            j = int(idx[i, 1])
            ps.min_distance[k] = float(d[i, 1])
            ps.min_pair[k] = (min(i, j), max(i, j))

    def _window(self) -> dict[str, np.ndarray]:
        k = self.count - self.flushed
        return {name: getattr(self, name)[:k] for name in SERIES}

    def flush(self) -> None:
        """Hand the samples since the last flush to the sink."""
        if self.sink is None or self.count == self.flushed:
            return
        assert self.chunk_result is not None
        stats = self.pair_stats.window(self.flushed, self.count)
        self.sink.append(self.chunk_result(self._window(), stats))
        self.flushed = self.count

    def stop(self, event: Event) -> None:
        self.events.append(event)
        self.status = event.kind

    def series(self) -> dict[str, Any]:
        """The logged series: in-memory views, or (streamed) lazy reads from the file.

        Keys: time, q, qd, euler_desired, rotor_thrusts, joint_torques, joint_targets,
        saturated, joint_saturated.
        """
        layout = layout_of(self.n_dof)  # the state's [q, q̇] columns
        if self.sink is None:
            out: dict[str, Any] = self._window()
            out["q"], out["qd"] = layout.split(out.pop("state"))
        else:
            self.flush()
            out = dict(self.sink.finish())
            if "q" not in out:  # nothing was logged
                empty = self._window()
                q, qd = layout.split(empty.pop("state"))
                out = {**empty, "q": q, "qd": qd}
        count = self.count
        ps = self.pair_stats
        ps.min_distance, ps.min_pair = ps.min_distance[:count], ps.min_pair[:count]
        return out
