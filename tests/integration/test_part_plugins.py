"""The worked plugins of docs/extending.md for a safety filter, a disturbance and a law.

examples/plugins/damped_apf.py ("damped-apf"), payload_push.py ("payload-push") and
pd_gravity.py ("pd-gravity"), each with its TOML: registered by a file the scenario names,
run on the compiled path like a built-in, and change the run. The filter's Jacobian
(exact, or differenced when a filter gives none) is checked against differences of the
whole closed loop for a small and a large team; the disturbance runs on both paths.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import quadmanip
from quadmanip.cli import main
from quadmanip.registry import load_plugin, register

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "plugins"
FAST = ["--set", "solver.backend=fast", "--no-figures", "--quiet", "--overwrite"]

pytestmark = [pytest.mark.filterwarnings("ignore::quadmanip.errors.PhysicalConsistencyWarning")]


def _run(out: Path, scenario: str, *extra: str) -> dict:
    assert main(["run", scenario, "--out", str(out), *FAST, *extra]) == 0
    return json.loads((out / "summary.json").read_text())


# ----------------------------------------------------------------------- safety filter
def test_the_damped_potential_runs_compiled_and_changes_the_result(tmp_path) -> None:
    toml = str(EXAMPLE / "damped_apf.toml")
    damped = _run(tmp_path / "damped", toml, "--duration", "4")
    plain = _run(
        tmp_path / "apf",
        toml,
        "--duration",
        "4",
        "--set",
        "avoidance.kind=apf",
        "--set",
        "avoidance.options={}",
    )
    assert damped["status"] == plain["status"] == "completed"
    assert damped["backend"] != "reference"
    # the closest approach (t ≈ 2.7 s) is further apart with the damping on
    assert damped["min_pair_distance"] > plain["min_pair_distance"] + 0.05


def _damped(**options: float):
    from quadmanip.control.safety import make_filter

    load_plugin(EXAMPLE / "damped_apf.py")
    return make_filter("damped-apf", 8.0, 2.0, options)


def _pairs(n: int = 12, seed: int = 0):
    from quadmanip.control.safety import pair_view

    rng = np.random.default_rng(seed)
    p, v = rng.uniform(-6, 6, (n, 3)), rng.normal(0, 2, (n, 3))
    i, j = np.triu_indices(n, 1)
    return pair_view(0.0, i, j, p, v)


def test_the_examples_jacobian_is_its_forces_derivative() -> None:
    from quadmanip.control.safety import numeric_pair_jacobian

    flt = _damped(gain=3.0, reach=7.0)
    assert flt.radius == 8.0 and flt.reads_velocity
    pairs = _pairs()
    force = flt.pair_force(pairs)
    flipped = flt.pair_force(
        type(pairs)(0.0, pairs.j, pairs.i, -pairs.diff, pairs.d2, -pairs.dv, pairs.n)
    )
    np.testing.assert_allclose(flipped, -force, rtol=0, atol=1e-12)  # odd: j's share is −f
    assert np.all(force[pairs.d2 >= 64.0] == 0.0)  # nothing beyond its radius
    exact, numeric = flt.pair_jacobian(pairs), numeric_pair_jacobian(flt, pairs)
    for a, b in zip(exact, numeric, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)


def test_the_potential_filter_is_the_potentials_code() -> None:
    from quadmanip.control.avoidance import pair_gradient_coefficient
    from quadmanip.control.safety import make_filter, numeric_pair_jacobian
    from quadmanip.registry import names

    assert "apf" in names("safety")
    flt = make_filter("apf", 8.0, 2.0)
    pairs = _pairs()
    c = pair_gradient_coefficient(pairs.d2, 8.0, 2.0)
    np.testing.assert_array_equal(flt.pair_force(pairs), -c[:, None] * pairs.diff)
    dp, dv = flt.pair_jacobian(pairs)
    assert dv is None
    np.testing.assert_allclose(dp, numeric_pair_jacobian(flt, pairs)[0], rtol=1e-6, atol=1e-8)


@register("safety", "t-damped-differenced")
class _Differenced:
    """The example's filter without a Jacobian: the simulator differences it."""

    reads_velocity = True

    def __init__(
        self,
        detection_radius: float,
        safe_distance: float,
        gain: float = 5.0,
        reach: float | None = None,
    ) -> None:
        from quadmanip.registry import lookup

        load_plugin(EXAMPLE / "damped_apf.py")
        damped = lookup("safety", "damped-apf")
        self._inner = damped(detection_radius, safe_distance, gain, reach)
        self.radius = self._inner.radius

    def pair_force(self, pairs):
        return self._inner.pair_force(pairs)

    def pair_jacobian(self, pairs):
        return None


def _team(scenario):
    from quadmanip.scenario.build import build_fast_team

    return build_fast_team(scenario)[0]


def _jacobian_error(team, x: np.ndarray, seed: int) -> float:
    """max |J v − (f(x + h v) − f(x − h v)) / 2h| / max |J v| over a random v."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=x.size)
    h = 1e-6
    jv = team.jacobian(0.5, x) @ v
    fd = (team.rhs(0.5, x.ravel() + h * v) - team.rhs(0.5, x.ravel() - h * v)) / (2 * h)
    return float(np.abs(jv - fd).max() / np.abs(jv).max())


@pytest.mark.parametrize("kind", ["damped-apf", "t-damped-differenced"])
@pytest.mark.parametrize("agents", [0, 70])  # 0: Example 1 (4 agents, dense); 70: sparse
def test_the_closed_loop_jacobian_holds_the_filters_part(kind, agents) -> None:
    load_plugin(EXAMPLE / "damped_apf.py")
    over = {"avoidance.kind": kind, "avoidance.options": {"gain": 5.0, "reach": 3.0}}
    if agents:
        scn = quadmanip.load_scenario(
            "swarm",
            agents=agents,
            plugins=[EXAMPLE / "damped_apf.py"],
            overrides={**over, "control.rate": None},
        )
    else:
        scn = quadmanip.load_scenario(EXAMPLE / "damped_apf.toml", overrides=over)
    team = _team(scn)
    rng = np.random.default_rng(1)
    n, k = team.n, team.n_dof
    x = np.zeros((n, team.width))
    spacing = 1.5 if agents else 2.6
    x[:, 0:3] = np.stack(np.meshgrid(*[np.arange(5)] * 3), -1).reshape(-1, 3)[:n] * spacing
    x[:, 0:3] += rng.uniform(-0.2, 0.2, (n, 3))
    x[:, k : k + 3] = rng.normal(0, 1.0, (n, 3))  # relative velocities: the damping acts
    pairs = team.pairs(np.ascontiguousarray(x[:, 0:3]))
    assert (pairs.d2 < 9.0).any()  # some pairs within reach: the filter's part is there
    assert _jacobian_error(team, x, 2) < 1e-8  # 3e-10; without the velocity blocks 2e-6


@pytest.mark.parametrize("kind", ["apf", "damped-apf"])
def test_a_sensing_range_fades_any_filter_in_and_the_jacobian_follows(kind) -> None:
    from quadmanip.control.avoidance import pair_gradient_coefficient
    from quadmanip.sim.faults.sensing import range_fade

    load_plugin(EXAMPLE / "damped_apf.py")
    over = {"avoidance.kind": kind, "avoidance.options": {} if kind == "apf" else {"gain": 5.0}}
    team = _team(quadmanip.load_scenario(EXAMPLE / "damped_apf.toml", overrides=over))
    team.reach = 4.0  # as faults.sensing.range = 4 m sets it: fades in over 3.6..4 m
    rng = np.random.default_rng(3)
    x = np.zeros((team.n, team.width))
    x[:, 0:3] = [[0, 0, 5], [3.8, 0, 5], [0, 3.7, 5], [3.0, 3.9, 5]]
    x[:, team.n_dof : team.n_dof + 3] = rng.normal(0, 1.0, (team.n, 3))
    p = np.ascontiguousarray(x[:, 0:3])
    if kind == "apf":  # the potential's own formula, faded (the oracle's)
        pairs = team.pairs(p)
        d = np.sqrt(pairs.d2)
        coef = pair_gradient_coefficient(pairs.d2, 8.0, 2.0) * range_fade(d, 4.0)[0]
        grad = np.zeros((team.n, 3))
        np.add.at(grad, pairs.i, coef[:, None] * pairs.diff)
        np.add.at(grad, pairs.j, -coef[:, None] * pairs.diff)
        assert np.any((d > 3.6) & (d < 4.0))
        np.testing.assert_allclose(team.avoidance_gradient(p, pairs), grad, rtol=1e-13, atol=1e-13)
    assert _jacobian_error(team, x, 4) < 1e-8


def test_a_large_team_runs_the_filter_compiled(tmp_path) -> None:
    plugin = str(EXAMPLE / "damped_apf.py")
    for options in ("{gain = 5.0, reach = 3.0}", "{}"):
        summary = _run(
            tmp_path / "swarm",
            "swarm",
            "--agents",
            "100",
            "--duration",
            "0.3",
            "--plugin",
            plugin,
            "--set",
            "avoidance.kind=damped-apf",
            "--set",
            f"avoidance.options={options}",
        )
        assert summary["status"] == "completed" and summary["n_agents"] == 100


def test_bad_filter_options_are_one_line(capsys) -> None:
    args = ["check", str(EXAMPLE / "damped_apf.toml")]
    assert main([*args, "--set", "avoidance.options={gian = 1.0}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(
        "avoidance.options.gian (override): safety filter 'damped-apf' has "
        "no option 'gian'; its options are gain, reach"
    ), err
    assert main([*args, "--set", "avoidance.options={gain = -1.0}"]) == 2
    assert (
        "avoidance.options.gain (override): must be a number > 0, got -1.0"
        in capsys.readouterr().err
    )
    assert main([*args, "--set", "solver.backend=reference"]) == 2
    assert "the numpy path is now a test oracle" in capsys.readouterr().err
    assert main([*args, "--set", "avoidance.kind=dampd-apf"]) == 2
    assert "did you mean 'damped-apf'?" in capsys.readouterr().err


# ----------------------------------------------------------------------- disturbance
PUSH = {"faults.disturbance.options": {"force": [1.0, 0.0, 0.0], "start": 0.5, "duration": 1.0}}


@pytest.mark.parametrize("rate", [None, 500.0])
def test_the_payload_push_runs_on_both_paths_and_moves_the_team(rate) -> None:
    from oracle import simulate_reference

    over = {**PUSH, "duration": 2.0, "solver.backend": "fast", "control.rate": rate}
    scn = quadmanip.load_scenario(EXAMPLE / "payload_push.toml", overrides=over)
    fast, ref = quadmanip.simulate(scn), simulate_reference(scn)
    assert fast.extra["backend"] != "reference" and ref.extra["backend"] == "reference"
    np.testing.assert_allclose(fast.q[-1], ref.q[-1], rtol=0, atol=1e-6)
    report = fast.extra["faults"]["disturbance"]
    assert report["max_force"] == pytest.approx(1.0, rel=1e-9)  # one 1 N push per agent
    calm = quadmanip.simulate(
        quadmanip.load_scenario(
            "example2-smooth",
            overrides={"duration": 2.0, "solver.backend": "fast", "control.rate": rate},
        )
    )
    drift = (fast.q[-1, :, 0] - calm.q[-1, :, 0]).mean()
    assert drift > 1e-3  # pushed along +x


def test_the_payload_push_from_the_command_line(tmp_path, capsys) -> None:
    summary = _run(
        tmp_path / "push",
        str(EXAMPLE / "payload_push.toml"),
        "--duration",
        "1",
        "--set",
        "faults.disturbance.options={force = [2.0, 0.0, 0.0], start = 0.2}",
    )
    entry = summary["faults"]["active"][0]
    assert entry["type"] == "disturbance" and entry["kind"] == "payload-push"
    assert entry["max_force"] == pytest.approx(2.0, rel=1e-9)
    args = ["check", str(EXAMPLE / "payload_push.toml")]
    assert main([*args, "--set", "faults.disturbance.options={forse = [1, 0, 0]}"]) == 2
    err = capsys.readouterr().err.strip()
    assert re.search(
        r"faults\.disturbance\.options\.forse \(override\): disturbance "
        r"'payload-push' has no option 'forse'; its options are force, start, "
        r"duration$",
        err,
    ), err
    assert main([*args, "--set", "faults.wind.velocity=[1.0, 0.0, 0.0]"]) == 2
    assert (
        "faults.wind.velocity (override): sets the built-in wind, but "
        "faults.disturbance.kind = 'payload-push' replaces it" in capsys.readouterr().err
    )
    assert main(["check", "example1", "--set", "faults.disturbance.options={a = 1}"]) == 2
    assert "the built-in wind takes its settings from [faults.wind]" in capsys.readouterr().err


def test_the_builtin_wind_is_a_registered_air_flow() -> None:
    from quadmanip.registry import names
    from quadmanip.sim.faults.disturbance import AirFlow, make_disturbance

    scn = quadmanip.load_scenario("example1", overrides={"faults.wind.velocity": [1, 2, 0]})
    wind = make_disturbance(scn.faults, 0)
    assert "wind" in names("disturbance") and isinstance(wind, AirFlow) and wind.uniform
    np.testing.assert_array_equal(wind.air_velocity(3.0, None), [1.0, 2.0, 0.0])


# ----------------------------------------------------------------------- law
def test_the_pd_gravity_law_runs_compiled_and_changes_the_result(tmp_path, capsys) -> None:
    toml = str(EXAMPLE / "pd_gravity.toml")
    pd = _run(tmp_path / "pd", toml, "--duration", "4")
    paper = _run(tmp_path / "paper", toml, "--duration", "4", "--set", "control.law=simplified")
    assert pd["status"] == paper["status"] == "completed" and pd["backend"] != "reference"
    assert abs(pd["max_tilt_deg"] - paper["max_tilt_deg"]) > 0.5
    assert main(["check", toml, "--set", "solver.backend=reference"]) == 2
    assert "'reference' is gone: the numpy path is now a test oracle" in capsys.readouterr().err


# ----------------------------------------------------------------------- exchange, sensing
def test_todays_exchange_and_sensing_are_registered() -> None:
    from quadmanip.registry import names
    from quadmanip.sim.faults.exchange import Drops, Exchange, exchange_for, message_times
    from quadmanip.sim.faults.sensing import RangeSensing, Sensing, SensingNoise, range_fade

    assert names("exchange") == ["delayed", "ideal", "lossy"]
    assert names("sensing") == ["ideal", "noise", "range"]
    drops = Drops(3, 0.3, 4)
    for delay, lost, name in ((0.0, None, "Ideal"), (0.1, None, "Delayed"), (0.1, drops, "Lossy")):
        model = exchange_for((4, 4), delay, 50.0, False, lost)
        assert isinstance(model, Exchange) and type(model).__name__ == f"{name}Exchange"
        np.testing.assert_array_equal(
            model.message_times(1.234), message_times(1.234, delay, 50.0, False, lost, (4, 4))
        )
    noise = SensingNoise(0, 2, 0.1, 0.01, 0.1, 50.0)
    x = np.zeros((2, 16))
    assert isinstance(noise, Sensing) and np.abs(noise.estimate(0.3, x, 8)).max() > 0
    d = np.array([0.5, 0.95, 2.0])
    np.testing.assert_array_equal(RangeSensing(1.0).detection(d)[0], range_fade(d, 1.0)[0])


def test_docs_extending_shows_every_example_as_it_is() -> None:
    doc = (ROOT / "docs" / "extending.md").read_text()
    for name in ("damped_apf.py", "payload_push.py", "pd_gravity.py"):
        assert f"```python\n{(EXAMPLE / name).read_text()}```" in doc, name
    readme = (ROOT / "README.md").read_text()
    for name in ("wheel.py", "damped_apf.py", "payload_push.py", "pd_gravity.py"):
        assert f"examples/plugins/{name}" in readme, name
