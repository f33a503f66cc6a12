"""The fast closed-loop path: compiled per-agent kernels, sparse cross-agent terms.

``simulate`` uses it when ``solver.backend`` is "auto" (the default) and the scenario is
one it supports (see :func:`quadmanip.sim.fast.build.unsupported`), and falls back to
the reference numpy path otherwise. docs/performance.md has the design and the numbers.
"""

from __future__ import annotations

import warnings
from typing import Any

from quadmanip.errors import QuadmanipInputError


class FastPathWarning(UserWarning):
    """The fast path was asked for (or chosen) but cannot run: the reference path runs."""


def try_simulate_fast(scenario: Any, progress: Any = None, sink: Any = None) -> Any | None:
    """The fast path's Result, or None when the reference path should run instead.

    ``solver.backend = "fast"`` turns every reason for falling back into an error.
    ``sink`` streams the logged samples (see :mod:`quadmanip.io.stream`).
    """
    backend = scenario.solver.backend
    if backend == "reference":
        return None
    from quadmanip.scenario.runnable import check_backend
    from quadmanip.sim.fast.build import unsupported

    if backend == "fast":
        check_backend(scenario)  # the loader's check: refuses what the fast path cannot run
    elif unsupported(scenario) is not None:
        return None
    from quadmanip.sim.fast.native import NativeUnavailable
    from quadmanip.sim.fast.simulate import simulate_fast

    try:
        return simulate_fast(scenario, progress, sink=sink)
    except NativeUnavailable as exc:
        if backend == "fast":
            raise QuadmanipInputError(f"solver.backend: 'fast' is unavailable: {exc}") from None
        warnings.warn(f"{exc}; running the reference path", FastPathWarning, stacklevel=3)
        return None
