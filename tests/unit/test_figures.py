"""The run's figures: file names by content, titles, the thrust zoom and legend placement.

The runs are synthetic: agents fly straight to a square, hover at a few newtons per rotor,
and (``spikes=True``) one sample at t = 3 s asks for ±600 N as the paper's 30 s step does.
Each figure is checked on its drawn layout, captured just before it is saved.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.analysis import figures
from quadmanip.analysis.figures import (
    FIGURE_NAMES,
    PAPER_FIGURES,
    figure_title,
    paper_figures,
    thrust_zoom,
)
from quadmanip.scenario.schema import AgentConfig, AvoidanceConfig, RobotConfig, Scenario
from quadmanip.sim.result import Result

T, DT = 101, 0.1


def make_result(name: str, n: int = 4, spikes: bool = False, component: bool = False) -> Result:
    time = np.round(np.arange(T) * DT, 10)
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    starts = np.stack([3 * np.cos(angle), 3 * np.sin(angle), np.full(n, 5.0)], axis=1)
    goals = starts / 3.0 + [0.0, 0.0, 10.0 / 3.0]
    s = np.minimum(time / 5.0, 1.0)[:, None, None]
    pos = starts[None] + (goals - starts)[None] * s
    q = np.concatenate([pos, np.zeros((T, n, 5))], axis=-1)
    thrusts = 5.0 + 0.3 * np.sin(time[:, None, None] + np.arange(4)) * np.ones((T, n, 4))
    if spikes:
        thrusts[30, :, 0], thrusts[30, :, 1] = 600.0, -600.0
    scenario = Scenario(
        name=name,
        duration=float(time[-1]),
        robot=RobotConfig(component=component),
        agents=[
            AgentConfig(position=tuple(starts[i]), offset=tuple(goals[i] - goals.mean(0)))
            for i in range(n)
        ],
        avoidance=AvoidanceConfig(detection_radius=1.2, safe_distance=0.5),
    )
    return Result(
        time=time,
        q=q,
        qd=np.zeros_like(q),
        euler_desired=np.zeros((T, n, 3)),
        rotor_thrusts=thrusts,
        joint_torques=np.zeros((T, n, 2)),
        joint_targets=np.zeros((T, n, 2)),
        saturated=np.zeros((T, n, 4), dtype=bool),
        status="completed",
        events=[],
        wall_time=1.0,
        steps=T,
        rhs_evaluations=T,
        scenario=scenario,
        offsets=goals - goals.mean(0),
        position_adjacency=np.ones((n, n)),
        detection_radius=1.2,
        safe_distance=0.5,
    )


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> dict[str, dict]:
    """Every figure's layout, by file name, as it is about to be saved."""
    layouts: dict[str, dict] = {}
    save = figures._save

    def capture(fig, path, *args, **kwargs):  # type: ignore[no-untyped-def]
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        layouts[path.name] = {
            "title": fig._suptitle.get_text() if fig._suptitle is not None else "",
            "title_box": fig._suptitle.get_window_extent(renderer) if fig._suptitle else None,
            "axes": [ax.get_window_extent(renderer) for ax in fig.axes],
            "axes_legends": [ax.get_legend() for ax in fig.axes],
            "ylims": [ax.get_ylim() for ax in fig.axes],
            "legends": [leg.get_window_extent(renderer) for leg in fig.legends],
            "labels": [[t.get_text() for t in leg.get_texts()] for leg in fig.legends],
        }
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(figures, "_save", capture)
    return layouts


def test_titles_name_the_run_and_only_paper_examples_cite_the_paper() -> None:
    assert figure_title({"name": "example1"}, "Rotor thrusts", "thrusts") == (
        "Rotor thrusts — example1 (cf. paper Fig. 10)"
    )
    assert figure_title({"name": "example2"}, "Positions", "positions").endswith("Fig. 13)")
    assert figure_title({"name": "example2-smooth"}, "End", "end_3d").endswith("Fig. 12)")
    assert figure_title({"name": "myrun"}, "Rotor thrusts", "thrusts") == "Rotor thrusts — myrun"
    assert "cf." not in figure_title({"name": "example2"}, "Planar", "trajectory")
    long = figure_title({"name": "a-very-long-scenario-name-" * 3}, "Euler angles", "euler")
    assert long.startswith("Euler angles\n") and "cf." not in long
    assert figure_title(None, "Euler angles", "euler") == "Euler angles"


def test_paper_figure_numbers_follow_the_paper() -> None:
    # Sec. 5.1: Figs. 4-10 (trajectory ... thrusts); Sec. 5.2: Figs. 11-17, the snapshots
    # at t = 0 and t = 40 s first, then positions ... thrusts.
    assert [
        PAPER_FIGURES["example1"][k]
        for k in ("trajectory", "distances", "positions", "euler", "joints", "torques", "thrusts")
    ] == list(range(4, 11))
    assert [
        PAPER_FIGURES["example2"][k]
        for k in ("start_3d", "end_3d", "positions", "euler", "joints", "torques", "thrusts")
    ] == list(range(11, 18))
    assert PAPER_FIGURES["example2-smooth"] == PAPER_FIGURES["example2"]
    assert all(
        set(numbers) <= {n.removesuffix(".png") for n in FIGURE_NAMES}
        for numbers in PAPER_FIGURES.values()
    )


def test_thrust_zoom_only_when_spikes_flatten_the_hover_level() -> None:
    smooth = make_result("x").rotor_thrusts
    assert thrust_zoom(smooth) is None
    spiky = make_result("x", spikes=True).rotor_thrusts
    zoom = thrust_zoom(spiky)
    assert zoom is not None
    lo, hi = zoom
    assert lo < 4.7 and hi > 5.3  # the hover level and the flight around it
    assert hi - lo < 5.0  # but not the ±600 N
    assert thrust_zoom(np.full((10, 2, 4), np.nan)) is None


def test_files_are_named_by_content_and_titled_by_run(tmp_path, drawn) -> None:
    paths = paper_figures(make_result("my-run", component=True), tmp_path)
    # every figure but the tracking one, drawn only for a run with a [reference] (issue 14)
    assert [p.name for p in paths] == [n for n in FIGURE_NAMES if n != "tracking.png"]
    for name, layout in drawn.items():
        assert "my-run" in layout["title"], name
        assert "paper" not in layout["title"] and "Example" not in layout["title"], name


@pytest.mark.parametrize(("n", "component"), [(4, True), (16, False)])
def test_legends_sit_outside_every_axes(tmp_path, drawn, n: int, component: bool) -> None:
    paper_figures(make_result("example2", n=n, spikes=True, component=component), tmp_path)
    assert drawn
    for name, layout in drawn.items():
        assert all(legend is None for legend in layout["axes_legends"]), name
        for legend in layout["legends"]:
            assert not any(legend.overlaps(box) for box in layout["axes"]), name
            assert not legend.overlaps(layout["title_box"]), name
    if n <= figures.MAX_LEGEND_AGENTS:
        assert "agent 1" in drawn["positions.png"]["labels"][0]
        assert drawn["positions.png"]["title"].endswith("(cf. paper Fig. 13)")


def test_thrust_plot_adds_zoom_panels_for_spikes(tmp_path, drawn) -> None:
    paper_figures(make_result("a", spikes=True), tmp_path / "a")
    spiky = drawn["thrusts.png"]
    assert len(spiky["axes"]) == 8  # a full-range and a zoomed panel per agent
    full, zoom = spiky["ylims"][0], spiky["ylims"][1]
    assert full[0] < -500 and full[1] > 500
    assert -1 < zoom[0] < 5 < zoom[1] < 10
    assert any("zoom" in label for label in spiky["labels"][0])
    paper_figures(make_result("b"), tmp_path / "b")
    assert len(drawn["thrusts.png"]["axes"]) == 4
