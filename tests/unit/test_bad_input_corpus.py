"""A corpus of bad input (issue 10): every mutation of every built-in is refused cleanly.

Each built-in scenario's TOML is parsed, mutated and written back, and ``quadmanip check``
(in process, :func:`quadmanip.cli.main`) must either refuse it with exit 2 and exactly
one line on stderr that names the file and the field, with no traceback, or accept it
only if the value is legitimately valid: then the loaded value must equal it and lie
within the field's documented bounds (the schema's; a number field without both bounds
fails here). Mutations: every numeric field (those the built-in sets, the schema's
optional ones, and one entry of each list of fault tables) set to nan, inf, -1, 0, 1e308,
a string and a table; fixed-length vectors and per-joint lists of the wrong length;
an unknown key in every table; nesting hundreds deep; a file of 50 MB. Nothing simulates.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

import pytest
from pydantic import BaseModel

from quadmanip.cli import main
from quadmanip.scenario import Scenario, load_scenario

BUILTINS = ("example1", "example2", "example2-smooth")
#: One valid entry for each list of tables that the built-ins leave empty.
EXTRA_ENTRIES: dict[tuple[str, ...], dict[str, Any]] = {
    ("faults", "edge_loss"): {"edge": [0, 1], "time": 1.0},
    ("faults", "agent_failure"): {"agent": 3, "time": 1.0},
    ("faults", "wind", "gusts"): {"time": 1.0, "duration": 1.0, "velocity": [1.0, 0.0, 0.0]},
}
PER_JOINT = {"k_alpha1", "k_alpha2", "lambda_alpha", "joints", "joint_target"}
#: Index fields bounded by the team size (documented as "in [0, n - 1]").
BY_TEAM = {"agent", "edge", "k"}
VALUES: dict[str, Any] = {
    "nan": math.nan,
    "inf": math.inf,
    "-1": -1,
    "0": 0,
    "1e308": 1e308,
    "string": "five",
    "table": {"a": 1.0},
}


# ----------------------------------------------------------------- TOML and the schema
def dump(value: Any) -> str:
    """A TOML value (inline tables and arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else {math.inf: "inf", -math.inf: "-inf"}.get(value, repr(value))
        )
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {dump(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(dump(v) for v in value) + "]"
    raise TypeError(value)


def document(raw: dict) -> str:
    return "".join(f"{json.dumps(k)} = {dump(v)}\n" for k, v in raw.items())


def unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """(the bare type, its constraint metadata) through Annotated and Optional."""
    meta: list[Any] = []
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            args = get_args(tp)
            meta += [m for a in args[1:] for m in getattr(a, "metadata", [a])]
            tp = args[0]
        elif origin is Union or (origin is not None and origin.__name__ == "UnionType"):
            tp = next(a for a in get_args(tp) if a is not type(None))
        else:
            return tp, meta


def is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def is_number(tp: Any) -> bool:
    return tp is float or tp is int


def fill(model: type[BaseModel], raw: dict) -> None:
    """Write out every table, vector and per-joint list the scenario leaves to its default
    (the same scenario), so that each of them is there to mutate."""
    for name, field in model.model_fields.items():
        tp, _ = unwrap(field.annotation)
        origin = get_origin(tp)
        if is_model(tp):
            fill(tp, raw.setdefault(name, {}))
        elif origin is list and is_model(unwrap(get_args(tp)[0])[0]):
            for entry in raw.get(name, []):
                fill(unwrap(get_args(tp)[0])[0], entry)
        elif origin is tuple and name not in raw:  # an optional vector: zeros to mutate
            raw[name] = (
                list(field.default) if field.default is not None else [0.0] * len(get_args(tp))
            )
        elif origin is list and name in PER_JOINT and name not in raw:
            raw[name] = [0.0, 0.0] if field.default is None else list(field.default)
        elif origin is list and name not in raw and isinstance(field.default, list):
            if field.default and is_number(unwrap(get_args(tp)[0])[0]):
                raw[name] = list(field.default)  # e.g. reference.pinned


def builtin_raw(name: str) -> dict:
    text = resources.files("quadmanip.scenario").joinpath("builtin", f"{name}.toml").read_text()
    raw = tomllib.loads(text)
    for path, entry in EXTRA_ENTRIES.items():
        table = raw
        for part in path[:-1]:
            table = table.setdefault(part, {})
        table[path[-1]] = [entry]
    fill(Scenario, raw)
    return raw


def walk(model: type[BaseModel], raw: dict, prefix: tuple = ()):
    """(path, bare type, metadata, kind) of every number, vector and table in the schema.

    kind: "number", "vector" (fixed length), "list" (per-joint or free length), "table".
    Lists of tables are walked through their first entry in ``raw``.
    """
    yield prefix, model, [], "table"
    for name, field in model.model_fields.items():
        path = (*prefix, name)
        tp, meta = unwrap(field.annotation)
        meta = [*field.metadata, *meta]
        here = raw.get(name) if isinstance(raw, dict) else None
        origin = get_origin(tp)
        if is_model(tp):
            yield from walk(tp, here if isinstance(here, dict) else {}, path)
        elif origin is list and is_model(unwrap(get_args(tp)[0])[0]):
            if isinstance(here, list) and here:
                yield from walk(unwrap(get_args(tp)[0])[0], here[0], (*path, 0))
        elif origin is tuple:
            yield path, tp, meta, "vector"
            for i, item in enumerate(get_args(tp)):
                item_tp, item_meta = unwrap(item)
                if is_number(item_tp):
                    yield (*path, i), item_tp, item_meta, "number"
        elif origin is list:
            item_tp, item_meta = unwrap(get_args(tp)[0])
            if is_number(item_tp):
                yield path, tp, meta, "list"
                yield (*path, 0), item_tp, item_meta, "number"
        elif is_number(tp):
            yield path, tp, meta, "number"


def set_path(raw: dict, path: tuple, value: Any) -> dict:
    out = json.loads(json.dumps(raw))  # a deep copy (nan and inf survive json here)
    node: Any = out
    for k, part in enumerate(path[:-1]):
        nxt = path[k + 1]
        if isinstance(node, dict) and part not in node:
            assert not isinstance(nxt, int), path  # fill() wrote out every list
            node[part] = {}
        node = node[part]
    node[path[-1]] = value
    return out


def value_at(obj: Any, path: tuple) -> Any:
    for part in path:
        obj = obj[part] if isinstance(part, int) else getattr(obj, part)
    return obj


def bounds(meta: list[Any]) -> tuple[float | None, bool, float | None, bool]:
    lo = next(
        ((getattr(m, k), k == "ge") for m in meta for k in ("gt", "ge") if hasattr(m, k)),
        (None, False),
    )
    hi = next(
        ((getattr(m, k), k == "le") for m in meta for k in ("lt", "le") if hasattr(m, k)),
        (None, False),
    )
    return lo[0], lo[1], hi[0], hi[1]


# ----------------------------------------------------------------- running check
def check(
    tmp_path: Path, capsys: Any, text: str, name: str = "case.toml", extra: tuple[str, ...] = ()
) -> tuple[int, list[str], str]:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    rc = main(["check", str(path), *extra])
    out = capsys.readouterr()
    return rc, out.err.splitlines(), str(path)


def refused_cleanly(rc: int, err: list[str], file: str, needles: tuple[str, ...]) -> str | None:
    """None if (rc, stderr) is a clean refusal naming the file and one of ``needles``."""
    if rc != 2:
        return f"exit {rc}"
    if len(err) != 1 or not err[0].startswith("quadmanip: error: "):
        return f"stderr is not one error line: {err}"
    if "Traceback" in err[0] or file not in err[0]:
        return f"does not name the file: {err[0]}"
    if not any(re.search(rf"(^|[ :]){re.escape(n)}([ .:/]|$)", err[0]) for n in needles):
        return f"names none of {needles}: {err[0]}"
    return None


def related(path: tuple) -> tuple[str, ...]:
    """The fields a refusal of a mutation at ``path`` may name: the path or a prefix of it,
    or the other side of a cross-field check."""
    dotted = [".".join(map(str, path[:k])) for k in range(len(path), 0, -1)]
    top = ".".join(str(p) for p in path if isinstance(p, str))
    cross = {
        "agents.position": ["agents"],  # two starts within r: the message names the later one
        "avoidance.detection_radius": ["avoidance.safe_distance"],
        "output.sample_dt": ["duration"],
        "faults.edge_loss.edge": ["faults.edge_loss.0.edge"],
    }.get(top, [])
    return (*dotted, *cross)


def test_the_corpus_base_scenarios_pass(tmp_path, capsys) -> None:
    for name in BUILTINS:
        raw = builtin_raw(name)
        rc, err, _ = check(tmp_path, capsys, document(raw))
        assert rc == 0, err
        assert load_scenario(tmp_path / "case.toml").faults.wind.gusts[0].duration == 1.0


@pytest.mark.parametrize("name", BUILTINS)
def test_every_number_refused_or_within_bounds(tmp_path, capsys, name) -> None:
    raw = builtin_raw(name)
    n_agents = len(raw["agents"])
    problems, accepted, refused = [], 0, 0
    for path, _, meta, kind in walk(Scenario, raw):
        if kind != "number":
            continue
        lo, lo_closed, hi, hi_closed = bounds(meta)
        if path[-1] in BY_TEAM or (len(path) > 1 and path[-2] in BY_TEAM):
            lo, lo_closed, hi, hi_closed = 0, True, n_agents - 1, True
        for label, value in VALUES.items():
            rc, err, file = check(tmp_path, capsys, document(set_path(raw, path, value)))
            where = f"{'.'.join(map(str, path))} = {label}"
            if rc == 0:
                accepted += 1
                ok = (
                    label in ("-1", "0")  # nan, inf, 1e308, a string, a table: never valid
                    and isinstance(value, int | float)
                    and math.isfinite(value)
                    and lo is not None
                    and hi is not None
                    and (lo <= value if lo_closed else lo < value)
                    and (value <= hi if hi_closed else value < hi)
                )
                loaded = value_at(load_scenario(Path(file)), path)
                if not ok or loaded != value:
                    problems.append(f"{where}: accepted outside its bounds [{lo}, {hi}]")
                continue
            refused += 1
            why = refused_cleanly(rc, err, file, related(path))
            if why:
                problems.append(f"{where}: {why}")
    assert not problems, "\n".join(problems[:40])
    assert refused > 5 * accepted > 0  # most of the corpus is bad input


def test_every_number_field_documents_its_bounds() -> None:
    """Every number of the schema has a lower and an upper bound, stated in its description
    (index fields: by the team size, "[0, n - 1]")."""
    missing = []
    raw = builtin_raw("example1")
    for path, _, meta, kind in walk(Scenario, raw):
        if kind != "number" or isinstance(path[-1], int):
            continue
        parent = Scenario
        for part in path[:-1]:
            if isinstance(part, str):
                parent = unwrap(parent.model_fields[part].annotation)[0]
                if get_origin(parent) is list:
                    parent = unwrap(get_args(parent)[0])[0]
        description = parent.model_fields[path[-1]].description or ""
        lo, _, hi, _ = bounds(meta)
        if path[-1] in BY_TEAM:
            documented = "n - 1" in description
        else:
            documented = (
                lo is not None
                and hi is not None
                and (f"{hi:g}" in description or ("2^64" in description and hi == 2**64 - 1))
            )
        if not documented:
            missing.append(f"{'.'.join(map(str, path))}: [{lo}, {hi}], {description!r}")
    for path, tp, _, kind in walk(Scenario, raw):  # vectors and lists: by their items
        if kind in ("vector", "list"):
            items = get_args(tp) if kind == "vector" else [get_args(tp)[0]]
            for item in items:
                lo, _, hi, _ = bounds(unwrap(item)[1])
                if path[-1] != "edge" and (lo is None or hi is None):
                    missing.append(f"{'.'.join(map(str, path))} items: [{lo}, {hi}]")
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("name", BUILTINS)
def test_wrong_lengths_and_unknown_keys(tmp_path, capsys, name) -> None:
    raw = builtin_raw(name)
    problems, cases = [], 0
    for path, tp, _, kind in walk(Scenario, raw):
        if kind == "vector":
            n = len(get_args(tp))
            lengths = [n - 1, n + 1]
        elif kind == "list" and path[-1] in PER_JOINT:
            lengths = [1, 5]  # the paper's arm has two joints
        elif kind == "table":
            mutated = set_path(raw, (*path, "bogus_key"), 1.0)
            rc, err, file = check(tmp_path, capsys, document(mutated))
            cases += 1
            why = refused_cleanly(rc, err, file, (".".join(map(str, (*path, "bogus_key"))),))
            if why:
                problems.append(f"{'.'.join(map(str, path)) or 'top'}.bogus_key: {why}")
            continue
        else:
            continue
        for length in lengths:
            rc, err, file = check(tmp_path, capsys, document(set_path(raw, path, [1.0] * length)))
            cases += 1
            why = refused_cleanly(rc, err, file, related(path))
            if why:
                problems.append(f"{'.'.join(map(str, path))} of length {length}: {why}")
    assert not problems, "\n".join(problems[:40])
    assert cases > 40


def test_deep_nesting_is_refused_in_one_line(tmp_path, capsys) -> None:
    text = document(builtin_raw("example1"))
    for depth in (40, 300, 5000):
        deep_array = "[" * depth + "]" * depth
        deep_table = "{a = " * depth + "1" + "}" * depth
        cases = {
            "array": (text + f"deep = {deep_array}\n", ("deep",)),
            "inline table": (text + f"deep = {deep_table}\n", ("deep",)),
            "in a field": (
                text.replace('"weight" = 0.5', f'"weight" = {deep_array}', 1),
                ("graph.weight", "graph"),
            ),
            "header": (text + "[" + ".".join(["t"] * depth) + "]\nx = 1\n", ("t",)),
            "dotted key": (text + ".".join(["t"] * depth) + " = 1\n", ("t",)),
        }
        for label, (case, needles) in cases.items():
            rc, err, file = check(tmp_path, capsys, case)
            why = refused_cleanly(rc, err, file, needles)
            assert why is None, f"{label} at depth {depth}: {why}"
            assert "nested more than 32 levels" in err[0]
    # and in --set: parsed by the same bounded reader
    (tmp_path / "ok.toml").write_text(text)
    for depth in (40, 5000):
        rc = main(
            [
                "check",
                str(tmp_path / "ok.toml"),
                "--set",
                f"graph.weight={'[' * depth + ']' * depth}",
            ]
        )
        err = capsys.readouterr().err.splitlines()
        assert rc == 2 and len(err) == 1 and "graph.weight" in err[0], err
        assert "nested more than 32 levels" in err[0]


def test_a_huge_file_is_refused_before_it_is_read(tmp_path, capsys) -> None:
    text = document(builtin_raw("example1"))
    path = tmp_path / "huge.toml"
    with path.open("w") as f:
        f.write(text)
        chunk = ("# " + "x" * 1022 + "\n") * 1024  # 1 MB of comments
        for _ in range(50):
            f.write(chunk)
        f.write(" " * 2**20)
    rc = main(["check", str(path)])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2 and len(err) == 1 and str(path) in err[0] and "MB" in err[0], err
    assert "over the 10 MB" in err[0]
