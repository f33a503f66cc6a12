"""A topology by its registered name and options, and its checked sparse adjacency.

:func:`make_topology` is the one place that turns a name and options (``weight``, ``k``,
``adjacency``, ``[graph.options]``) into a :class:`~.protocol.Topology`, for the scenario
checks, the reference path's dense :class:`~quadmanip.control.graph.Graph` and the fast
path alike; :func:`adjacency_of` asks it for a team's graph and checks the answer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp

from quadmanip import registry
from quadmanip.control.topology.custom import validated
from quadmanip.control.topology.protocol import Topology
from quadmanip.errors import QuadmanipInputError

__all__ = [
    "GraphSettings",
    "adjacency_of",
    "from_settings",
    "laplacian",
    "make_topology",
    "parameters",
    "takers",
]

#: Options that are fields of ``[graph]`` itself; the rest come from ``[graph.options]``.
FIELDS = ("weight", "k", "adjacency", "directed")


class GraphSettings(Protocol):
    """What a scenario's ``[graph]`` holds (scenario.schema.GraphConfig has these fields)."""

    @property
    def topology(self) -> str: ...
    @property
    def weight(self) -> float: ...
    @property
    def k(self) -> int | None: ...
    @property
    def adjacency(self) -> Any: ...
    @property
    def options(self) -> Mapping[str, Any]: ...
    @property
    def directed(self) -> bool: ...


def parameters(name: str) -> dict[str, bool]:
    """The options the topology ``name`` takes, each with whether it is required."""
    return registry.parameters("topology", name, field="graph.topology")


def takers(option: str) -> list[str]:
    """The registered topologies that take ``option``."""
    return [name for name in registry.names("topology") if option in parameters(name)]


def make_topology(
    name: str,
    weight: float | None = None,
    *,
    k: int | None = None,
    adjacency: Any = None,
    options: Mapping[str, Any] | None = None,
    directed: bool = False,
) -> Topology:
    """The topology registered as ``name``, built from the options it takes.

    ``weight`` goes to those that take one (not "custom"); ``k``, ``adjacency`` and
    ``directed`` (when true) are passed when given, ``options`` always. An option it
    does not take, or one it needs and is not given, is one line naming
    ``graph.<option>``.
    """
    params = parameters(name)
    given: dict[str, Any] = {"k": k, "adjacency": adjacency, "directed": directed or None}
    kwargs = {key: value for key, value in given.items() if value is not None}
    if weight is not None and "weight" in params:
        kwargs["weight"] = weight
    for key, value in (options or {}).items():
        if key in FIELDS:
            raise QuadmanipInputError(
                f"graph.options.{key}: {key} is a field of [graph] itself; write {key} = … "
                "there, not in options"
            )
        if key not in params:
            choices = [p for p in params if p not in FIELDS]
            raise QuadmanipInputError(
                f"graph.options.{key}: topology {name!r} has no option {key!r}; "
                + (f"its options are {', '.join(choices)}" if choices else "it takes none")
            )
        kwargs[key] = value
    for key in kwargs:
        if key not in params:
            users = takers(key)
            raise QuadmanipInputError(
                f"graph.{key}: is given but topology = {name!r} does not use it; "
                + (
                    f"set topology = {' or '.join(map(repr, users))} to use it, or "
                    if users
                    else ""
                )
                + f"remove {key}"
            )
    for key, required in params.items():
        if required and key not in kwargs:
            where = f"graph.{key}" if key in FIELDS else f"graph.options.{key}"
            raise QuadmanipInputError(f"{where}: required for topology {name!r}")
    topology: Topology = registry.construct(
        "topology",
        name,
        kwargs,
        field="graph.topology",
        noun="topology",
        protocol=Topology,
        members=("adjacency", "adjacency_at", "directed", "time_varying"),
        hint="subclass quadmanip.control.topology.StaticTopology",
    )
    return topology


def from_settings(cfg: GraphSettings) -> Topology:
    """:func:`make_topology` of a scenario's ``[graph]``."""
    return make_topology(
        cfg.topology,
        cfg.weight,
        k=cfg.k,
        adjacency=cfg.adjacency,
        options=cfg.options,
        directed=bool(getattr(cfg, "directed", False)),
    )


def adjacency_of(topology: Topology, positions: Any, name: str = "") -> sp.csr_matrix:
    """The checked CSR adjacency of ``topology`` for agents at ``positions`` (n, dim).

    Checked as :func:`~.custom.validated` does (symmetric unless the topology is
    directed); a plugin's exception or malformed answer is one line naming its file.
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise QuadmanipInputError(
            f"graph.positions: must be a finite (n, dim) array, one row per agent, "
            f"got shape {p.shape}"
        )
    n = p.shape[0]
    file = registry.plugin_file("topology", name) if name else None
    try:
        a = topology.adjacency(p)
    except QuadmanipInputError:
        raise
    except Exception as exc:
        if file is None:
            raise
        raise QuadmanipInputError(
            f"graph.topology: the {name!r} topology failed on {n} agents: "
            f"{registry.describe_failure(exc, file)}"
        ) from None
    subject = f"the {name!r} topology's adjacency " if file is not None else ""
    if not (sp.issparse(a) or isinstance(a, np.ndarray)) or a.shape != (n, n):
        shape = getattr(a, "shape", type(a).__name__)
        raise QuadmanipInputError(
            f"graph.topology: {subject or 'the adjacency '}is {shape} for {n} agents; "
            "adjacency(positions) must return an n x n scipy.sparse matrix"
        )
    return validated(
        a,
        "graph.topology" if file is not None else "graph.adjacency",
        subject,
        symmetric=not topology.directed,
    )


def laplacian(adjacency: sp.csr_matrix) -> sp.csr_matrix:
    """L = D − A (Sec. 2.1), sparse; D holds the row sums (in-degrees of a directed graph)."""
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    lap = (sp.diags(degree) - adjacency).tocsr()
    lap.sort_indices()
    return lap
