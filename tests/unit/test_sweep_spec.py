"""The sweep file: axes, grid, seeds, run ids and one-line errors (no Dask needed)."""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.errors import QuadmanipInputError
from quadmanip.sweep.spec import load_sweep, parse_sweep, run_seed

BASE = 'base = "example1"\nseed = 5\n[overrides]\nduration = 1.0\n'


def parse(text: str, **kwargs):
    return parse_sweep(BASE + text, label="s.toml", **kwargs)


def test_grid_is_the_product_in_file_order_with_repetitions_innermost():
    spec = parse(
        '[axes]\n"graph.weight" = [0.25, 0.5]\n"avoidance.detection_radius" = '
        "{ range = [4.0, 8.0, 3] }\n[repetitions]\ncount = 2\n"
    )
    assert len(spec.runs) == 12
    first = spec.runs[:4]
    assert [r.params for r in first] == [
        {"graph.weight": 0.25, "avoidance.detection_radius": 4.0}
    ] * 2 + [{"graph.weight": 0.25, "avoidance.detection_radius": 6.0}] * 2
    assert [(r.point, r.repetition) for r in first] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert spec.runs[0].overrides == {
        "duration": 1.0,
        "graph.weight": 0.25,
        "avoidance.detection_radius": 4.0,
    }
    assert spec.param_columns == ["graph.weight", "avoidance.detection_radius"]


def test_seeds_come_from_seedsequence_spawn_and_ids_are_stable():
    text = '[axes]\n"graph.weight" = [0.25, 0.5, 1.0]\n'
    a, b = parse(text), parse(text)
    children = np.random.SeedSequence(5).spawn(3)
    assert [r.seed for r in a.runs] == [int(c.generate_state(1, np.uint32)[0]) for c in children]
    assert [r.seed for r in a.runs] == [run_seed(5, i) for i in range(3)]
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    assert len({r.run_id for r in a.runs}) == 3
    longer = parse(text.replace("duration = 1.0", "duration = 2.0"))
    changed = parse_sweep(BASE.replace("duration = 1.0", "duration = 2.0") + text, label="s")
    assert {r.run_id for r in changed.runs}.isdisjoint(r.run_id for r in a.runs)
    assert [r.run_id for r in longer.runs] == [r.run_id for r in a.runs]  # text unchanged


def test_linked_and_zipped_axes():
    spec = parse(
        '[axes]\n"graph.weight" = { values = [0.25, 0.5], also = '
        '["velocity_graph.weight"] }\n'
        '"avoidance.detection_radius" = { values = [5.0, 6.0], zip = "z" }\n'
        '"avoidance.safe_distance" = { values = [1.0, 2.0], zip = "z" }\n'
    )
    assert len(spec.runs) == 4
    assert spec.runs[1].params == {
        "graph.weight": 0.25,
        "velocity_graph.weight": 0.25,
        "avoidance.detection_radius": 6.0,
        "avoidance.safe_distance": 2.0,
    }


def test_random_axes_are_seeded_by_the_sweep_seed():
    text = '[axes]\n"graph.weight" = { random = "uniform", low = 0.2, high = 0.8, count = 4 }\n'
    a, b = parse(text), parse(text)
    values = [r.params["graph.weight"] for r in a.runs]
    assert values == [r.params["graph.weight"] for r in b.runs]
    assert len(set(values)) == 4 and all(0.2 <= v <= 0.8 for v in values)
    other = parse_sweep(BASE.replace("seed = 5", "seed = 6") + text, label="s")
    assert [r.params["graph.weight"] for r in other.runs] != values


def test_bare_dotted_keys_and_jitter_vector():
    spec = parse(
        "[axes]\ngraph.weight = [0.5]\n[repetitions]\ncount = 3\n"
        "position_jitter = [0.1, 0.1, 0.0]\n"
    )
    assert spec.runs[0].params == {"graph.weight": 0.5}
    assert spec.position_jitter == (0.1, 0.1, 0.0) and len(spec.runs) == 3


def test_base_file_relative_to_the_sweep_file(tmp_path):
    from importlib import resources

    text = resources.files("quadmanip.scenario").joinpath("builtin", "example1.toml")
    (tmp_path / "scn").mkdir()
    (tmp_path / "scn" / "mine.toml").write_text(text.read_text())
    (tmp_path / "s.toml").write_text('base = "scn/mine.toml"\n[axes]\n"graph.weight" = [1.0]\n')
    spec = load_sweep(tmp_path / "s.toml")
    assert spec.base_kind == "file" and spec.name == "s"
    assert spec.base_ref == str((tmp_path / "scn" / "mine.toml").resolve())


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[axes]\n"graph.wieght" = [1.0]\n', r'axes\."graph\.wieght".*weight'),
        ('[axes]\n"graph.weight" = []\n', "has no values"),
        ('[axes]\n"graph.weight" = { range = [0, 1] }\n', r"\[start, stop, num\]"),
        ('[axes]\n"graph.weight" = { random = "gauss", count = 2 }\n', "uniform"),
        ('[axes]\n"graph.weight" = { values = [1.0], colour = 1 }\n', "unknown key"),
        ('[axes]\n"seed" = [1, 2]\n', "column of the results table"),
        ('[axes]\n"duration" = [1.0]\n', r"also in \[overrides\]"),
        ('[axes]\n"graph.weight" = [1.0, 1.0]\n', "more than once"),
        (
            '[axes]\n"graph.weight" = { values = [1.0], zip = "a" }\n'
            '"avoidance.safe_distance" = { values = [1.0, 2.0], zip = "a" }\n',
            "equal lengths",
        ),
        ("[repetitions]\ncount = 0\n", r"repetitions\.count"),
        ("[execution]\nworkerz = 2\n", "did you mean 'workers'"),
        ('"graph.nope" = 1\n', r"overrides: .*nope"),  # still inside BASE's [overrides]
    ],
)
def test_errors_are_one_line_and_name_the_field(text, match):
    with pytest.raises(QuadmanipInputError, match=match) as info:
        parse(text)
    assert "\n" not in str(info.value) and str(info.value).startswith("s.toml")


def test_unknown_base():
    with pytest.raises(QuadmanipInputError, match="did you mean 'example1'"):
        parse_sweep('base = "exampel1"\n', label="s")
    with pytest.raises(QuadmanipInputError, match="base: is required"):
        parse_sweep("seed = 1\n", label="s")


def test_max_steps_is_part_of_the_run_id_and_execution_settings_are_not():
    text = '[axes]\n"graph.weight" = [0.25, 0.5]\n'
    plain = parse(text)
    budget = parse(text + "[execution]\nmax_steps = 50000\n")
    settings = parse(
        text + '[execution]\nrun_timeout = 60\nworkers = 3\nscheduler = "tcp://h:8786"\n'
    )
    assert budget.max_steps == 50000 and settings.run_timeout == 60.0
    assert {r.run_id for r in budget.runs}.isdisjoint(r.run_id for r in plain.runs)
    assert [r.run_id for r in settings.runs] == [r.run_id for r in plain.runs]
    with pytest.raises(QuadmanipInputError, match="execution.run_timeout"):
        parse(text + "[execution]\nrun_timeout = 0\n")


# ----------------------------------------------------------------- issue 10: hostile files
@pytest.mark.parametrize("char", ["\r", "\n", "\x1b", "\t", "\x85", "\u2028", "\x00"])
@pytest.mark.parametrize(
    "template",
    [
        '[axes]\n"graph.we{c}ight" = [1.0]\n',
        '[axes]\n"graph.weight{c}" = [1.0]\n',
        '"graph.we{c}ight" = 1.0\n',  # inside BASE's [overrides]
        '[axes]\n"graph.weight" = {{ values = [1.0], also = ["velocity_graph.we{c}ight"] }}\n',
        '[axes]\n"graph.weight" = {{ values = [1.0], "col{c}our" = 1 }}\n',
        '[execution]\n"work{c}ers" = 2\n',
    ],
)
def test_control_characters_in_keys_are_escaped(template, char):
    escaped = char.encode("unicode_escape").decode()  # what TOML needs to hold the character
    toml_char = {"\x85": "\\u0085", "\u2028": "\\u2028", "\x00": "\\u0000", "\x1b": "\\u001b"}.get(
        char, escaped
    )
    with pytest.raises(QuadmanipInputError) as info:
        parse(template.format(c=toml_char))
    message = str(info.value)
    assert char not in message and message.isprintable(), repr(message)
    assert message.startswith("s.toml: ")


def test_a_control_character_in_the_name_is_refused():
    with pytest.raises(QuadmanipInputError, match=r"name: 'a\\rb' holds a control character"):
        parse_sweep('name = "a\\rb"\nbase = "example1"\n', label="s.toml")


@pytest.mark.parametrize(
    "deep",
    [
        '[axes]\n"graph.weight" = ' + "[" * 40 + "1.0" + "]" * 40 + "\n",  # bounded by us
        '[axes]\n"graph.weight" = ' + "[" * 800 + "]" * 800 + "\n",  # tomllib recursion
        '[axes]\n"graph.weight" = ' + "{ a = " * 600 + "1" + " }" * 600 + "\n",
        "[" + ".".join(["axes", *["a"] * 1000]) + "]\nvalues = [1.0]\n",  # no tomllib limit
        "[" + ".".join(["overrides", *["a"] * 1000]) + "]\nb = 1.0\n",
        "[[" + ".".join(["axes", *["a"] * 200]) + "]]\nvalues = [1.0]\n",
    ],
    ids=[
        "arrays-40",
        "arrays-800",
        "inline-600",
        "axes-headers-1000",
        "overrides-headers-1000",
        "array-of-tables-200",
    ],
)
def test_deep_nesting_is_one_line(deep):
    with pytest.raises(QuadmanipInputError, match="nested") as info:
        parse(deep)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_deep_nesting_in_the_base_scenario(tmp_path):
    (tmp_path / "deep.toml").write_text("name = 'x'\nextra = " + "[" * 800 + "]" * 800 + "\n")
    (tmp_path / "s.toml").write_text('base = "deep.toml"\n')
    with pytest.raises(QuadmanipInputError, match=r"s.toml: base \(deep.toml\): .*nested"):
        load_sweep(tmp_path / "s.toml")


@pytest.mark.parametrize(
    ("text", "count"),
    [
        (
            "[axes]\n" + "".join(f'"a{i}" = {{ range = [0.0, 1.0, 1000] }}\n' for i in range(4)),
            "1000000000000 runs (1000 × 1000 × 1000 × 1000 grid points",
        ),
        ('[axes]\n"graph.weight" = { range = [0.0, 1.0, 1e308] }\n', "about 1e308 runs"),
        (
            '[axes]\n"graph.weight" = { logrange = [1.0, 2.0, 1' + "0" * 308 + "] }\n",
            "about 1e308 runs",
        ),
        (
            '[axes]\n"graph.weight" = { random = "uniform", low = 0.0, high = 1.0, '
            "count = 1000000000000 }\n",
            "1000000000000 runs",
        ),
        ("[repetitions]\ncount = 1000000000000\n", "1000000000000 runs (1000000000000 rep"),
        ('[axes]\n"graph.weight" = { range = [0.0, 1.0, 100001] }\n', "100001 runs"),
    ],
)
def test_absurd_sizes_are_refused_with_the_count_before_building(text, count):
    import time

    start = time.perf_counter()
    with pytest.raises(QuadmanipInputError, match="at most 100000 runs per sweep") as info:
        parse(text)
    assert count in str(info.value)
    assert time.perf_counter() - start < 5  # nothing of that size was built


def test_zipped_axes_count_once():
    spec = parse(
        '[axes]\n"graph.weight" = { range = [0.1, 1.0, 400], zip = "z" }\n'
        '"avoidance.detection_radius" = { range = [5.0, 9.0, 400], zip = "z" }\n'
    )
    assert len(spec.runs) == 400


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[axes]\n"graph.weight" = [0.5, nan]\n', r'axes\."graph\.weight"\.values: holds nan'),
        ('[axes]\n"agents.0.position" = [[0.0, inf, 5.0]]\n', "holds inf"),
        ('"graph.weight" = -inf\n', r'overrides\."graph\.weight": holds -inf'),
        ('[axes]\n"graph.weight" = { range = [-1e308, 1e308, 3] }\n', "range: gives inf"),
        (
            '[axes]\n"graph.weight" = { random = "uniform", low = -1e308, high = 1e308, '
            "count = 2 }\n",
            "too wide",
        ),
        (
            '[axes]\n"graph.weight" = { random = "integers", low = 0, high = 1e30, count = 2 }\n',
            "too wide",
        ),
    ],
)
def test_non_finite_values_are_refused_up_front(text, match):
    with pytest.raises(QuadmanipInputError, match=match):
        parse(text)


def test_fingerprint_is_the_sweep_not_its_execution_settings():
    text = '[axes]\n"graph.weight" = [0.25, 0.5]\n'
    plain = parse(text)
    assert plain.fingerprint == parse(text).fingerprint
    assert plain.manifest()["fingerprint"] == plain.fingerprint
    settings = parse(text + "[execution]\nworkers = 2\nrun_timeout = 5\n")
    assert settings.fingerprint == plain.fingerprint
    for other in (
        parse(text.replace("0.5]", "0.5, 1.0]")),
        parse(text, default_name="other"),
        parse(text + "[repetitions]\ncount = 2\n"),
        parse_sweep(BASE.replace("seed = 5", "seed = 6") + text, label="s.toml"),
    ):
        assert other.fingerprint != plain.fingerprint


def test_a_huge_sweep_file_is_refused_before_it_is_read(tmp_path):
    from quadmanip.scenario.limits import MAX_FILE_BYTES

    big = tmp_path / "big.toml"
    big.write_text('base = "example1"\n' + "#" * (MAX_FILE_BYTES + 1) + "\n")
    with pytest.raises(QuadmanipInputError, match=r"big.toml: the file is .* over .* sweep file"):
        load_sweep(big)
