"""Safety filters: corrections of each agent's formation force from what it senses.

Two kinds. :mod:`.protocol`: a force between sensed pairs (:class:`SafetyFilter`:
``radius``, ``reads_velocity``, ``pair_force(pairs)``, an optional
``pair_jacobian(pairs)``): the paper's artificial potential (42)-(43), "apf" (:mod:`.apf`),
the default, and "apf_formation" (:mod:`.formation`, its radius cut per pair to the
formation's distance, so that it vanishes at the goal). :mod:`.agent`: a per-agent
filter (:class:`AgentFilter`: ``agent_correction(view)``), the distributed
control-barrier-function QP "cbf" (:mod:`.cbf`, on the batched solver of :mod:`.qp`;
docs/safety.md). All are registered
(kind "safety") on import; :func:`make_filter` builds one by name from a scenario's
``[avoidance]``. A user's filter is one file with ``@register("safety", NAME)``
(docs/extending.md); the simulator runs every registered filter, the numpy test oracle
(tests/oracle) the potential only.
"""

from __future__ import annotations

from quadmanip.control.safety import apf, cbf, formation
from quadmanip.control.safety.agent import (
    AgentCorrection,
    AgentFilter,
    AgentFilterBase,
    AgentView,
)
from quadmanip.control.safety.apf import ArtificialPotential
from quadmanip.control.safety.build import (
    REFERENCE_FILTERS,
    make_filter,
    parameters,
    reference_path_obstacle,
)
from quadmanip.control.safety.cbf import BarrierFilter
from quadmanip.control.safety.formation import FormationPotential
from quadmanip.control.safety.protocol import (
    PairFilter,
    PairView,
    SafetyFilter,
    numeric_pair_jacobian,
    pair_view,
)
from quadmanip.control.safety.qp import QPSolution, least_correction

__all__ = [
    "REFERENCE_FILTERS",
    "AgentCorrection",
    "AgentFilter",
    "AgentFilterBase",
    "AgentView",
    "ArtificialPotential",
    "BarrierFilter",
    "FormationPotential",
    "QPSolution",
    "PairFilter",
    "PairView",
    "SafetyFilter",
    "apf",
    "cbf",
    "formation",
    "least_correction",
    "make_filter",
    "numeric_pair_jacobian",
    "pair_view",
    "parameters",
    "reference_path_obstacle",
]
