"""What each simulation backend can run, decided once from plain values.

Two places ask: the scenario checks (:func:`quadmanip.scenario.runnable.check_backend`, so
``quadmanip check`` refuses a backend wherever ``run`` would) and the simulator (which
falls back from the fast path to the reference path under "auto"). The rules sit here,
below both, so neither imports the other for them; they take the control law's name, not
a scenario.
"""

from __future__ import annotations

from quadmanip.control import laws  # registers the built-in laws
from quadmanip.registry import names

#: The control laws the numpy reference path implements (quadmanip.control.scheme); the
#: compiled fast path runs every registered law (quadmanip.control.laws).
REFERENCE_LAWS = ("simplified", "full")

__all__ = ["REFERENCE_LAWS", "fast_path_obstacle", "laws", "reference_path_obstacle"]


def fast_path_obstacle(law: str) -> str | None:
    """Why the compiled fast path cannot run a team under control law ``law`` here (None:
    it can): a law nobody registered, or no C compiler."""
    if law not in names("law"):
        return (f"control.law = '{law}' is not a registered law "
                f"(registered: {', '.join(names('law'))})")
    from quadmanip.model.compiled import find_compiler

    if find_compiler() is None:
        return "no C compiler (or QUADMANIP_NO_COMPILE is set)"
    return None


def reference_path_obstacle(law: str) -> str | None:
    """Why the numpy reference path cannot run control law ``law`` (None: it can): it
    implements the paper's two laws only."""
    if law not in REFERENCE_LAWS:
        return (f"control.law = '{law}' (the reference path implements only "
                f"{' and '.join(repr(name) for name in REFERENCE_LAWS)})")
    return None
