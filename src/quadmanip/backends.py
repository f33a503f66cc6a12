"""What each simulation backend can run, decided once from plain values.

Two places ask: the scenario checks (:func:`quadmanip.scenario.runnable.check_backend`, so
``quadmanip check`` refuses ``solver.backend = "fast"`` wherever ``run`` would) and the
simulator (which falls back from the fast path to the reference path under "auto"). The
rule sits here, below both, so neither imports the other for it; it takes the control
law's name, not a scenario.
"""

from __future__ import annotations

#: The control laws the compiled fast path implements (quadmanip.sim.fast.symbolic).
FAST_LAWS = ("simplified",)

__all__ = ["FAST_LAWS", "fast_path_obstacle"]


def fast_path_obstacle(law: str) -> str | None:
    """Why the compiled fast path cannot run a team under control law ``law`` here (None:
    it can): a law it does not implement, or no C compiler."""
    if law not in FAST_LAWS:
        return f"control.law = '{law}' (the fast path implements the simplified law (76)-(78))"
    from quadmanip.model.compiled import find_compiler

    if find_compiler() is None:
        return "no C compiler (or QUADMANIP_NO_COMPILE is set)"
    return None
