"""The fast path's sparse graphs: the topologies of :mod:`quadmanip.control.topology`.

No n × n dense array: a team of 10,000 agents costs O(edges). The same topology objects
give the reference path's dense :class:`quadmanip.control.graph.Graph`, so the two paths
see the same graph entry for entry.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from quadmanip.control.topology import GraphSettings, adjacency_of, from_settings, laplacian

__all__ = ["laplacian", "sparse_adjacency"]


def sparse_adjacency(cfg: GraphSettings, positions: np.ndarray) -> sp.csr_matrix:
    """The weighted adjacency A of ``cfg`` (a ``[graph]``) for agents at ``positions``, CSR."""
    return adjacency_of(from_settings(cfg), positions, cfg.topology)
