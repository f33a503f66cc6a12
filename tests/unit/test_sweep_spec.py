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
    spec = parse('[axes]\n"graph.weight" = [0.25, 0.5]\n"avoidance.detection_radius" = '
                 '{ range = [4.0, 8.0, 3] }\n[repetitions]\ncount = 2\n')
    assert len(spec.runs) == 12
    first = spec.runs[:4]
    assert [r.params for r in first] == [
        {"graph.weight": 0.25, "avoidance.detection_radius": 4.0}] * 2 + [
        {"graph.weight": 0.25, "avoidance.detection_radius": 6.0}] * 2
    assert [(r.point, r.repetition) for r in first] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert spec.runs[0].overrides == {"duration": 1.0, "graph.weight": 0.25,
                                      "avoidance.detection_radius": 4.0}
    assert spec.param_columns == ["graph.weight", "avoidance.detection_radius"]


def test_seeds_come_from_seedsequence_spawn_and_ids_are_stable():
    text = '[axes]\n"graph.weight" = [0.25, 0.5, 1.0]\n'
    a, b = parse(text), parse(text)
    children = np.random.SeedSequence(5).spawn(3)
    assert [r.seed for r in a.runs] == [
        int(c.generate_state(1, np.uint32)[0]) for c in children]
    assert [r.seed for r in a.runs] == [run_seed(5, i) for i in range(3)]
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    assert len({r.run_id for r in a.runs}) == 3
    longer = parse(text.replace("duration = 1.0", "duration = 2.0"))
    changed = parse_sweep(BASE.replace("duration = 1.0", "duration = 2.0") + text, label="s")
    assert {r.run_id for r in changed.runs}.isdisjoint(r.run_id for r in a.runs)
    assert [r.run_id for r in longer.runs] == [r.run_id for r in a.runs]  # text unchanged


def test_linked_and_zipped_axes():
    spec = parse('[axes]\n"graph.weight" = { values = [0.25, 0.5], also = '
                 '["velocity_graph.weight"] }\n'
                 '"avoidance.detection_radius" = { values = [5.0, 6.0], zip = "z" }\n'
                 '"avoidance.safe_distance" = { values = [1.0, 2.0], zip = "z" }\n')
    assert len(spec.runs) == 4
    assert spec.runs[1].params == {"graph.weight": 0.25, "velocity_graph.weight": 0.25,
                                   "avoidance.detection_radius": 6.0,
                                   "avoidance.safe_distance": 2.0}


def test_random_axes_are_seeded_by_the_sweep_seed():
    text = '[axes]\n"graph.weight" = { random = "uniform", low = 0.2, high = 0.8, count = 4 }\n'
    a, b = parse(text), parse(text)
    values = [r.params["graph.weight"] for r in a.runs]
    assert values == [r.params["graph.weight"] for r in b.runs]
    assert len(set(values)) == 4 and all(0.2 <= v <= 0.8 for v in values)
    other = parse_sweep(BASE.replace("seed = 5", "seed = 6") + text, label="s")
    assert [r.params["graph.weight"] for r in other.runs] != values


def test_bare_dotted_keys_and_jitter_vector():
    spec = parse('[axes]\ngraph.weight = [0.5]\n[repetitions]\ncount = 3\n'
                 'position_jitter = [0.1, 0.1, 0.0]\n')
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
        ('[axes]\n"graph.weight" = { values = [1.0], zip = "a" }\n'
         '"avoidance.safe_distance" = { values = [1.0, 2.0], zip = "a" }\n', "equal lengths"),
        ('[repetitions]\ncount = 0\n', r"repetitions\.count"),
        ('[execution]\nworkerz = 2\n', "did you mean 'workers'"),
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
    settings = parse(text + '[execution]\nrun_timeout = 60\nworkers = 3\n'
                     'scheduler = "tcp://h:8786"\n')
    assert budget.max_steps == 50000 and settings.run_timeout == 60.0
    assert {r.run_id for r in budget.runs}.isdisjoint(r.run_id for r in plain.runs)
    assert [r.run_id for r in settings.runs] == [r.run_id for r in plain.runs]
    with pytest.raises(QuadmanipInputError, match="execution.run_timeout"):
        parse(text + "[execution]\nrun_timeout = 0\n")
