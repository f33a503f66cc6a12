"""The closed loop of n agents: per-agent CasADi kernels, sparse cross-agent terms.

:func:`quadmanip.sim.simulate.simulate_run` runs every scenario here; ``solver.backend``
decides whether the kernels are compiled C (:mod:`.native`) or run in CasADi's virtual
machine (:mod:`.vm`). docs/performance.md has the design and the numbers.
"""

from __future__ import annotations
