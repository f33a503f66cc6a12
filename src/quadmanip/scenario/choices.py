"""Scenario fields whose choices are the names in :mod:`quadmanip.registry`.

``registered("topology")`` is a string type that accepts the name of any registered
topology: the built-ins, and whatever the scenario's ``plugins`` (or ``--plugin``) added
before validation. An unknown name is pydantic's ``literal_error`` with the choices, so
it reads like every other choice: "unknown choice 'wheell'; did you mean 'wheel'? …".
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

from pydantic import AfterValidator
from pydantic_core import PydanticCustomError

from quadmanip import registry

__all__ = ["TopologyName", "registered"]


def load_builtins(kind: str) -> None:
    """Import the modules that register the built-in parts of ``kind``."""
    if kind == "topology":
        import quadmanip.control.topology  # noqa: F401 - its import registers them
    elif kind == "safety":
        import quadmanip.control.safety  # noqa: F401 - registers "apf"
    elif kind == "disturbance":
        import quadmanip.sim.faults.wind  # noqa: F401 - registers "wind"
    elif kind == "exchange":
        import quadmanip.sim.faults.exchange  # noqa: F401 - ideal, delayed, lossy
    elif kind == "sensing":
        import quadmanip.sim.faults.sensing  # noqa: F401 - ideal, noise, range


def _words(names: list[str]) -> str:
    quoted = [f"'{name}'" for name in names]
    return " or ".join(quoted) if len(quoted) < 3 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def registered(kind: str) -> Any:
    """A ``str`` field that must name a registered part of ``kind``."""

    def check(value: str) -> str:
        load_builtins(kind)
        names = registry.names(kind)
        if value not in names:
            raise PydanticCustomError(
                "literal_error",
                "Input should be {expected}",
                {"expected": _words(names), "choices": names, "kind": kind},
            )
        return value

    return Annotated[str, AfterValidator(check)]


if TYPE_CHECKING:
    TopologyName = str
else:
    TopologyName = registered("topology")
