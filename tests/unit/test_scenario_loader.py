"""The scenario loader: built-ins, overrides, and one clear line for every bad input."""

from __future__ import annotations

import math
import re
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario import (
    Scenario,
    apply_overrides,
    list_builtin,
    load_scenario,
)

BUILTINS = ("example1", "example2", "example2-smooth")
GENERATED_BUILTINS = ("swarm",)  # quadmanip.scenario.generated
#: built-ins beyond the paper's examples (issues 14, 15): other robots, graphs, leaders
OTHER_BUILTINS = ("example1-tracked", "hexarotor-team", "transport", "transport-directed")

MINIMAL = """\
name = "minimal"
duration = 10.0

[[agents]]
position = [0.0, 0.0, 5.0]

[[agents]]
position = [5.0, 0.0, 5.0]

[avoidance]
detection_radius = 2.0
safe_distance = 1.0
"""


def builtin_text(name: str) -> str:
    return (
        resources.files("quadmanip.scenario").joinpath("builtin", f"{name}.toml").read_text("utf-8")
    )


def write(tmp_path: Path, text: str, name: str = "scn.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(path_or_name: str | Path, overrides: dict | None = None, **kw) -> str:
    with pytest.raises(QuadmanipInputError) as info:
        load_scenario(path_or_name, overrides, **kw)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1, msg
    return msg


def line_of(text: str, needle: str, start: int = 0) -> int:
    lines = text.splitlines()
    for k in range(start, len(lines)):
        if needle in lines[k]:
            return k + 1
    raise AssertionError(needle)


# --------------------------------------------------------------------------- built-ins
def test_list_builtin_names_and_descriptions():
    items = list_builtin()
    assert [n for n, _ in items] == sorted((*BUILTINS, *GENERATED_BUILTINS, *OTHER_BUILTINS))
    for _, description in items:
        assert description and "\n" not in description


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_loads(name):
    scn = load_scenario(name)
    assert isinstance(scn, Scenario)
    assert scn.name == name
    assert scn.n_agents == 4
    assert scn.robot.preset == "paper"
    assert scn.graph.topology == "ring" and scn.graph.weight == 0.5
    assert scn.velocity_graph_or_default.weight == 0.5
    assert scn.gains.lambda_alpha == [10.0, 10.0]
    assert scn.gains.k_p == (5.0, 5.0, 5.0)
    assert scn.control.law == "simplified"
    assert scn.solver.method == "LSODA" and scn.solver.rtol == 1e-6 and scn.solver.atol == 1e-8
    assert scn.output.sample_dt == 0.02


def test_example1_matches_section_5_1():
    scn = load_scenario("example1")
    assert [a.position for a in scn.agents] == [
        (-15.0, 0.0, 5.0),
        (15.0, 0.5, 5.0),
        (0.5, -15.0, 5.0),
        (0.0, 15.0, 5.0),
    ]
    assert [a.offset for a in scn.agents] == [
        (10.0, 0.0, 0.0),
        (-10.0, 0.0, 0.0),
        (0.0, 10.0, 0.0),
        (0.0, -10.0, 0.0),
    ]
    assert scn.avoidance.detection_radius == 8.0 and scn.avoidance.safe_distance == 2.0
    assert scn.duration == 60.0 and not scn.robot.component
    assert all(a.joint_target == [0.0, 0.0] for a in scn.agents)


def test_example2_matches_section_5_2():
    scn = load_scenario("example2")
    h = math.pi / 2
    assert [a.position for a in scn.agents] == [
        (-4.0, 0.0, 5.0),
        (-2.0, 0.0, 5.0),
        (2.0, 0.0, 5.0),
        (4.0, 0.0, 5.0),
    ]
    assert [a.offset for a in scn.agents] == [
        (-1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, -1.0, 0.0),
        (1.0, 0.0, 0.0),
    ]
    assert [a.joint_target for a in scn.agents] == [[0.0, h], [-h, h], [h, h], [math.pi, h]]
    assert scn.robot.component
    assert scn.avoidance.detection_radius == 1.5 and scn.avoidance.safe_distance == 0.5
    assert scn.joint_reference.switch_time == 30.0 and scn.joint_reference.shape == "step"
    assert scn.duration == 50.0 and scn.control.consensus_soft_start == 0.0


def test_example2_smooth_differs_only_in_references():
    a = load_scenario("example2").model_dump()
    b = load_scenario("example2-smooth").model_dump()
    assert b["control"]["consensus_soft_start"] == 5.0
    assert b["joint_reference"] == {"switch_time": 30.0, "shape": "ramp", "ramp_duration": 5.0}
    for d in (a, b):
        for key in ("name", "description"):
            d.pop(key)
        d["control"].pop("consensus_soft_start")
        d.pop("joint_reference")
    assert a == b


def test_load_by_path_equals_builtin(tmp_path):
    path = write(tmp_path, builtin_text("example1"))
    assert load_scenario(path) == load_scenario("example1")
    assert load_scenario(str(path)) == load_scenario("example1")


# --------------------------------------------------------------------------- overrides
def test_overrides_apply_before_validation():
    scn = load_scenario(
        "example1", {"graph.weight": 1.0, "agents.0.position": [0, 0, 5], "duration": 5}
    )
    assert scn.graph.weight == 1.0
    assert scn.agents[0].position == (0.0, 0.0, 5.0)
    assert scn.duration == 5.0
    assert scn.velocity_graph.weight == 0.5  # untouched


def test_overrides_numpy_values_and_nested_index():
    scn = load_scenario(
        "example1",
        {"agents.1.position.2": np.float64(7.0), "seed": np.int64(3), "gains.k_p": np.ones(3)},
    )
    assert scn.agents[1].position == (15.0, 0.5, 7.0)
    assert scn.seed == 3 and scn.gains.k_p == (1.0, 1.0, 1.0)


def test_overrides_create_missing_tables(tmp_path):
    scn = load_scenario(write(tmp_path, MINIMAL), {"control.rate": 500.0, "gains.k_alpha2.1": 1.0})
    assert scn.control.rate == 500.0
    assert scn.gains.k_alpha2 == [2.0, 1.0]


def test_apply_overrides_does_not_mutate():
    raw = {"graph": {"weight": 0.5}, "agents": [{"position": [0, 0, 0]}]}
    out = apply_overrides(raw, {"graph.weight": 2.0, "agents.0.position": [1, 2, 3]})
    assert raw == {"graph": {"weight": 0.5}, "agents": [{"position": [0, 0, 0]}]}
    assert out["graph"]["weight"] == 2.0 and out["agents"][0]["position"] == [1, 2, 3]


@pytest.mark.parametrize(
    ("key", "needle"),
    [
        ("graph.wieght", "did you mean 'weight'?"),
        ("avoidance.detection_radus", "did you mean 'detection_radius'?"),
        ("durration", "did you mean 'duration'?"),
        ("agents.9.position", "index 9 is out of range"),
        ("agents.x.position", "'x' is not a list index"),
        ("duration.value", "is a single value"),
        ("graph..weight", "not a dotted key path"),
    ],
)
def test_unknown_override_paths_name_the_path(key, needle):
    msg = load_error("example1", {key: 1.0})
    assert key in msg and needle in msg and "(override)" in msg
    with pytest.raises(QuadmanipInputError, match=re.escape(needle)):
        apply_overrides({"agents": [{"position": [0, 0, 0]}], "duration": 1.0}, {key: 1.0})


def test_override_value_errors_are_tagged_override():
    msg = load_error("example1", {"graph.weight": -1.0})
    assert "graph.weight (override)" in msg and "must be at least 0" in msg


# --------------------------------------------------------------------------- files
def test_missing_file(tmp_path):
    msg = load_error(tmp_path / "nope.toml")
    assert "nope.toml" in msg and "no such file" in msg


def test_unknown_builtin_name_suggests():
    msg = load_error("exmple1")
    assert "did you mean 'example1'?" in msg


def test_directory_is_not_a_file(tmp_path):
    msg = load_error(tmp_path)
    assert str(tmp_path) in msg and "is a directory" in msg


def test_not_toml_names_the_line(tmp_path):
    path = write(tmp_path, 'name = "x"\nduration = \n')
    msg = load_error(path)
    assert "(line 2)" in msg and "not valid TOML" in msg and "at line 2" in msg


def test_not_utf8(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b'name = "x"\n\xff\xfe\x00')
    msg = load_error(path)
    assert "(line 2)" in msg and "UTF-8" in msg


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_empty_file(tmp_path, text):
    msg = load_error(write(tmp_path, text))
    assert "empty" in msg and "name" in msg and "duration" in msg


def test_minimal_scenario_loads(tmp_path):
    scn = load_scenario(write(tmp_path, MINIMAL))
    assert scn.n_agents == 2 and scn.graph.weight == 0.5


# --------------------------------------------------------------------------- schema errors
def test_unknown_key_suggests_nearest(tmp_path):
    text = builtin_text("example1").replace("detection_radius", "detection_radus")
    msg = load_error(write(tmp_path, text))
    assert "avoidance.detection_radus" in msg
    assert "unknown key 'detection_radus'" in msg and "did you mean 'detection_radius'?" in msg
    assert f"(line {line_of(text, 'detection_radus')})" in msg


def test_misplaced_key_names_its_table(tmp_path):
    text = MINIMAL.replace('name = "minimal"', 'name = "minimal"\ncomponent = true')
    msg = load_error(write(tmp_path, text))
    assert "component (line 2)" in msg and "belongs in [robot]" in msg


def test_toml_error_at_end_of_document(tmp_path):
    msg = load_error(write(tmp_path, 'name = "x"\nduration'))
    assert "(line 2)" in msg and "not valid TOML" in msg


def test_unknown_table_suggests_nearest(tmp_path):
    text = builtin_text("example1").replace("[solver]", "[solvr]")
    msg = load_error(write(tmp_path, text))
    assert "unknown table 'solvr'" in msg and "did you mean 'solver'?" in msg
    assert f"(line {line_of(text, '[solvr]')})" in msg


def test_unknown_key_in_third_agent_has_its_line(tmp_path):
    text = builtin_text("example1")
    k = line_of(text, "[[agents]]", line_of(text, "[[agents]]", line_of(text, "[[agents]]")))
    lines = text.splitlines()
    lines.insert(k, "posiiton = [1.0, 2.0, 3.0]")
    text = "\n".join(lines)
    msg = load_error(write(tmp_path, text))
    assert "agents.2.posiiton" in msg and f"(line {k + 1})" in msg
    assert "did you mean 'position'?" in msg


def test_missing_required_key(tmp_path):
    text = MINIMAL.replace("safe_distance = 1.0\n", "")
    msg = load_error(write(tmp_path, text))
    assert "avoidance.safe_distance" in msg and "missing" in msg
    assert f"(line {line_of(text, '[avoidance]')})" in msg


@pytest.mark.parametrize(
    ("old", "new", "field", "needle"),
    [
        ("duration = 10.0", 'duration = "abc"', "duration", "expected a number, got 'abc'"),
        ("duration = 10.0", "duration = true", "duration", "expected a number, got true"),
        ("duration = 10.0", 'duration = "5"', "duration", "expected a number, got '5'"),
        ("duration = 10.0", "duration = 10.0\nseed = 1.5", "seed", "expected a whole number"),
        ("duration = 10.0", "duration = 1979-05-27", "duration", "expected a number"),
        ('name = "minimal"', "name = 5", "name", "expected a string"),
        (
            "position = [5.0, 0.0, 5.0]",
            "position = [5.0, 0.0]",
            "agents.1.position",
            "expected 3 numbers, got 2",
        ),
        (
            "position = [5.0, 0.0, 5.0]",
            "position = [5.0, 0.0, 5.0, 1.0]",
            "agents.1.position",
            "expected 3 numbers, got 4",
        ),
        (
            "position = [5.0, 0.0, 5.0]",
            'position = [5.0, "x", 5.0]',
            "agents.1.position.1",
            "expected a number, got 'x'",
        ),
        ("position = [5.0, 0.0, 5.0]", "position = 5.0", "agents.1.position", "expected a list"),
        (
            "safe_distance = 1.0",
            "safe_distance = 1.0\nenabled = 1",
            "avoidance.enabled",
            "expected true or false",
        ),
    ],
)
def test_wrong_type(tmp_path, old, new, field, needle):
    text = MINIMAL.replace(old, new)
    msg = load_error(write(tmp_path, text))
    assert f"{field} (line " in msg and needle in msg


def test_table_where_a_list_of_tables_belongs(tmp_path):
    text = (
        'name = "x"\nduration = 1.0\n[agents]\nposition = [0.0, 0.0, 0.0]\n'
        "[avoidance]\ndetection_radius = 2.0\nsafe_distance = 1.0\n"
    )
    msg = load_error(write(tmp_path, text))
    assert "agents (line 3)" in msg and "[[agents]]" in msg


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf", "+nan", "1e400"])
def test_nan_and_inf_rejected(tmp_path, literal):
    text = MINIMAL.replace("detection_radius = 2.0", f"detection_radius = {literal}")
    msg = load_error(write(tmp_path, text))
    assert f"avoidance.detection_radius (line {line_of(text, 'detection_radius')})" in msg
    assert "finite" in msg


def test_nan_inside_a_vector(tmp_path):
    text = MINIMAL.replace("position = [5.0, 0.0, 5.0]", "position = [5.0, nan, 5.0]")
    msg = load_error(write(tmp_path, text))
    assert "agents.1.position.1 (line 8)" in msg and "finite" in msg


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("duration = 10.0", "duration = 0.0", "duration"),
        ("duration = 10.0", "duration = -5.0", "duration"),
        ("detection_radius = 2.0", "detection_radius = -2.0", "avoidance.detection_radius"),
        ("safe_distance = 1.0", "safe_distance = 1.0\n[solver]\nmax_step = 0.0", "solver.max_step"),
        (
            "safe_distance = 1.0",
            "safe_distance = 1.0\n[robot]\njoint_torque_limit = -1",
            "robot.joint_torque_limit",
        ),
        (
            "safe_distance = 1.0",
            "safe_distance = 1.0\n[joint_reference]\nramp_duration = 0",
            "joint_reference.ramp_duration",
        ),
    ],
)
def test_non_positive_quantities(tmp_path, old, new, field):
    msg = load_error(write(tmp_path, MINIMAL.replace(old, new)))
    bound = "must be at least 1e-06" if field == "solver.max_step" else "must be greater than 0"
    assert f"{field} (line " in msg and bound in msg


@pytest.mark.parametrize(
    ("table", "key", "value", "needle"),
    [
        ("control", "rate", "0.0", "sampling rate in Hz"),
        ("control", "rate", "-100.0", "sampling rate in Hz"),
        ("output", "sample_dt", "0.0", "logging period"),
        ("output", "sample_dt", "-0.02", "logging period"),
    ],
)
def test_rate_and_sample_dt_must_be_positive(tmp_path, table, key, value, needle):
    text = MINIMAL + f"\n[{table}]\n{key} = {value}\n"
    msg = load_error(write(tmp_path, text))
    assert f"{table}.{key} (line {line_of(text, f'{key} =')})" in msg
    bound = "must be at least 1e-06" if key == "sample_dt" else "must be greater than 0"
    assert bound in msg and needle in msg


def test_unknown_preset_suggests(tmp_path):
    text = MINIMAL + '[robot]\npreset = "papr"\n'
    msg = load_error(write(tmp_path, text))
    assert f"robot.preset (line {line_of(text, 'papr')})" in msg
    assert "did you mean 'paper'?" in msg


# --------------------------------------------------------------------------- fuzzing
_TOKENS = [
    "nan",
    "inf",
    "-inf",
    "0",
    "-1",
    "0.0",
    "-0.5",
    "1e400",
    "1e-300",
    "true",
    "false",
    '"abc"',
    '""',
    "[]",
    "[1, 2]",
    "[1.0, 2.0, 3.0]",
    "[[0, 1], [1, 0]]",
    "{}",
    "{a = 1}",
    '"three-joint"',
    '"custom"',
    '"k_nearest"',
    '"ramp"',
    "1979-05-27",
    "99999999999999999999",
    "[nan, 0, 0]",
    "3",
    "1000000",
    "'x'",
    '"\\u00e9"',
    "[",
    "=",
    "[[agents]]",
]


@st.composite
def mutated_toml(draw):
    text = builtin_text(draw(st.sampled_from(BUILTINS)))
    lines = text.splitlines()
    for _ in range(draw(st.integers(0, 6))):
        if not lines:
            break
        op = draw(st.sampled_from(["delete", "duplicate", "value", "insert", "unicode", "swap"]))
        k = draw(st.integers(0, len(lines) - 1))
        if op == "delete":
            del lines[k]
        elif op == "duplicate":
            lines.insert(k, lines[k])
        elif op == "value" and "=" in lines[k]:
            key = lines[k].split("=", 1)[0]
            token = draw(st.one_of(st.sampled_from(_TOKENS), st.text(max_size=8)))
            lines[k] = f"{key}= {token}"
        elif op == "insert":
            lines.insert(k, draw(st.one_of(st.sampled_from(_TOKENS), st.text(max_size=30))))
        elif op == "unicode":
            pos = draw(st.integers(0, len(lines[k])))
            junk = draw(st.text(min_size=1, max_size=5))
            lines[k] = lines[k][:pos] + junk + lines[k][pos:]
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
    return "\n".join(lines)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=st.one_of(mutated_toml(), st.text(max_size=200)))
def test_fuzzed_toml_loads_or_raises_input_error(tmp_path, text):
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            scn = load_scenario(path)
        except QuadmanipInputError as exc:
            assert len(str(exc).splitlines()) == 1, str(exc)
            assert str(path) in str(exc)
        else:
            assert isinstance(scn, Scenario)
