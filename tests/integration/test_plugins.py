"""The worked plugin of docs/extending.md: examples/plugins/wheel.py, run from the CLI.

The wheel is registered by a file the scenario names (``plugins = ["wheel.py"]``), runs on
the compiled path like a built-in, and changes the run: the same scenario over the ring
ends elsewhere. Bad plugins are one line and exit 2; a sweep's workers load the file.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from quadmanip.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "plugins"
FAST = ["--set", "solver.backend=fast", "--duration", "2", "--no-figures", "--quiet", "--overwrite"]
RING = [
    "--set",
    "graph.topology=ring",
    "--set",
    "velocity_graph.topology=ring",
    "--set",
    "graph.options={}",
]


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict]:
    """wheel.toml as shipped, and the same scenario over the ring (compiled path, 2 s)."""
    out = tmp_path_factory.mktemp("plugins")
    summaries = {}
    for name, extra in (("wheel", []), ("ring", RING)):
        rc = main(["run", str(EXAMPLE / "wheel.toml"), "--out", str(out / name), *FAST, *extra])
        assert rc == 0
        summaries[name] = _summary(out / name)
    return summaries


def test_the_wheel_runs_compiled_and_changes_the_result(runs) -> None:
    wheel, ring = runs["wheel"], runs["ring"]
    assert wheel["status"] == ring["status"] == "completed"
    # the hub's spoke 0-2 couples the two agents the ring keeps apart: another formation
    assert abs(wheel["formation_error_final"] - ring["formation_error_final"]) > 0.1
    assert wheel["min_pair_distance"] != pytest.approx(ring["min_pair_distance"], rel=1e-6)


def test_the_wheel_adjacency_is_the_ring_plus_spokes() -> None:
    from quadmanip.control.topology import adjacency_of, make_topology
    from quadmanip.registry import load_plugin

    load_plugin(EXAMPLE / "wheel.py")
    a = adjacency_of(make_topology("wheel", 0.5), np.zeros((6, 3)), "wheel").toarray()
    ring = adjacency_of(make_topology("ring", 0.5), np.zeros((6, 3))).toarray()
    spokes = a - ring
    assert np.all(spokes >= 0) and sorted(map(tuple, np.argwhere(spokes))) == [
        (0, 2),
        (0, 3),
        (0, 4),
        (2, 0),
        (3, 0),
        (4, 0),
    ]
    hub = adjacency_of(make_topology("wheel", 0.5, options={"hub": 3}), np.zeros((6, 3)), "wheel")
    assert hub[3].nnz == 5


@pytest.mark.filterwarnings("ignore::quadmanip.errors.TheoremConditionWarning")
def test_plugin_option_and_command_line_plugin(tmp_path, capsys) -> None:
    # --plugin FILE with a built-in: its names are valid choices, options included
    args = [
        "check",
        "example1",
        "--plugin",
        str(EXAMPLE / "wheel.py"),
        "--set",
        "graph.topology=wheel",
        "--set",
        "graph.options={hub = 2}",
    ]
    assert main(args) == 0
    assert "ok" in capsys.readouterr().out
    assert main([*args[:-1], "graph.options={hub = 7}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(
        "quadmanip: error: builtin/example1.toml: graph.options.hub "
        "(override): must be an agent index in [0, 3], got 7"
    )


def _scenario(tmp_path: Path, plugins: str, topology: str = "wheel") -> Path:
    text = (EXAMPLE / "wheel.toml").read_text()
    if topology.startswith("t-"):  # a test's own topology: no hub option
        text = text.replace("options = { hub = 0 }\n", "")
    text = text.replace('plugins = ["wheel.py"]', plugins)
    text = text.replace('topology = "wheel"', f'topology = "{topology}"')
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("plugins", "plugin_text", "topology", "needle"),
    [
        (
            'plugins = ["nothere.py"]',
            None,
            "wheel",
            r"plugins\.0 \(line 9\): no such plugin file "
            r".*nothere\.py$",
        ),
        (
            'plugins = ["bad.py"]',
            "import math\n\nraise ValueError('no wheel today')\n",
            "wheel",
            r"plugins\.0 \(line 9\): plugin .*bad\.py:3 failed to load: "
            r"ValueError: no wheel today$",
        ),
        ('plugins = ["bad.py"]', "def f(:\n", "wheel", r"bad\.py:1 failed to load: SyntaxError"),
        (
            f'plugins = ["{EXAMPLE / "wheel.py"}"]',
            None,
            "wheell",
            r"graph\.topology \(line \d+\): unknown choice 'wheell'; did you mean 'wheel'\?",
        ),
        (
            "plugins = []",
            None,
            "wheel",
            r"graph\.topology \(line \d+\): 'wheel' is registered by the "
            r"plugin .*examples/plugins/wheel\.py, which this scenario does not load; add it to "
            r"plugins",
        ),
        (
            "plugins = []",
            None,
            "hub",
            r"graph\.topology \(line \d+\): unknown choice 'hub'; choose "
            r"one of .*'wheel'.*, or register your own in a plugin file \(docs/extending\.md\)$",
        ),
        (
            'plugins = "wheel.py"',
            None,
            "wheel",
            r"plugins \(line 9\): expected a list of file paths",
        ),
    ],
)
def test_bad_plugins_are_one_line_and_exit_2(
    tmp_path, capsys, plugins, plugin_text, topology, needle
) -> None:
    import re

    from quadmanip.registry import load_plugin

    load_plugin(EXAMPLE / "wheel.py")  # as an earlier scenario in this process would have
    if plugin_text is not None:
        (tmp_path / "bad.py").write_text(plugin_text)
    path = _scenario(tmp_path, plugins, topology)
    for command in ("check", "run"):
        extra = ["--out", str(tmp_path / "out")] if command == "run" else []
        assert main([command, str(path), *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert err.startswith(f"quadmanip: error: {path}: ")
        assert re.search(needle, err.strip()), err


def test_command_line_plugin_errors_and_builtins_take_no_plugins_key(capsys, tmp_path) -> None:
    assert main(["check", "example1", "--plugin", str(tmp_path / "none.py")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"quadmanip: error: --plugin: no such plugin file {tmp_path / 'none.py'}"
    )
    assert main(["check", "example1", "--set", 'plugins=["wheel.py"]']) == 2
    assert "a built-in scenario loads no plugin files" in capsys.readouterr().err


def test_the_scenario_keeps_absolute_plugin_paths(tmp_path) -> None:
    import quadmanip

    scn = quadmanip.load_scenario(EXAMPLE / "wheel.toml")
    assert scn.plugins == [str((EXAMPLE / "wheel.py").resolve())]
    assert scn.graph.topology == "wheel" and scn.graph.options == {"hub": 0}


def test_sweep_workers_load_the_plugin_shipped_with_the_base(tmp_path) -> None:
    """Fresh worker processes, and the files gone from where the sweep found them."""
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    from distributed import Client, LocalCluster

    from quadmanip.sweep.execute import read_table, run_sweep
    from quadmanip.sweep.spec import load_sweep

    home = tmp_path / "home"
    home.mkdir()
    shutil.copy(EXAMPLE / "wheel.toml", home / "wheel.toml")
    shutil.copy(EXAMPLE / "wheel.py", home / "wheel.py")
    (home / "sweep.toml").write_text(
        'base = "wheel.toml"\n[overrides]\nduration = 0.3\n[axes]\n"graph.weight" = [0.4, 0.5]\n'
    )
    spec = load_sweep(home / "sweep.toml")
    assert [Path(p).name for p, _ in spec.plugins] == ["wheel.py"]
    moved = tmp_path / "elsewhere"
    home.rename(moved)  # as on another machine: only the shipped texts are left
    cluster = LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        with Client(cluster) as client:
            run_sweep(spec, tmp_path / "out", client=client, progress=False)
    finally:
        cluster.close()
    table = read_table(tmp_path / "out")
    assert sorted(table["status"]) == ["completed", "completed"], table["message"].tolist()


@pytest.mark.filterwarnings("ignore::quadmanip.errors.TheoremConditionWarning")
@pytest.mark.filterwarnings("ignore::quadmanip.errors.PhysicalConsistencyWarning")
def test_both_paths_see_the_same_plugin_graph_options_included() -> None:
    import quadmanip
    from oracle import simulate_reference

    scn = quadmanip.load_scenario(
        EXAMPLE / "wheel.toml",
        overrides={"duration": 0.2, "graph.options": {"hub": 1}, "solver.backend": "fast"},
    )
    fast, ref = quadmanip.simulate(scn), simulate_reference(scn)
    assert fast.extra["backend"] == "compiled" and ref.extra["backend"] == "reference"
    np.testing.assert_allclose(fast.q[-1], ref.q[-1], rtol=1e-7, atol=1e-7)
    hub0 = quadmanip.simulate(
        quadmanip.load_scenario(
            EXAMPLE / "wheel.toml", overrides={"duration": 0.2, "solver.backend": "fast"}
        )
    )
    assert np.abs(hub0.q[-1] - fast.q[-1]).max() > 1e-6  # the option reached the graph


def test_docs_extending_shows_the_example_as_it_is() -> None:
    doc = (ROOT / "docs" / "extending.md").read_text()
    assert f"```python\n{(EXAMPLE / 'wheel.py').read_text()}```" in doc
    from quadmanip.registry import KINDS

    for kind in KINDS:
        assert f"| `{kind}` |" in doc


_BAD_TOPOLOGIES = {
    "t-directed": (
        "directed = True",
        "return __import__('scipy.sparse').sparse.csr_matrix("
        "([0.5] * 3, ([1, 1, 1], [0, 2, 3])), shape=(4, 4))",
        r"graph\.topology \(line \d+\): the directed graph has no agent that every other "
        r"hears from, directly or relayed \(agents 0, 2, 3 hear nobody\)",
    ),
    "t-varying": (
        "time_varying = True",
        "return from_edges([0], [1], self.weight, len(p))",
        r"the 't-varying' topology changes with time, but a run keeps the graph of the "
        r"start positions",
    ),
    "t-raises": (
        "",
        "return [1, 2][5]",
        r"graph\.topology \(line \d+\): the 't-raises' topology failed on 4 agents: "
        r"IndexError: list index out of range \(at .*t_raises\.py:13\)$",
    ),
    "t-negative": (
        "",
        "return -from_edges([0], [1], self.weight, len(p))",
        r"graph\.topology \(line \d+\): the 't-negative' topology's adjacency must be "
        r"non-negative; entry \(0, 1\) is -0\.5",
    ),
    "t-small": (
        "",
        "return from_edges([0], [1], self.weight, 2)",
        r"the 't-small' topology's adjacency is \(2, 2\) for 4 agents",
    ),
    "t-lonely": (
        "",
        "return from_edges([0], [1], self.weight, len(p))",
        r"graph\.topology \(line \d+\): the graph is not connected: agents \{0, 1\} \| "
        r"\{2\} \| \{3\}",
    ),
}


@pytest.mark.parametrize("name", sorted(_BAD_TOPOLOGIES))
def test_what_the_checks_ask_of_a_plugin_topology(tmp_path, capsys, name) -> None:
    attribute, body, needle = _BAD_TOPOLOGIES[name]
    file = tmp_path / f"{name.replace('-', '_')}.py"
    file.write_text(
        "from dataclasses import dataclass\n"
        "from quadmanip.control.topology import StaticTopology, from_edges\n"
        "from quadmanip.registry import register\n"
        "\n"
        f"@register('topology', {name!r})\n"
        "@dataclass(frozen=True)\n"
        "class Bad(StaticTopology):\n"
        "    weight: float\n"
        f"    {attribute or 'directed = False'}\n"
        "\n"
        "    def adjacency(self, p):\n"
        "        assert len(p) == 4\n"
        f"        {body}\n"
    )
    path = _scenario(tmp_path, f'plugins = ["{file.name}"]', name)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    import re

    assert re.search(needle, err.strip()), err
