"""Which simulation backend runs a scenario, decided once from plain values.

Two places ask: the scenario checks (:func:`quadmanip.scenario.runnable.check_backend`, so
``quadmanip check`` refuses a backend wherever ``run`` would) and the simulator. The rules
sit here, below both, so neither imports the other for them; they take the control law's
name and the backend's, not a scenario.

Every backend runs the same CasADi functions (the laws of :mod:`quadmanip.control.laws`
composed by :mod:`quadmanip.sim.fast.symbolic`): "compiled" as C kernels
(:mod:`quadmanip.sim.fast.native`), "casadi-vm" in CasADi's virtual machine
(:mod:`quadmanip.sim.fast.vm`), "auto" compiled where a C compiler is found, else the VM.
"fast" is the old name of "compiled". The numpy transcription of the laws that
"reference" used to run is a test oracle now (tests/oracle/).
"""

from __future__ import annotations

from quadmanip.control import laws  # registers the built-in laws
from quadmanip.registry import names

#: The values of ``solver.backend`` (and the old name "fast" of "compiled").
BACKENDS = ("auto", "compiled", "casadi-vm")
ALIASES = {"fast": "compiled"}

__all__ = [
    "ALIASES",
    "BACKENDS",
    "backend_obstacle",
    "fast_path_obstacle",
    "laws",
    "resolve_backend",
]

REFERENCE_REFUSED = (
    "'reference' is gone: the numpy path is now a test oracle (tests/oracle/); "
    f"use {', '.join(repr(b) for b in BACKENDS)} (or 'fast', the old name of 'compiled')"
)


def backend_obstacle(backend: str) -> str | None:
    """Why ``solver.backend = backend`` cannot run here (None: it can): "reference" (the
    numpy path is a test oracle now), an unknown name, or "compiled" without a C compiler."""
    if backend == "reference":
        return REFERENCE_REFUSED
    name, backend = backend, ALIASES.get(backend, backend)
    if backend not in BACKENDS:
        return f"'{name}' is not a backend (choices: {', '.join(BACKENDS)})"
    if backend == "compiled":
        from quadmanip.model.compiled import find_compiler

        if find_compiler() is None:
            return (
                f"'{name}' cannot run this scenario: no C compiler (or "
                "QUADMANIP_NO_COMPILE is set); use 'casadi-vm' or 'auto'"
            )
    return None


def resolve_backend(backend: str) -> str:
    """The backend that runs for ``solver.backend = backend``: "compiled" or "casadi-vm"
    ("auto": compiled where a C compiler is found). Call after :func:`backend_obstacle`."""
    backend = ALIASES.get(backend, backend)
    if backend == "auto":
        from quadmanip.model.compiled import find_compiler

        return "compiled" if find_compiler() is not None else "casadi-vm"
    return backend


def fast_path_obstacle(law: str, backend: str = "auto") -> str | None:
    """Why the closed loop cannot run a team under control law ``law`` on ``backend``
    (None: it can): a law nobody registered, or the backend's own obstacle."""
    if law not in names("law"):
        return (
            f"control.law = '{law}' is not a registered law (registered: {', '.join(names('law'))})"
        )
    return backend_obstacle(backend)
