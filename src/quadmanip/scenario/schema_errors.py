"""pydantic's validation errors as one-line :class:`ScenarioError` messages with a fix."""

from __future__ import annotations

import difflib
import types
from collections.abc import Mapping
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from quadmanip.scenario.bounds import (
    ANGLE_MAX,
    ATOL_MAX,
    FORCE_MAX,
    GAIN_MAX,
    LENGTH_MAX,
    RATE_MAX,
    RTOL_MAX,
    SPEED_MAX,
    STEP_MIN,
    TIME_MAX,
)
from quadmanip.scenario.messages import (
    Loc,
    ScenarioError,
    child_type,
    dotted_path,
    is_model_type,
    is_sequence_type,
    show_value,
    suggest_key,
    table_name,
    tuple_length,
    type_at,
    unwrap_type,
    value_at,
)
from quadmanip.scenario.schema import Scenario

# --------------------------------------------------------------------------- hints
_STEPS = f"in [{STEP_MIN:g}, {TIME_MAX:g}]"
_HINTS = {
    "duration": f"give the run length in s, 0 < duration <= {TIME_MAX:g}, e.g. duration = 60.0",
    "name": 'give a short name, e.g. name = "my-run"',
    "seed": "give an integer, e.g. seed = 0",
    "control.rate": f"give the controller's sampling rate in Hz (> 0, <= {RATE_MAX:g}), or "
    "leave rate out for the continuous closed loop",
    "control.filter_time_constant": f"give a time constant in s (> 0, <= {TIME_MAX:g}), e.g. 0.05",
    "output.sample_dt": f"give a logging period in s, {_STEPS}, e.g. sample_dt = 0.02",
    "avoidance.detection_radius": "give the detection radius R in m, larger than "
    f"safe_distance and at most {LENGTH_MAX:g}, e.g. 8.0",
    "avoidance.safe_distance": "give the safe distance r in m, 0 < r < detection_radius, e.g. 2.0",
    "agents": "give one [[agents]] table per robot, each with position = [x, y, z]",
    "agents.position": f"give [x, y, z] in m, each within ±{LENGTH_MAX:g}, e.g. [0.0, 0.0, 5.0]",
    "agents.offset": "give the formation offset δ_i as [x, y, z] in m, each within "
    f"±{LENGTH_MAX:g}",
    "agents.euler": f"give [roll, pitch, yaw] in rad, each within ±{ANGLE_MAX:.4g} (4π)",
    "agents.velocity": f"give [vx, vy, vz] in m/s, each within ±{SPEED_MAX:g}",
    "agents.joints": f"give one angle in rad per joint, each within ±{ANGLE_MAX:.4g} (4π)",
    "agents.joint_target": f"give one angle in rad per joint, each within ±{ANGLE_MAX:.4g} (4π)",
    "robot.preset": "choose 'paper', 'physical' or 'three-joint'",
    "robot.thrust_min": f"give the per-rotor lower thrust limit in N, within ±{FORCE_MAX:g}",
    "robot.thrust_max": f"give the per-rotor upper thrust limit in N, within ±{FORCE_MAX:g}",
    "robot.joint_torque_limit": f"give the |u_α| bound in N·m (> 0, <= {FORCE_MAX:g})",
    "graph.weight": f"give the edge weight a_ij (> 0, <= {GAIN_MAX:g}), e.g. 0.5 (errata 12)",
    "graph.k": "give the number of neighbours, an integer >= 1",
    "graph.adjacency": "give an n x n matrix of non-negative weights, one row per agent, "
    f"each at most {GAIN_MAX:g}",
    "solver.rtol": f"give a relative tolerance in (0, {RTOL_MAX:g}], e.g. 1e-6",
    "solver.atol": f"give an absolute tolerance in (0, {ATOL_MAX:g}], e.g. 1e-8",
    "solver.max_step": f"give the largest step in s, {_STEPS}, e.g. 0.05",
    "solver.dt": f"give the fixed plant step in s, {_STEPS}, e.g. 1e-3",
    "joint_reference.ramp_duration": f"give the ramp length in s (> 0, <= {TIME_MAX:g}), e.g. 5.0",
    "joint_reference.switch_time": f"give the time in s (>= 0, <= {TIME_MAX:g}) when α_d "
    "switches on",
    "control.consensus_soft_start": f"give the soft-start time in s (>= 0, <= {TIME_MAX:g}; "
    "0 = the paper's step)",
}


def _range_text(loc: Loc) -> str | None:
    """The allowed range of the number at ``loc`` from the schema, e.g. "in (0, 1e+06]"."""
    if not loc:
        return None
    metadata: list[Any] = []
    parent = unwrap_type(type_at(loc[:-1])) if len(loc) > 1 else Scenario
    if is_model_type(parent) and isinstance(loc[-1], str) and loc[-1] in parent.model_fields:
        metadata += parent.model_fields[loc[-1]].metadata
    tp = type_at(loc)
    while get_origin(tp) is Annotated or (get_origin(tp) in (Union, types.UnionType)):
        args = get_args(tp)
        if get_origin(tp) is Annotated:
            metadata += [m for a in args[1:] for m in getattr(a, "metadata", [a])]
            tp = args[0]
        else:
            tp = next((a for a in args if a is not type(None)), None)
    lo = next(((getattr(m, k), k) for m in metadata for k in ("gt", "ge") if hasattr(m, k)), None)
    hi = next(((getattr(m, k), k) for m in metadata for k in ("lt", "le") if hasattr(m, k)), None)
    if lo is None:
        return None if hi is None else f"{'<' if hi[1] == 'lt' else '<='} {hi[0]:g}"
    if hi is None:
        return f"{'>' if lo[1] == 'gt' else '>='} {lo[0]:g}"
    return f"in {'(' if lo[1] == 'gt' else '['}{lo[0]:g}, {hi[0]:g}{')' if hi[1] == 'lt' else ']'}"


def _hint(loc: Loc, default: str) -> str:
    names = [p for p in loc if isinstance(p, str)]
    if names and names[0] == "velocity_graph":
        names[0] = "graph"
    return _HINTS.get(".".join(names), default)


# --------------------------------------------------------------------------- pydantic errors
def _problem_from_pydantic(err: Mapping[str, Any], raw: dict) -> ScenarioError:
    """Turn pydantic's first error into a one-line :class:`ScenarioError`."""
    loc: Loc = tuple(err.get("loc", ()))
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    value = err.get("input")
    tp = unwrap_type(type_at(loc)) if loc else Scenario

    if kind == "extra_forbidden":
        parent = unwrap_type(type_at(loc[:-1])) if len(loc) > 1 else Scenario
        options = parent.model_fields.keys() if is_model_type(parent) else ()
        what = "table" if isinstance(value, dict) else "key"
        where = f" in {table_name(loc[:-1])}" if len(loc) > 1 else ""
        return ScenarioError(
            dotted_path(loc),
            f"unknown {what} '{loc[-1]}'{where}; {suggest_key(str(loc[-1]), options)}",
        )
    if kind == "missing":
        if loc and isinstance(loc[-1], int):  # a short fixed-length tuple
            parent_loc = loc[:-1]
            n = tuple_length(unwrap_type(type_at(parent_loc)))
            got = value_at(raw, parent_loc)
            count = len(got) if isinstance(got, list) else loc[-1]
            return ScenarioError(
                dotted_path(parent_loc),
                f"expected {n} numbers, got {count}; {_hint(parent_loc, f'give {n} numbers')}",
            )
        key = loc[-1] if loc else "?"
        where = table_name(loc[:-1])
        if is_model_type(tp):
            return ScenarioError(
                dotted_path(loc),
                f"required table [{dotted_path(loc)}] is missing; add it "
                f"(it needs: {', '.join(_required(tp)) or 'nothing'})",
            )
        return ScenarioError(
            dotted_path(loc),
            f"required key '{key}' is missing in {where}; {_hint(loc, f'add {key} = ...')}",
        )
    if kind in ("too_short", "too_long"):
        n = tuple_length(tp)
        actual = ctx.get("actual_length", "?")
        if n is not None:
            return ScenarioError(
                dotted_path(loc), f"expected {n} numbers, got {actual}; {_hint(loc, f'give {n}')}"
            )
        bound = ctx.get("min_length" if kind == "too_short" else "max_length")
        need = "at least" if kind == "too_short" else "at most"
        return ScenarioError(
            dotted_path(loc),
            f"needs {need} {bound} entries, got {actual}; {_hint(loc, 'fix the list')}",
        )
    numbers = {
        "greater_than": ("must be greater than", "gt"),
        "greater_than_equal": ("must be at least", "ge"),
        "less_than": ("must be less than", "lt"),
        "less_than_equal": ("must be at most", "le"),
    }
    if kind in numbers:
        words, key = numbers[kind]
        bound = ctx.get(key)
        bound_s = f"{bound:g}" if isinstance(bound, int | float) else str(bound)
        span = _range_text(loc) or f"{key} {bound_s}"
        return ScenarioError(
            dotted_path(loc),
            f"{words} {bound_s}, got {show_value(value)}; {_hint(loc, f'use a number {span}')}",
        )
    if kind == "finite_number":
        return ScenarioError(
            dotted_path(loc),
            f"must be a finite number, got {show_value(value)} (TOML allows nan and inf, "
            f"a scenario does not); {_hint(loc, 'give a finite number')}",
        )
    if kind.startswith(("float_", "int_")):
        expected = "a whole number" if kind.startswith("int") else "a number"
        fix = _hint(loc, f"write {expected} without quotes")
        return ScenarioError(
            dotted_path(loc), f"expected {expected}, got {show_value(value)}; {fix}"
        )
    if kind.startswith("bool_"):
        return ScenarioError(
            dotted_path(loc),
            f"expected true or false, got {show_value(value)}; write true or false",
        )
    if kind.startswith("string_"):
        return ScenarioError(
            dotted_path(loc),
            f"expected a string, got {show_value(value)}; "
            f"{_hint(loc, 'write it in double quotes')}",
        )
    if kind == "literal_error":
        choices = [a for a in get_args(tp)] if get_origin(tp) is Literal else []
        choices = choices or list(ctx.get("choices", []))  # a registered kind's names
        fix = f"choose one of {ctx.get('expected', choices)}"
        if "kind" in ctx:
            fix += ", or register your own in a plugin file (docs/extending.md)"
        close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1, cutoff=0.6)
        if close:
            fix = f"did you mean '{close[0]}'? ({fix})"
        return ScenarioError(dotted_path(loc), f"unknown choice {show_value(value)}; {fix}")
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return ScenarioError(
            dotted_path(loc),
            f"expected a table, got {show_value(value)}; write it as a [{dotted_path(loc)}] "
            "section or an inline table {key = value, ...}",
        )
    if kind in ("list_type", "tuple_type", "iterable_type"):
        inner = unwrap_type(child_type(tp, 0)) if tp is not None else None
        if is_model_type(inner):
            fix = f"write one [[{dotted_path(loc)}]] section per entry"
        else:
            fix = _hint(loc, "write a list in brackets, e.g. [1.0, 2.0]")
        return ScenarioError(dotted_path(loc), f"expected a list, got {show_value(value)}; {fix}")
    if kind == "value_error":
        msg = str(err.get("msg", "")).removeprefix("Value error, ")
        return ScenarioError(dotted_path(loc), f"{msg}; {_hint(loc, 'fix the value')}")
    msg = str(err.get("msg", "invalid value"))
    msg = msg[:1].lower() + msg[1:]
    return ScenarioError(
        dotted_path(loc), f"{msg}, got {show_value(value)}; {_hint(loc, 'fix the value')}"
    )


def _required(model: type[BaseModel]) -> list[str]:
    return [name for name, f in model.model_fields.items() if f.is_required()]


def _check_plain_types(value: Any, tp: Any, loc: Loc) -> None:
    """Reject what pydantic's lax mode would coerce: "5" or true for a number, 1 for a bool."""
    if value is None:
        return
    tp = unwrap_type(tp)
    if is_model_type(tp):
        if isinstance(value, dict):
            for key, sub in value.items():
                field = tp.model_fields.get(key)
                if field is not None:
                    _check_plain_types(sub, field.annotation, loc + (key,))
        return
    if is_sequence_type(tp):
        if isinstance(value, list | tuple):
            for i, sub in enumerate(value):
                child = child_type(tp, i)
                if child is not None:
                    _check_plain_types(sub, child, loc + (i,))
        return
    if tp is float or tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            expected = "a number" if tp is float else "a whole number"
            raise ScenarioError(
                dotted_path(loc),
                f"expected {expected}, got {show_value(value)}; "
                f"{_hint(loc, f'write {expected} without quotes')}",
            )
    elif tp is bool and not isinstance(value, bool):
        raise ScenarioError(
            dotted_path(loc),
            f"expected true or false, got {show_value(value)}; write true or false",
        )


def validate_schema(raw: dict) -> Scenario:
    try:
        scn = Scenario.model_validate(raw)
    except ValidationError as exc:
        # A misspelt key shows up twice (unknown, and the real one missing): name the typo.
        errors = sorted(exc.errors(), key=lambda e: e.get("type") != "extra_forbidden")
        raise _problem_from_pydantic(errors[0] if errors else {}, raw) from None
    _check_plain_types(raw, Scenario, ())
    return scn
