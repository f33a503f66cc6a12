"""Issue 10: nesting, magnitudes, memory, and `check` refusing all that `run` refuses."""

from __future__ import annotations

import math
import tomllib
import warnings

import numpy as np
import pytest

from quadmanip.errors import QuadmanipInputError
from quadmanip.scenario import Scenario, apply_overrides, limits, load_scenario, memory
from quadmanip.scenario.runnable import fast_path_obstacle

GOOD = """\
name = "two"
duration = 1.0
[[agents]]
position = [0.0, 0.0, 5.0]
[[agents]]
position = [5.0, 0.0, 5.0]
[avoidance]
detection_radius = 3.0
safe_distance = 1.0
"""


def error(path, overrides=None, **kw) -> str:
    with pytest.raises(QuadmanipInputError) as info:
        load_scenario(path, overrides, **kw)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and "Traceback" not in msg
    return msg


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    return path


# ----------------------------------------------------------------- nesting
def test_parser_recursion_is_caught_when_the_scan_lets_it_through(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_DEPTH", 10**7)  # the scan passes everything
    path = tmp_path / "deep.toml"
    path.write_text(GOOD + "x = " + "[" * 5000 + "]" * 5000 + "\n")
    msg = error(path)
    assert str(path) in msg and "the TOML parser gave up" in msg


def test_the_scan_skips_brackets_in_strings_and_comments(tmp_path):
    many = "[" * 200
    head = f"name = \"two{many}\"\ndescription = '''{many}'''"
    text = GOOD.replace('name = "two"', head) + f"# {many}\n"
    path = tmp_path / "ok.toml"
    path.write_text(text)
    assert load_scenario(path).name == f"two{many}"
    assert limits.deep_bracket(text) is None


def test_the_scan_names_the_key_and_line(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(GOOD + "[faults]\nmessage_delay = " + "[" * 33 + "]" * 33 + "\n")
    msg = error(path)
    assert f"{path}: faults.message_delay (line 11): " in msg and "more than 32" in msg


def test_deep_values_from_python_are_refused_before_deepcopy():
    raw = tomllib.loads(GOOD)
    deep: list = []
    node = deep
    for _ in range(2000):
        node.append([])
        node = node[0]
    with pytest.raises(QuadmanipInputError, match="graph.weight.*more than 32"):
        apply_overrides(raw, {"graph.weight": deep})
    with pytest.raises(QuadmanipInputError, match="more than 32"):
        apply_overrides({**raw, "x": deep}, None)
    loop: list = []
    loop.append(loop)  # contains itself: too deep, not an endless walk
    with pytest.raises(QuadmanipInputError, match="more than 32"):
        apply_overrides(raw, {"graph.weight": loop})
    assert limits.deepest({"a": [{"b": [1.0]}]}) is None
    assert limits.deepest(deep, 5) == (0, 0, 0, 0, 0)


# ----------------------------------------------------------------- magnitudes and memory
@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"graph.weight": 1e308}, "graph.weight"),
        ({"avoidance.detection_radius": 1e308}, "avoidance.detection_radius"),
        ({"solver.rtol": 1e308}, "solver.rtol"),
        ({"solver.atol": 2.0}, "solver.atol"),
        ({"duration": 1e308}, "duration"),
        ({"output.sample_dt": 1e-300}, "output.sample_dt"),
        ({"gains.k_p": [1e308, 1.0, 1.0]}, "gains.k_p.0"),
        ({"agents.0.position": [0.0, 0.0, 1e308]}, "agents.0.position.2"),
    ],
)
def test_absurd_magnitudes_are_refused(good, override, field):
    msg = error(good, override)
    assert f"{field} (override): must be" in msg


def test_log_samples_bound_the_simulators_grid():
    from quadmanip.scenario.build import log_capacity

    base = Scenario.model_validate(tomllib.loads(GOOD))
    for duration, dt, rate in [
        (1.0, 0.02, None),
        (1.03, 0.02, None),
        (10.0, 0.1, 1000.0),
        (1.0, 1e-4, 1000.0),
        (0.5, 0.3, 100.0),
    ]:
        scn = base.model_copy(
            update={
                "duration": duration,
                "output": base.output.model_copy(update={"sample_dt": dt}),
                "control": base.control.model_copy(update={"rate": rate}),
            }
        )
        assert log_capacity(scn) <= memory.log_samples(scn) <= log_capacity(scn) + 3


def test_a_log_that_cannot_fit_is_refused_with_the_estimate(good, monkeypatch):
    msg = error(good, {"duration": 1e6, "output.sample_dt": 1e-6})  # this machine, for real
    assert "output.sample_dt (override)" in msg and "TB" in msg and "available" in msg
    monkeypatch.setattr(memory, "available_memory", lambda: 2**30)  # 1 GB
    # 1e7 samples of two agents: about 4 GB in memory on either path
    big = {"duration": 1e4, "output.sample_dt": 1e-3, "output.stream": False}
    msg = error(good, big)
    assert "10000003 logged samples" in msg and "1 GB available" in msg
    assert "sample_dt >= " in msg
    need = float(msg.split("the log needs about ")[1].split(" GB")[0])
    assert 3.0 < need < 10.0
    # streamed (the fast path only): a chunk plus 32 bytes a sample stay in memory
    streamed = {**big, "output.stream": True}
    if fast_path_obstacle(Scenario.model_validate(tomllib.loads(GOOD))) is None:
        assert load_scenario(good, streamed).output.stream is True
    # and the default "auto" streams when the log is large
    if fast_path_obstacle(Scenario.model_validate(tomllib.loads(GOOD))) is None:
        load_scenario(good, {"duration": 1e4, "output.sample_dt": 1e-3})


def test_a_huge_generated_team_is_refused_up_front(monkeypatch):
    msg = error("swarm", agents=100_000_000)  # this machine, for real: about 1 TB
    assert msg.startswith("--agents: 100000000 agents need about") and "available" in msg
    monkeypatch.setattr(memory, "available_memory", lambda: 50 * 2**20)
    msg = error("swarm", agents=10_000)
    assert "117 MB" in msg and "50 MB available" in msg and "at most about 4266" in msg
    assert load_scenario("swarm", agents=8).n_agents == 8


# ----------------------------------------------------------------- check refuses what run does
def test_check_and_run_refuse_inverted_fault_limits_alike(good):
    from quadmanip import simulate

    bad = {"faults.actuators.thrust_min": 5.0, "faults.actuators.thrust_max": 1.0}
    msg = error(good, bad)
    assert "faults.actuators.thrust_min (override)" in msg and "thrust_min <= thrust_max" in msg
    # a Python user who skips the loader meets the same function at run time
    raw = apply_overrides(tomllib.loads(GOOD), bad)
    with pytest.raises(QuadmanipInputError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        simulate(Scenario.model_validate(raw))
    assert str(info.value) == "faults.actuators.thrust_min: " + msg.split("(override): ")[1]
    # only the fault's maximum, below the robot's minimum, names thrust_max
    msg = error(good, {"robot.preset": "physical", "faults.actuators.thrust_max": -1.0})
    assert "faults.actuators.thrust_max (override)" in msg and "the robot's" in msg


def test_check_and_run_refuse_the_fast_backend_alike(good, monkeypatch):
    from quadmanip import simulate

    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")  # every law compiles (issue 11): no C
    bad = {"control.law": "full", "solver.backend": "fast"}
    msg = error(good, bad)
    assert "solver.backend (override): 'fast' cannot run this scenario" in msg
    assert "no C compiler" in msg
    raw = apply_overrides(tomllib.loads(GOOD), bad)
    with pytest.raises(QuadmanipInputError, match="^solver.backend: 'fast' cannot run"):
        simulate(Scenario.model_validate(raw))


# ----------------------------------------------------------------- Theorem 4.4's λ_max
@pytest.mark.parametrize("topology", ["ring", "complete", "star", "path"])
@pytest.mark.parametrize("n", [2, 3, 4, 7])
def test_closed_form_spectra_match_the_graphs(topology, n):
    from quadmanip.control.graph import make_graph
    from quadmanip.scenario.theorem import arm_lambda_max

    raw = tomllib.loads(GOOD)
    raw["agents"] = [{"position": [5.0 * i, 0.0, 5.0]} for i in range(n)]
    raw["graph"] = {"topology": topology}
    scn = Scenario.model_validate(raw)
    pattern = (make_graph(topology, n, 0.5).adjacency > 0).astype(float)
    assert arm_lambda_max(scn) == pytest.approx(float(np.linalg.eigvalsh(pattern).max()))
    assert math.isfinite(arm_lambda_max(scn))
