"""A scenario's warnings: collected while it is validated, emitted once it has passed.

:func:`~quadmanip.scenario.load_scenario` validates inside :func:`collected`, so a scenario
that is then refused prints its error alone, and calls :func:`emit` after the last check.
Each warning about a scenario field (the paper preset's impossible inertia,
:class:`~quadmanip.errors.PhysicalConsistencyWarning`; gains that break Theorem 4.4,
:class:`~quadmanip.errors.TheoremConditionWarning`) is issued again at the scenario file
and the line of that field (:func:`warnings.warn_explicit`), its message worded like the
loader's errors: ``<file>: <field> (line N): <what>; <what to do>``. Any other warning
is passed on unchanged. The caller's warning filters apply when they are emitted.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from quadmanip.errors import PhysicalConsistencyWarning, TheoremConditionWarning, one_line

#: The categories that are about a scenario field.
SCENARIO_WARNINGS: tuple[type[Warning], ...] = (
    PhysicalConsistencyWarning,
    TheoremConditionWarning,
)

_KEPT_FOR_PAPER = "; kept only to reproduce the paper"
_FIELD_HEAD = re.compile(r"^([a-z_]+(?:\.[a-z_0-9]+)+)(?:/[a-z_0-9]+)*: ")

#: ``where(field)``: the line of a dotted field in the scenario file, and whether an
#: override (not the file) set it.
Where = Callable[[str], tuple[int | None, bool]]


@contextmanager
def collected() -> Iterator[list[warnings.WarningMessage]]:
    """Record, and hold back, every warning raised inside the block."""
    with warnings.catch_warnings(record=True) as caught:
        for category in SCENARIO_WARNINGS:  # whatever the filters: they apply in emit()
            warnings.filterwarnings("always", category=category)
        yield caught


def _physical(message: str, preset: str) -> tuple[str, str]:
    """(field, detail) of the paper preset's inertia warning, in scenario terms."""
    problem = message.partition(_KEPT_FOR_PAPER)[0]
    name, sep, rest = problem.partition(": ")  # "<spec name>: <field> <problem>"
    problem = rest if sep and " " not in name else problem
    return "robot.preset", (
        f"the '{preset}' preset's {problem}{_KEPT_FOR_PAPER} (preset = 'physical' is a real "
        "airframe; robot.strict = true, --strict or strict=True makes this an error)"
    )


def _field_of(message: str) -> tuple[str, str, str]:
    """(field shown, field to locate, detail) of a message that starts with a dotted field."""
    head = _FIELD_HEAD.match(message)
    if head is None:
        return "", "", message
    shown = message[: head.end() - 2]
    return shown, head.group(1), message[head.end() :]


def emit(caught: list[warnings.WarningMessage], label: str, where: Where, preset: str) -> None:
    """Issue the collected warnings again, located in the scenario file ``label``."""
    for record in caught:
        category = record.category
        message = str(record.message)
        if not issubclass(category, SCENARIO_WARNINGS):
            warnings.warn_explicit(
                record.message, category, record.filename, record.lineno, source=record.source
            )
            continue
        if issubclass(category, PhysicalConsistencyWarning):
            shown, detail = _physical(message, preset)
            field = shown
        else:
            shown, field, detail = _field_of(message)
        line, override = where(field) if field else (None, False)
        place = " (override)" if override else (f" (line {line})" if line is not None else "")
        head = f"{label}: {shown}{place}" if shown else label
        warnings.warn_explicit(
            one_line(f"{head}: {detail}"),
            category,
            filename=label,
            lineno=line or 1,
            module=label,
        )
