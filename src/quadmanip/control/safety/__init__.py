"""Safety filters: a force between sensed pairs of agents added to each agent's command.

:mod:`.protocol` says what a filter is (:class:`SafetyFilter`: ``radius``,
``reads_velocity``, ``pair_force(pairs)``, an optional ``pair_jacobian(pairs)``); the
built-in is the paper's artificial potential (42)-(43), "apf" (:mod:`.apf`), registered
(kind "safety") on import; :func:`make_filter` builds one by name from a scenario's
``[avoidance]``. A user's filter is one file with ``@register("safety", NAME)``
(docs/extending.md); the simulator runs every registered filter, the numpy test oracle
(tests/oracle) the potential only.
"""

from __future__ import annotations

from quadmanip.control.safety import apf
from quadmanip.control.safety.apf import ArtificialPotential
from quadmanip.control.safety.build import (
    REFERENCE_FILTERS,
    make_filter,
    parameters,
    reference_path_obstacle,
)
from quadmanip.control.safety.protocol import (
    PairFilter,
    PairView,
    SafetyFilter,
    numeric_pair_jacobian,
    pair_view,
)

__all__ = [
    "REFERENCE_FILTERS",
    "ArtificialPotential",
    "PairFilter",
    "PairView",
    "SafetyFilter",
    "apf",
    "make_filter",
    "numeric_pair_jacobian",
    "pair_view",
    "parameters",
    "reference_path_obstacle",
]
