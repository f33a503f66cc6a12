"""The control law's own parameters from the scenario: ``[control.law_parameters]``.

A law declares its parameters (:class:`quadmanip.control.laws.Parameter`: a length, −1
for one per joint, and a default); the scenario may set any of them by name, e.g.
``[control.law_parameters] k_att = [300, 300, 200]`` for the ``pd-gravity`` plugin. Each
value is a number (the same for every entry) or a list of the parameter's length, finite
and within ±:data:`~quadmanip.scenario.bounds.GAIN_MAX`. Checked here once, so ``check``
refuses what the simulator would.
"""

from __future__ import annotations

import math
from typing import Any

from quadmanip.scenario.bounds import GAIN_MAX
from quadmanip.scenario.messages import ScenarioError

__all__ = ["check_law_parameters", "law_parameter_values"]


def law_parameter_values(
    law_name: str, given: dict[str, Any], n_joints: int
) -> dict[str, tuple[float, ...]]:
    """The checked values of ``given`` for the law ``law_name``, each as a tuple of its
    length; raises :class:`ScenarioError` naming ``control.law_parameters.NAME``."""
    from quadmanip.control.laws import make_law

    declared = make_law(law_name).parameters
    out: dict[str, tuple[float, ...]] = {}
    for name, value in given.items():
        field = f"control.law_parameters.{name}"
        if name not in declared:
            have = ", ".join(sorted(declared)) or "none"
            raise ScenarioError(
                field,
                f"not a parameter of the law '{law_name}' (its parameters: {have}); remove "
                "it, or choose the law that takes it with control.law",
            )
        size = declared[name].size
        length = n_joints if size < 0 else size
        values = value if isinstance(value, list) else [value]
        if isinstance(value, list) and len(values) != length:
            raise ScenarioError(
                field,
                f"needs {length} value(s) (or one number for all), got {len(values)}",
            )
        numbers: list[float] = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ScenarioError(field, f"must be a number or a list of numbers, got {v!r}")
            if not math.isfinite(v) or abs(v) > GAIN_MAX:
                raise ScenarioError(field, f"{v!r} is not a finite number within ±{GAIN_MAX:g}")
            numbers.append(float(v))
        out[name] = tuple(numbers * length if len(numbers) == 1 else numbers)
    return out


def check_law_parameters(scn: Any, n_joints: int) -> None:
    """Refuse a ``[control.law_parameters]`` entry the scenario's law does not take."""
    law_parameter_values(scn.control.law, dict(scn.control.law_parameters), n_joints)
