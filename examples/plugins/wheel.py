"""A wheel: the ring of the paper's Fig. 3b plus spokes from one hub agent to every other.

A plugin file for quadmanip (docs/extending.md walks through it). Loading it registers the
topology "wheel"; a scenario then picks it like a built-in::

    plugins = ["wheel.py"]          # relative to the scenario file

    [graph]
    topology = "wheel"
    weight = 0.5
    options = { hub = 0 }           # optional: which agent is the hub (default 0)

The hub hears everyone and everyone hears the hub, so the consensus of eq. (45) crosses
the team in two hops instead of n / 2 around the ring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology import StaticTopology, check_weight, from_edges
from quadmanip.errors import QuadmanipInputError
from quadmanip.registry import register


@register("topology", "wheel")
@dataclass(frozen=True)
class Wheel(StaticTopology):
    """Ring i ↔ i ± 1 (mod n) plus spokes ``hub`` ↔ j for every other agent j."""

    weight: float  # a_ij on every edge: the scenario's graph.weight
    hub: int = 0  # [graph.options] hub = …

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", check_weight(self.weight))

    def adjacency(self, positions: np.ndarray) -> sp.csr_matrix:
        n = len(positions)
        if isinstance(self.hub, bool) or not isinstance(self.hub, int) or not 0 <= self.hub < n:
            raise QuadmanipInputError(
                f"graph.options.hub: must be an agent index in [0, {n - 1}], got {self.hub!r}"
            )
        ring = np.arange(n) if n > 2 else np.arange(n - 1)
        spokes = np.delete(np.arange(n), self.hub)
        rows = np.concatenate([ring, np.full(spokes.size, self.hub)])
        cols = np.concatenate([(ring + 1) % n, spokes])
        return from_edges(rows, cols, self.weight, n)
