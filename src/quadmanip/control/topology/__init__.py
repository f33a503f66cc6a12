"""Communication graphs (Sec. 2.1): the :class:`Topology` protocol and the built-ins.

One implementation, sparse: a topology registered under kind "topology"
(:mod:`quadmanip.registry`) is built by name with :func:`make_topology` and answers the
weighted adjacency of a team as ``scipy.sparse`` CSR (:func:`adjacency_of` checks it). The
built-ins are ring, complete, path, star (:mod:`.simple`), k_nearest (:mod:`.nearest`)
and custom (:mod:`.custom`); a user's file adds another with ``@register("topology",
NAME)`` (docs/extending.md). :class:`quadmanip.control.graph.Graph` is the dense view the
reference path uses; ``quadmanip.sim.fast.graphs`` the sparse one of the fast path.
"""

from __future__ import annotations

from quadmanip.control.topology import custom, nearest, simple
from quadmanip.control.topology.build import (
    GraphSettings,
    adjacency_of,
    from_settings,
    laplacian,
    make_topology,
    parameters,
    takers,
)
from quadmanip.control.topology.custom import Custom, validated
from quadmanip.control.topology.nearest import KNearest
from quadmanip.control.topology.protocol import StaticTopology, Topology, check_weight, from_edges
from quadmanip.control.topology.simple import Complete, Path, Ring, Star

BUILTINS = ("complete", "custom", "k_nearest", "path", "ring", "star")

__all__ = [
    "BUILTINS",
    "Complete",
    "Custom",
    "GraphSettings",
    "KNearest",
    "Path",
    "Ring",
    "Star",
    "StaticTopology",
    "Topology",
    "adjacency_of",
    "check_weight",
    "custom",
    "from_edges",
    "from_settings",
    "laplacian",
    "make_topology",
    "nearest",
    "parameters",
    "simple",
    "takers",
    "validated",
]
