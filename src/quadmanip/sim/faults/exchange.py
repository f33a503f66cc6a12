"""The message exchange: what neighbours hear of each other (p, ṗ and the arm's s_α).

* **Delay** τ: agent i knows j's own estimate at t − τ, read from a :class:`History` of
  the run (the dense output of accepted solver steps in continuous runs, the control
  samples in sampled ones; before t = 0 the initial state).
* **Drops**: messages go out once per slot (a control sample, or 1/``message_rate`` in
  continuous runs); each one on each directed link is lost with probability p, decided by
  :class:`Drops` from a counter-based generator of (seed, slot). A receiver whose message
  is lost keeps the last one it got.

:func:`message_times` turns both into the time s whose state a receiver holds, per link;
it works on any array of links: the (n, n) matrix of the reference path or the directed
edge list of the fast path, which draws the same numbers at the edges' indices only.

**The protocol** (kind "exchange", :class:`Exchange`): ``message_times(t)`` -> per link,
the time s ≤ t whose state of the sender the receiver holds (t: current); both paths
correct the messages by what the receivers hold at those times. Registered: "ideal"
(every message current), "delayed" (τ = ``faults.message_delay``) and "lossy" (drops with
``faults.drop_probability``, and the delay if any); the fault stages pick one from
``[faults]`` (:func:`exchange_for`). Not a scenario choice yet.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from quadmanip.registry import lookup, register
from quadmanip.sim.faults.common import (
    EPS,
    LRU,
    MAX_STALE_SLOTS,
    STREAM_DROP,
    counter_generator,
    philox_uniform,
)


class History:
    """The run's states so far, for delayed and held messages.

    Continuous runs add each accepted step's dense output, sampled runs each control
    sample (linear interpolation between samples). A time past what is known is blended
    linearly between the last known state and the state being evaluated; before the
    first entry the first state holds.
    """

    def __init__(self, t0: float, x0: np.ndarray, window: float) -> None:
        self.window = window
        self.ends: list[float] = [t0]
        self.items: list[Any] = [(t0, x0.copy())]  # (t, x) points or (t0, t1, interp)
        self.t_last, self.x_last = t0, x0.copy()

    def _prune(self) -> None:
        cut = bisect_left(self.ends, self.t_last - self.window)
        if cut > 64:
            del self.ends[: cut - 1]
            del self.items[: cut - 1]

    def forget_before(self, t: float) -> None:
        """Drop what lies wholly before t (no lookup will reach back that far)."""
        cut = bisect_left(self.ends, t)
        if cut > 64:
            del self.ends[: cut - 1]
            del self.items[: cut - 1]

    def add_point(self, t: float, x: np.ndarray) -> None:
        if t <= self.t_last:
            if t == self.t_last:
                self.items[-1] = (t, x.copy())
                self.x_last = x.copy()
            return
        self.ends.append(t)
        self.items.append((t, x.copy()))
        self.t_last, self.x_last = t, x.copy()
        self._prune()

    def add_segment(self, t0: float, t1: float, interp: Any, x1: np.ndarray) -> None:
        self.ends.append(t1)
        self.items.append((t0, t1, interp))
        self.t_last, self.x_last = t1, x1.copy()
        self._prune()

    def at(self, s: float, t_now: float, x_now: np.ndarray) -> np.ndarray:
        """The state at time s, while the state being evaluated is x_now at t_now."""
        if s >= self.t_last:
            if s >= t_now:
                return x_now
            if t_now <= self.t_last:
                return self.x_last
            w = (s - self.t_last) / (t_now - self.t_last)
            return (1.0 - w) * self.x_last + w * x_now
        k = bisect_left(self.ends, s)
        item = self.items[k]
        if len(item) == 3:  # a solver step's dense output
            t0, _, interp = item
            return np.asarray(interp(max(s, t0))).reshape(self.x_last.shape)
        tb, xb = item
        if k == 0 or len(self.items[k - 1]) == 3:
            return xb
        ta, xa = self.items[k - 1]
        w = (s - ta) / (tb - ta)
        return (1.0 - w) * xa + w * xb


class Drops:
    """Which messages are lost in each slot: ``drops(slot)`` -> bool array over the links.

    ``flat`` None: the (n, n) matrix (row i receives from column j), drawn whole from
    ``counter_generator(seed, STREAM_DROP, slot)``; otherwise a vector over the links at
    those row-major indices i·n + j, the same numbers drawn only where needed.
    """

    def __init__(
        self, seed: int, probability: float, n: int, flat: np.ndarray | None = None
    ) -> None:
        self.seed, self.p, self.n = int(seed), float(probability), n
        self.flat = flat
        self._cache = LRU(self._draw)

    def _draw(self, slot: int) -> np.ndarray:
        if self.flat is None:
            u = counter_generator(self.seed, STREAM_DROP, slot).random((self.n, self.n))
        else:
            u = philox_uniform(self.seed, (STREAM_DROP, slot), self.flat)
        return u < self.p

    def __call__(self, slot: int) -> np.ndarray:
        return self._cache(slot)

    def pending(self, slot: int) -> np.ndarray:
        """The links lost in ``slot`` that matter (a copy; not i's own diagonal)."""
        lost = self(slot).copy()
        if self.flat is None:
            np.fill_diagonal(lost, False)
        return lost


def message_times(
    t: float, delay: float, rate: float, sampled: bool, drops: Drops | None, shape: tuple[int, ...]
) -> np.ndarray:
    """Per link, the time s whose state of the sender the receiver holds at t.

    t − τ while messages arrive; after losses, the last slot received: its sample time in
    sampled runs, the end of its slot in continuous ones (a received message stays live
    over its slot); with nothing received yet, t = 0.
    """
    s = np.full(shape, t - delay)
    if drops is None:
        return s
    k = int(math.floor(t * rate + EPS))
    pending = drops.pending(k)
    hold_shift = 0.0 if sampled else 1.0
    m = k - 1
    while pending.any() and m >= 0 and k - m <= MAX_STALE_SLOTS:
        got = pending & ~drops(m)
        s[got] = (m + hold_shift) / rate - delay
        pending &= ~got
        m -= 1
    s[pending] = 0.0 if m < 0 else (m + 1) / rate - delay  # nothing received yet
    return s


def drop_changes(drops: Drops, links: np.ndarray | bool, t_end: float, rate: float) -> list[float]:
    """Slot starts where some link's message goes from received to lost or back."""
    out = []
    prev = drops(0) & links
    for k in range(1, int(math.floor(t_end * rate + EPS)) + 1):
        cur = drops(k) & links
        if (cur != prev).any():
            out.append(k / rate)
        prev = cur
    return out


def message_counts(
    drops: Drops, links: np.ndarray | bool, t_end: float, rate: float
) -> dict[str, Any]:
    """Messages sent and lost on the links over [0, t_end] (at most 200,000 slots)."""
    slots = int(math.floor(t_end * rate + EPS)) + 1
    per_slot = int(np.broadcast_to(links, drops(0).shape).sum())
    total = dropped = 0
    for m in range(min(slots, 200_000)):
        total += per_slot
        dropped += int((drops(m) & links).sum())
    return {
        "sent": total,
        "dropped": dropped,
        "dropped_fraction": dropped / total if total else None,
        "rate_hz": rate,
    }


@runtime_checkable
class Exchange(Protocol):
    """A message-exchange model (registered with ``@register("exchange", NAME)``)."""

    def message_times(self, t: float) -> np.ndarray: ...


@register("exchange", "ideal")
@dataclass(frozen=True)
class IdealExchange:
    """Every message arrives at once: each receiver holds the sender's state at t."""

    shape: tuple[int, ...]

    def message_times(self, t: float) -> np.ndarray:
        return np.full(self.shape, float(t))


@register("exchange", "delayed")
@dataclass(frozen=True)
class DelayedExchange:
    """Every message arrives ``delay`` s late (``rate``, ``sampled``: when they go out)."""

    shape: tuple[int, ...]
    delay: float
    rate: float = 50.0
    sampled: bool = False

    def message_times(self, t: float) -> np.ndarray:
        return message_times(t, self.delay, self.rate, self.sampled, None, self.shape)


@register("exchange", "lossy")
@dataclass(frozen=True)
class LossyExchange:
    """Messages lost at random (``drops``, a :class:`Drops`), the rest ``delay`` s late."""

    shape: tuple[int, ...]
    drops: Drops
    rate: float
    sampled: bool
    delay: float = 0.0

    def message_times(self, t: float) -> np.ndarray:
        return message_times(t, self.delay, self.rate, self.sampled, self.drops, self.shape)


def exchange_for(
    shape: tuple[int, ...], delay: float, rate: float, sampled: bool, drops: Drops | None
) -> Exchange:
    """The registered exchange of today's ``[faults]`` settings: "lossy" with drops,
    else "delayed" with a delay, else "ideal"."""
    if drops is not None:
        return lookup("exchange", "lossy")(shape, drops, rate, sampled, delay)
    if delay > 0.0:
        return lookup("exchange", "delayed")(shape, delay, rate, sampled)
    return lookup("exchange", "ideal")(shape)
