"""Scenarios: the typed :class:`Scenario` and the TOML loader with its checks."""

from quadmanip.scenario.loader import (
    apply_overrides,
    list_builtin,
    load_scenario,
    validate_scenario,
)
from quadmanip.scenario.schema import Scenario

__all__ = ["Scenario", "apply_overrides", "list_builtin", "load_scenario", "validate_scenario"]
