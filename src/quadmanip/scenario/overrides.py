"""Dotted-path overrides (``--set``, sweeps) applied to a scenario's raw tables."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, get_origin

import numpy as np

from quadmanip.scenario.limits import check_depth
from quadmanip.scenario.messages import (
    ScenarioError,
    child_type,
    dotted_path,
    is_model_type,
    is_sequence_type,
    parse_loc,
    show_value,
    suggest_key,
    unwrap_type,
)
from quadmanip.scenario.schema import Scenario


# --------------------------------------------------------------------------- overrides
def _plain(value: Any) -> Any:
    """numpy scalars/arrays and tuples → plain Python, as TOML would have given."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def apply_overrides(raw: dict, overrides: Mapping[str, Any] | None) -> dict:
    """A copy of ``raw`` with each dotted path of ``overrides`` set to its value.

    Paths follow the schema (``"graph.weight"``, ``"agents.0.position"``, ``"duration"``);
    list indices must exist. Missing tables on the way are created. An unknown path raises
    :class:`ScenarioError` naming it (with the nearest valid key).
    """
    check_depth(raw)  # before anything recursive (deepcopy, _plain) walks it
    for key, value in (overrides or {}).items():
        check_depth(value, prefix=parse_loc(key) if isinstance(key, str) else (), override=True)
    out = copy.deepcopy(raw)
    for key, value in (overrides or {}).items():
        _set_path(out, key, _plain(value))
    return out


def _set_path(root: dict, key: Any, value: Any) -> None:
    if not isinstance(key, str) or not key.strip() or any(p == "" for p in key.split(".")):
        raise ScenarioError(
            str(key),
            "is not a dotted key path; write it like 'graph.weight' or 'agents.0.position'",
            override=True,
        )
    parts = [p.strip() for p in key.split(".")]
    container: Any = root
    tp: Any = Scenario
    walked: list[str] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        here = dotted_path(walked) or "the top level"
        utp = unwrap_type(tp)
        if is_model_type(utp):
            fields = utp.model_fields
            if part not in fields:
                where = f" in [{dotted_path(walked)}]" if walked else ""
                raise ScenarioError(
                    key, f"unknown key '{part}'{where}; {suggest_key(part, fields)}", override=True
                )
            if not isinstance(container, dict):
                raise ScenarioError(
                    key,
                    f"'{here}' is not a table in the scenario "
                    f"(it is {show_value(container)}); "
                    f"override '{here}' as a whole",
                    override=True,
                )
            child = fields[part].annotation
            if last:
                container[part] = value
                return
            if container.get(part) is None:
                if is_model_type(unwrap_type(child)):
                    container[part] = {}
                elif isinstance(fields[part].default, list | tuple):
                    container[part] = list(fields[part].default)
                elif isinstance(fields[part].default, dict):  # options: a free table
                    container[part] = dict(fields[part].default)
                else:
                    raise ScenarioError(
                        key,
                        f"'{dotted_path([*walked, part])}' is not set in the scenario, so it "
                        "has no entries to index; override it as a whole",
                        override=True,
                    )
            container = container[part]
            tp = child
        elif get_origin(utp) is dict and isinstance(container, dict):
            # a free table (a part's options, a law's parameters): any key, one level
            if not last:
                raise ScenarioError(
                    key,
                    f"'{dotted_path([*walked, part])}' is an entry of the table '{here}'; "
                    f"stop the path there and give the entry's value",
                    override=True,
                )
            container[part] = value
            return
        elif is_sequence_type(utp):
            if not isinstance(container, list):
                raise ScenarioError(
                    key,
                    f"'{here}' is not a list in the scenario (it is {show_value(container)}); "
                    f"override '{here}' as a whole",
                    override=True,
                )
            n = len(container)
            if not part.isdigit():
                raise ScenarioError(
                    key,
                    f"'{part}' is not a list index for '{here}'; use an integer 0..{n - 1}",
                    override=True,
                )
            index = int(part)
            if index >= n:
                raise ScenarioError(
                    key,
                    f"index {index} is out of range: '{here}' has {n} entries; use 0..{n - 1}",
                    override=True,
                )
            child = child_type(utp, index)
            if last:
                container[index] = value
                return
            if child is None:
                raise ScenarioError(key, f"'{here}' has no entry {index}", override=True)
            container = container[index]
            tp = child
        else:
            raise ScenarioError(
                key,
                f"'{here}' is a single value, not a table or list; stop the path at '{here}'",
                override=True,
            )
        walked.append(part)
