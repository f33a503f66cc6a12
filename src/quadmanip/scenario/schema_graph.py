"""The scenario's communication graphs: ``[graph]`` (A) and ``[velocity_graph]`` (B)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from quadmanip.scenario.bounds import GAIN_MAX, GainOrZero, Weight, span
from quadmanip.scenario.choices import TopologyName

__all__ = ["GraphConfig"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class GraphConfig(_Section):
    """A communication graph: a named topology with one weight, or an explicit adjacency."""

    # Any registered topology (quadmanip.control.topology, and the plugins' ones).
    topology: TopologyName = "ring"
    weight: GainOrZero = Field(default=0.5, description=f"edge weight a_ij, {span(0, GAIN_MAX)}")
    adjacency: list[list[Weight]] | None = Field(
        default=None, description=f"topology = 'custom': n x n weights, each in {span(0, GAIN_MAX)}"
    )
    k: int | None = Field(
        default=None, ge=1, le=10**6, description="topology = 'k_nearest': in [1, n - 1]"
    )
    options: dict[str, Any] = Field(
        default={}, description="the topology's other options, e.g. center for 'star'"
    )
    # topology = 'custom': the adjacency may be asymmetric (a_ij > 0: agent i hears agent
    # j); every agent must then be reachable from a root (from the pinned agents when the
    # scenario has a [reference]); docs/transport.md
    directed: bool = False
