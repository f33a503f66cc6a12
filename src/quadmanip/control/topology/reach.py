"""Who can learn what over a directed graph: reachability and hop distances.

a_ij > 0 means agent i hears agent j, so information flows j → i. Formation tracking
(docs/transport.md) needs every agent reachable from a pinned agent (a directed spanning
tree rooted at the pinned set); consensus without a leader needs some agent that reaches
all (a rooted spanning tree). For an undirected graph both reduce to connectivity.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, shortest_path

__all__ = ["hop_distances", "roots", "unreachable"]


def hop_distances(adjacency: sp.spmatrix, sources: Sequence[int]) -> np.ndarray:
    """The fewest hops from any of ``sources`` to each agent along j → i (a_ij > 0), (n,);
    ``inf`` where no path exists."""
    flow = sp.csr_matrix(adjacency).T.tocsr()  # row j: the agents that hear j
    flow.data = np.ones_like(flow.data)
    dist = shortest_path(flow, directed=True, unweighted=True, indices=list(sources))
    return np.asarray(np.min(np.atleast_2d(dist), axis=0))


def unreachable(adjacency: sp.spmatrix, sources: Sequence[int]) -> list[int]:
    """The agents that never hear, directly or relayed, from any of ``sources``."""
    return np.flatnonzero(~np.isfinite(hop_distances(adjacency, sources))).tolist()


def roots(adjacency: sp.spmatrix) -> list[int]:
    """The agents from which every agent can be reached (empty: no rooted spanning tree).

    Those of the one strongly connected component that hears no other; with two or more
    such components nobody reaches everyone. O(edges)."""
    a = sp.csr_matrix(adjacency)
    n = a.shape[0]
    if n == 0:
        return []
    count, labels = connected_components(a.T, directed=True, connection="strong")
    coo = a.tocoo()  # a_ij > 0: j → i
    crossing = labels[coo.row] != labels[coo.col]
    heard = np.zeros(count, dtype=bool)
    heard[labels[coo.row[crossing]]] = True  # component of i hears another component
    sources = np.flatnonzero(~heard)
    if len(sources) != 1:
        return []
    return np.flatnonzero(labels == sources[0]).tolist()
