"""What every fault stage shares: seeded counter-based draws, a small cache, constants."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

# Distinct streams of the counter-based generators (arbitrary constants).
STREAM_NOISE = 0x4E4F
STREAM_DROP = 0x4452
STREAM_TURBULENCE = 0x5455
MAX_STALE_SLOTS = 2000  # a receiver looks back at most this many lost messages
CACHE_SIZE = 4096
RANGE_FADE = 0.1  # a sensing range's detection fades in over its outer 10 %
EPS = 1e-9


def counter_generator(seed: int, *counter: int) -> np.random.Generator:
    """A generator that depends only on (seed, counter…): the same numbers every time."""
    words = [int(seed) % 2**64, *(int(c) % 2**64 for c in counter)]
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(words)))


class LRU:
    """A small least-recently-used cache of arrays keyed by an integer."""

    def __init__(self, make: Callable[[int], np.ndarray], size: int = CACHE_SIZE) -> None:
        self.make, self.size = make, size
        self.data: OrderedDict[int, np.ndarray] = OrderedDict()

    def __call__(self, key: int) -> np.ndarray:
        hit = self.data.get(key)
        if hit is not None:
            self.data.move_to_end(key)
            return hit
        value = self.make(key)
        self.data[key] = value
        if len(self.data) > self.size:
            self.data.popitem(last=False)
        return value


def philox_uniform(seed: int, counter: tuple[int, ...], flat: np.ndarray) -> np.ndarray:
    """``counter_generator(seed, *counter).random(N).ravel()[flat]`` for any N > max(flat),
    computed only at ``flat`` (int64 indices into the row-major draws)."""
    from quadmanip.sim.faults.philox import uniform_at

    return uniform_at([int(seed) % 2**64, *(int(c) % 2**64 for c in counter)], flat)
