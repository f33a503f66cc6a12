"""Formation tracking with a leader, over directed graphs, with shapes that change (issue 14).

The reference (control/trajectory.py), the relay and pinning stage (sim/fast/tracking.py),
the directed-graph condition (control/topology/reach.py, scenario/checks_transport.py) and
the metrics (analysis/tracking.py), each against what it promises.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import quadmanip
from quadmanip.analysis.metrics import summarize
from quadmanip.cli import main
from quadmanip.control.topology.reach import hop_distances, roots, unreachable
from quadmanip.control.trajectory import MIN_JERK_PEAK, ReferencePath, ShapeChange, ShapeSchedule

pytestmark = [pytest.mark.filterwarnings("ignore::quadmanip.errors.PhysicalConsistencyWarning")]

CHAIN = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]  # i hears i - 1


def _numeric_rate(f, t: float, h: float = 1e-5) -> np.ndarray:
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


# ----------------------------------------------------------------------- the reference
def test_a_straight_segment_is_minimum_jerk_within_the_speed() -> None:
    path = ReferencePath(np.array([[0.0, 0, 5], [10.0, 0, 5]]), speed=2.0, start_time=3.0)
    assert path.duration == pytest.approx(MIN_JERK_PEAK * 10 / 2.0)
    speeds = [np.linalg.norm(path(t)[1]) for t in np.linspace(0, 20, 2001)]
    assert max(speeds) == pytest.approx(2.0, rel=1e-3)
    np.testing.assert_allclose(path(0.0)[0], [0, 0, 5])
    np.testing.assert_allclose(path(3.0 + path.duration + 1)[0], [10, 0, 5])
    for t in (4.0, 6.5, 9.0):  # ṙ and r̈ are the derivatives of r
        np.testing.assert_allclose(path(t)[1], _numeric_rate(lambda s: path(s)[0], t), atol=1e-6)
        np.testing.assert_allclose(path(t)[2], _numeric_rate(lambda s: path(s)[1], t), atol=1e-5)


def test_a_turn_and_a_climb_pass_through_every_waypoint_at_rest() -> None:
    pts = np.array([[0.0, 0, 5], [15, 0, 5], [15, 10, 10], [25, 10, 10]])
    path = ReferencePath(pts, speed=2.0, dwell=1.0)
    assert path.length == pytest.approx(15 + np.hypot(10, 5) + 10)
    knots = [0.0]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        knots.append(knots[-1] + 1.0 + MIN_JERK_PEAK * np.linalg.norm(b - a) / 2.0)
    for k, t in enumerate(knots[1:], start=1):  # arrives at rest, then dwells
        r, v, a = path(t + 0.5)
        np.testing.assert_allclose(r, pts[k], atol=1e-12)
        assert np.linalg.norm(v) == 0.0 and np.linalg.norm(a) == 0.0
    r = np.array([path(t)[0] for t in np.linspace(0, path.duration, 400)])
    assert r[:, 2].max() == pytest.approx(10.0) and r[:, 1].max() == pytest.approx(10.0)


def test_a_closed_path_repeats() -> None:
    path = ReferencePath(np.array([[0.0, 0, 0], [4, 0, 0], [4, 4, 0]]), speed=1.0, closed=True)
    lap = path.duration
    for t in (1.0, 7.3, 12.0):
        np.testing.assert_allclose(path(t)[0], path(t + lap)[0], atol=1e-9)


def test_a_shape_change_is_a_smooth_blend() -> None:
    line = np.array([[-2.0, 0, 0], [2.0, 0, 0]])
    square = np.array([[0.0, -1, 0], [0.0, 1, 0]])
    shapes = ShapeSchedule(line, (ShapeChange(1.0, square, 4.0),))
    np.testing.assert_array_equal(shapes(0.5)[0], line)
    np.testing.assert_allclose(shapes(5.5)[0], square)
    np.testing.assert_allclose(shapes(3.0)[0], 0.5 * (line + square))
    for t in (1.7, 3.2, 4.9):
        np.testing.assert_allclose(
            shapes(t)[1], _numeric_rate(lambda s: shapes(s)[0], t), atol=1e-6
        )
        np.testing.assert_allclose(
            shapes(t)[2], _numeric_rate(lambda s: shapes(s)[1], t), atol=1e-5
        )


# ----------------------------------------------------------------------- directed graphs
def test_reachability_over_a_directed_chain() -> None:
    chain = sp.csr_matrix(np.array(CHAIN, dtype=float))
    assert roots(chain) == [0] and unreachable(chain, [0]) == []
    assert unreachable(chain, [3]) == [0, 1, 2]
    np.testing.assert_array_equal(hop_distances(chain, [0]), [0, 1, 2, 3])
    ring = sp.csr_matrix(np.roll(np.eye(4), 1, axis=1) + np.roll(np.eye(4), -1, axis=1))
    assert roots(ring) == [0, 1, 2, 3]


def _directed(**over: object) -> dict:
    base = {
        "graph.topology": "custom",
        "graph.directed": True,
        "graph.adjacency": CHAIN,
        "velocity_graph.topology": "custom",
        "velocity_graph.directed": True,
        "velocity_graph.adjacency": CHAIN,
    }
    base.update(over)
    return base


def test_a_directed_graph_rooted_at_the_pinned_agent_is_accepted() -> None:
    scn = quadmanip.load_scenario("transport-directed")
    assert scn.graph.directed and scn.reference.pinned == [0]
    quadmanip.load_scenario("example1", overrides=_directed())  # a rooted chain, no leader


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        (
            {"reference.pinned": [3]},
            "graph.adjacency: agents 0, 1, 2 never hear the reference",
        ),
        (
            {"graph.adjacency": [[0, 0, 0, 0], [1, 0, 1, 0], [0, 0, 0, 0], [0, 0, 1, 0]]},
            "graph.adjacency: agents 2, 3 never hear the reference",
        ),
        ({"reference.pinned": [0, 7]}, "reference.pinned.1: no agent 7"),
        ({"reference.pinned": [1, 1]}, "reference.pinned: names an agent twice"),
        (
            {"shape_changes.0.offsets": [[0.0, 0.0, 0.0]]},
            "shape_changes.0.offsets: has 1 offsets but the scenario has 4",
        ),
        ({"graph.directed": False}, "graph.adjacency: must be symmetric (undirected graph)"),
    ],
)
def test_bad_transport_input_is_one_line_exit_2(overrides, words, capsys) -> None:
    args = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    sets = [item for a in args for item in ("--set", a)]
    assert main(["check", "transport-directed", *sets]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    field, _, text = words.partition(": ")
    assert f"{field} (" in err[0] and text in err[0], err[0]


def test_only_a_custom_adjacency_is_directed(capsys) -> None:
    assert main(["check", "example1", "--set", "graph.directed=true"]) == 2
    err = capsys.readouterr().err
    assert "graph.directed" in err and "does not use it; set topology = 'custom'" in err


def test_a_leaderless_directed_graph_needs_a_root(capsys) -> None:
    split = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]  # 0 → 1 and 2 → 3
    sets = [f"{k}={json.dumps(v)}" for k, v in _directed(**{"graph.adjacency": split}).items()]
    assert main(["check", "example1", *[x for s in sets for x in ("--set", s)]]) == 2
    err = capsys.readouterr().err
    assert "the graph is not connected" in err or "has no agent that every other" in err


# ----------------------------------------------------------------------- closed loop
@pytest.mark.slow
def test_transport_directed_meets_its_targets(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "transport-directed", "--out", str(out), "--no-figures", "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["collisions"] == 0
    assert s["tracking_error_final"] <= 0.02 and s["tracking_error_rms"] <= 0.15
    assert s["formation_error_final"] <= 0.02 and s["joint_error_final"] <= 0.01
    assert 0.0 < s["rotor_thrust_min"] and s["rotor_thrust_max"] <= 12.0


def test_example1_tracked_holds_the_centre() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = quadmanip.simulate(quadmanip.load_scenario("example1-tracked"))
    s = summarize(res)
    assert s["status"] == "completed" and s["collisions"] == 0
    assert s["tracking_error_final"] <= 0.02  # the centre at [0, 0, 5]
    t, err = np.asarray(res.time), np.asarray(quadmanip.analysis.metrics.formation_error(res))
    assert err[t >= 45.0].max() <= 0.05
    # without the leader the square settles about 1.2 m higher (errata 17)
    centre = np.asarray(res.positions)[-1].mean(axis=0)
    np.testing.assert_allclose(centre, [0, 0, 5], atol=0.02)


@pytest.mark.slow
def test_sampled_tracking_matches_continuous() -> None:
    over = {"duration": 30.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cont = quadmanip.simulate(quadmanip.load_scenario("transport", overrides=over))
        samp = quadmanip.simulate(
            quadmanip.load_scenario("transport", overrides={**over, "control.rate": 1000.0})
        )
    a, b = summarize(cont), summarize(samp)
    assert a["status"] == b["status"] == "completed"
    assert a["tracking_error_rms"] < 0.05 and b["tracking_error_rms"] < 0.05
    np.testing.assert_allclose(
        np.asarray(cont.positions)[-1], np.asarray(samp.positions)[-1], atol=0.01
    )


def test_the_continuous_jacobian_includes_the_pinning() -> None:
    from quadmanip.scenario.build import build_fast_team

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = quadmanip.load_scenario("transport-directed")
        team, x0 = build_fast_team(scn)[:2]
    rng = np.random.default_rng(1)
    x = x0 + 0.01 * rng.standard_normal(x0.shape)
    t = 25.0  # the leader moving, the pinning in force
    jac = team.jacobian(t, x.ravel())
    jac = jac.toarray() if sp.issparse(jac) else jac
    y = x.ravel()
    cols = [0, 1, 2, team.n_dof, team.n_dof + 1]  # agent 0's position and velocity
    for c in cols:
        h = 1e-6
        e = np.zeros_like(y)
        e[c] = h
        fd = (team.rhs(t, y + e) - team.rhs(t, y - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, c], fd, rtol=1e-4, atol=1e-3)


def test_a_run_with_a_reference_draws_its_tracking_figure(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "transport", "--duration", "2", "--out", str(out), "--quiet"]) == 0
    assert (out / "figures" / "tracking.png").stat().st_size > 10_000
    assert main(["run", "example1", "--duration", "1", "--out", str(tmp_path / "e1")]) == 0
    assert not (tmp_path / "e1" / "figures" / "tracking.png").exists()


def test_the_casadi_vm_backend_tracks_as_the_compiled_one() -> None:
    over = {"duration": 3.0, "reference.start_time": 0.5}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = [
            quadmanip.simulate(
                quadmanip.load_scenario(
                    "transport-directed", overrides={**over, "solver.backend": backend}
                )
            )
            for backend in ("compiled", "casadi-vm")
        ]
    np.testing.assert_allclose(
        np.asarray(runs[0].positions), np.asarray(runs[1].positions), atol=1e-8
    )


def test_the_viewer_draws_the_reference(tmp_path: Path) -> None:
    from quadmanip.analysis import viewer

    out = tmp_path / "run"
    assert main(["run", "transport", "--duration", "22", "--out", str(out), "--no-figures"]) == 0
    payload = viewer.viewer_payload(out)
    ref = payload["reference"]
    assert len(ref["now"]) == len(payload["times"]) and len(ref["path"]) > 100
    np.testing.assert_allclose(ref["path"][0], [0, 0, 5])
    assert ref["now"][-1][0] > 0.0  # the leader has started along x at 20 s
    page = viewer.write_viewer(out, tmp_path / "view.html")
    pytest.importorskip("playwright.sync_api", reason="playwright not installed")
    from playwright.sync_api import sync_playwright

    if not Path("/usr/bin/chromium").exists():
        pytest.skip("Debian's chromium package is not installed")
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
        try:
            tab = browser.new_page(viewport={"width": 900, "height": 600})
            tab.on("pageerror", lambda exc: errors.append(str(exc)))
            tab.goto(page.as_uri())
            tab.wait_for_function(
                "window.quadmanipViewer && window.quadmanipViewer.ready", timeout=15_000
            )
            tab.locator("canvas#view").screenshot(path=str(tmp_path / "view.png"))
        finally:
            browser.close()
    assert errors == []
