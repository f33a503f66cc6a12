"""A safety filter by its registered name and options (``[avoidance]``), checked.

:func:`make_filter` is the one place that turns ``avoidance.kind`` and its options into a
:class:`~.protocol.SafetyFilter`, for the scenario checks and the fast path alike. The
registered name stands for a factory (usually the class) called with keyword arguments:
``detection_radius`` and ``safe_distance`` (the ``[avoidance]`` fields) and ``offsets``
(the agents' δ, (n, 3)) if it takes them, and everything in ``[avoidance.options]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

from quadmanip import registry
from quadmanip.control.safety.agent import AgentFilter
from quadmanip.control.safety.protocol import SafetyFilter
from quadmanip.errors import QuadmanipInputError

__all__ = ["FIELDS", "REFERENCE_FILTERS", "make_filter", "parameters", "reference_path_obstacle"]

#: Options that are fields of ``[avoidance]`` itself (or, ``offsets``, the agents' δ);
#: the rest come from its ``options``.
FIELDS = ("detection_radius", "safe_distance", "offsets")
#: The filters the numpy test oracle implements (tests/oracle, on control.avoidance).
REFERENCE_FILTERS = ("apf",)


@runtime_checkable
class _Sensing(Protocol):
    """What both kinds of filter have: the radius they sense within."""

    radius: float


def parameters(name: str) -> dict[str, bool]:
    """The options the filter ``name`` takes, each with whether it is required."""
    return registry.parameters("safety", name, field="avoidance.kind")


def make_filter(
    name: str,
    detection_radius: float,
    safe_distance: float,
    options: Mapping[str, Any] | None = None,
    offsets: Any = None,
) -> SafetyFilter | AgentFilter:
    """The safety filter registered as ``name``, built from the options it takes: a
    pairwise force (:class:`SafetyFilter`) or a per-agent filter (:class:`AgentFilter`).

    An option it does not take, one it needs and is not given, a failing factory or an
    answer that is no :class:`SafetyFilter` is one line naming ``avoidance.<field>``.
    """
    params = parameters(name)
    kwargs: dict[str, Any] = {}
    for key, value in (("detection_radius", detection_radius), ("safe_distance", safe_distance)):
        if key in params:
            kwargs[key] = value
    if "offsets" in params and offsets is not None:  # the agents' formation offsets δ
        kwargs["offsets"] = offsets
    for key, value in (options or {}).items():
        if key == "offsets":
            raise QuadmanipInputError(
                "avoidance.options.offsets: a filter's offsets are the agents' own "
                "([[agents]] offset); remove it from options"
            )
        if key in FIELDS:
            raise QuadmanipInputError(
                f"avoidance.options.{key}: {key} is a field of [avoidance] itself; write "
                f"{key} = … there, not in options"
            )
        if key not in params:
            choices = [p for p in params if p not in FIELDS]
            raise QuadmanipInputError(
                f"avoidance.options.{key}: safety filter {name!r} has no option {key!r}; "
                + (f"its options are {', '.join(choices)}" if choices else "it takes none")
            )
        kwargs[key] = value
    for key, required in params.items():
        if required and key not in kwargs:
            raise QuadmanipInputError(
                f"avoidance.options.{key}: required for avoidance.kind = {name!r}"
            )
    flt = registry.construct(
        "safety",
        name,
        kwargs,
        field="avoidance.kind",
        noun="safety filter",
        protocol=_Sensing,
        members=("radius",),
        hint="subclass quadmanip.control.safety.PairFilter (or AgentFilterBase)",
    )
    if not isinstance(flt, (SafetyFilter, AgentFilter)):
        pair = ("reads_velocity", "pair_force", "pair_jacobian")
        missing = [m for m in pair if not hasattr(flt, m)]
        raise QuadmanipInputError(
            f"avoidance.kind: the {name!r} safety filter is neither a SafetyFilter (it has "
            f"no {', '.join(missing)}) nor an AgentFilter (it has no agent_correction); "
            "subclass quadmanip.control.safety.PairFilter or AgentFilterBase"
        )
    radius = getattr(flt, "radius", None)
    if (
        isinstance(radius, bool)
        or not isinstance(radius, (int, float))
        or not (math.isfinite(radius) and radius > 0.0)
    ):
        raise QuadmanipInputError(
            f"avoidance.kind: the {name!r} safety filter's radius must be a finite number "
            f"> 0 (m, how far it senses), got {radius!r}"
        )
    return flt


def reference_path_obstacle(name: str) -> str | None:
    """Why the numpy test oracle cannot run the safety filter ``name`` (None: it can)."""
    if name not in REFERENCE_FILTERS:
        return (
            f"avoidance.kind = '{name}' (the numpy oracle implements only "
            f"{' and '.join(repr(n) for n in REFERENCE_FILTERS)})"
        )
    return None
