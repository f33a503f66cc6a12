"""The "unphysical" event (issue 12, item 3): a closed loop faster than any control period.

A continuous run whose adaptive solver needs ``TIME_SCALE_STEPS`` accepted steps for less
than ``TIME_SCALE_STEPS × TIME_SCALE_FLOOR`` of simulated time ends with an event that says
what the controller demanded; the sweep labels such cells with the reason.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadmanip.control.data import ControlOutput
from quadmanip.model.presets import paper_spec, physical_spec
from quadmanip.sim.monitor import TIME_SCALE_FLOOR, TIME_SCALE_STEPS, Monitor, StepWatch
from quadmanip.sim.signals import Actuation, Signals
from quadmanip.sweep.table import STATUS_REASONS, status_label


def _signals(thrusts: np.ndarray, torque: float) -> Signals:
    n = thrusts.shape[0]
    u = np.zeros((n, 8))
    u[:, 3] = torque
    control = ControlOutput(u, np.zeros((n, 3)), np.zeros((n, 2)))
    act = Actuation(thrusts, np.zeros((n, 2)), np.zeros((n, 4), bool), np.zeros((n, 2), bool))
    return Signals(control, act)


def test_step_watch_trips_only_on_a_sustained_span_of_short_steps():
    watch = StepWatch(1e-5, 4)
    t = 0.0
    for _ in range(4):  # fewer steps than the window: never
        t += 1e-9
        assert watch.accept(t) is None
    t += 1.0  # one long step in the window: its mean is far above the floor
    assert watch.accept(t) is None
    for _ in range(3):
        t += 1e-9
        assert watch.accept(t) is None
    t += 1e-9  # now 4 steps of 1e-9 s: 4e-9 s < 4 × 1e-5 s
    span = watch.accept(t)
    assert span == pytest.approx(4e-9, rel=1e-3)
    fresh = StepWatch(1e-5, 4)
    for k in range(1, 20):  # steps of exactly twice the floor never trip
        assert fresh.accept(k * 2e-5) is None


def test_the_event_names_the_agent_and_the_demand_against_hover_or_the_limit():
    monitor = Monitor(2.0, 8)
    thrusts = np.array([[1.0, 2.0, 3.0, 4.0], [10.0, -4200.0, 5.0, 1.0]])
    spec = paper_spec()  # no rotor limit: the hover thrust m g / 4 is the reference
    event = monitor.unphysical(3.1, 4.9e-3, 1.7e-11, spec, _signals(thrusts, 1930.0))
    hover = spec.total_mass * spec.gravity / 4.0
    assert event.kind == "unphysical" and event.agents == (1,) and event.time == 3.1
    assert hover == pytest.approx(3.92, abs=0.005)  # 1.6 kg robot and arm
    assert event.message.startswith(
        "commanded rotor thrust 4.2e3 N, 1.1e3× its hover thrust of 3.92 N"
    )
    assert "attitude torque of 1.9e3 N·m" in event.message
    assert "fell below 10 µs (500 solver steps covered 4.9 ms, the last 1.7e-11 s)" in (
        event.message
    )
    limited = physical_spec()  # 10 N rotors: the ratio is to the limit
    event = monitor.unphysical(1.0, 1e-3, 1e-9, limited, _signals(thrusts, 5.0))
    assert "420× the rotor limit of 10 N" in event.message


@pytest.mark.slow
def test_an_absurd_gain_ends_unphysical_within_a_bounded_number_of_steps():
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper preset's inertia warning
        scenario = load_scenario(
            "example1",
            overrides={"duration": 10.0, "graph.weight": 5.0, "velocity_graph.weight": 5.0},
        )
        steps: list[float] = []
        result = simulate(scenario, progress=steps.append)
    assert result.status == "unphysical"
    (event,) = result.events
    assert event.kind == "unphysical" and len(event.agents) == 1
    assert "commanded rotor thrust" in event.message and "hover thrust" in event.message
    # Bounded: stopped a window of TIME_SCALE_STEPS after the collapse, where the sweep's
    # max_steps = 50000 used to be the only stop; the run covered only its first second.
    assert result.steps < 4 * TIME_SCALE_STEPS
    assert 0.0 < event.time < 1.0
    assert result.time[-1] == pytest.approx(event.time)  # the log ends at the event
    window = [*steps[-TIME_SCALE_STEPS:], event.time]  # progress is not told the last step
    assert np.ptp(window) < TIME_SCALE_STEPS * TIME_SCALE_FLOOR


def test_every_status_has_a_short_physical_label():
    assert status_label("completed") == "completed"
    assert status_label("flipped") == "flipped\ntilt ≥ 85°"
    assert status_label("collision") == "collision\nd ≤ r"
    assert status_label("unphysical") == f"unphysical\ntime scale < {TIME_SCALE_FLOOR * 1e6:g} µs"
    assert status_label("something new") == "something new"
    from quadmanip.sweep.plot import STATUS_COLOURS

    assert set(STATUS_COLOURS) == set(STATUS_REASONS)  # every status coloured and labelled


def test_sweep_heatmap_cells_name_the_physical_reason(tmp_path, monkeypatch):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    from matplotlib.figure import Figure

    from quadmanip.sweep.plot import sweep_plot

    rows = [  # a 2 × 2 grid: one cell per way of ending
        (0.5, 4.0, "completed", 41.6),
        (1.0, 4.0, "unphysical", None),
        (0.5, 8.0, "flipped", None),
        (1.0, 8.0, "completed", 27.2),
    ]
    frame = pd.DataFrame(
        {
            "run_id": [f"r{k}" for k in range(len(rows))],
            "graph.weight": [r[0] for r in rows],
            "avoidance.detection_radius": [r[1] for r in rows],
            "status": [r[2] for r in rows],
            "formation_time": [np.nan if r[3] is None else r[3] for r in rows],
        }
    )
    frame.to_parquet(tmp_path / "runs.parquet", index=False)
    seen: list[list[str]] = []
    save = Figure.savefig

    def keep_texts(fig, *args, **kwargs):
        ax = fig.axes[0]
        seen.append([t.get_text() for t in ax.texts])
        seen.append([t.get_text() for t in ax.get_legend().get_texts()])
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep_texts)
    kw = {"x": "graph.weight", "y": "detection_radius"}
    sweep_plot(tmp_path, metric="status", out=tmp_path / "status.png", **kw)
    sweep_plot(tmp_path, metric="formation_time", out=tmp_path / "time.png", **kw)
    cells, legend, time_cells, time_legend = seen
    assert "unphysical\ntime scale < 10 µs" in cells and "flipped\ntilt ≥ 85°" in cells
    assert "unphysical: time scale < 10 µs" in legend and "flipped: tilt ≥ 85°" in legend
    assert "unphysical\ntime scale < 10 µs" in time_cells and "41.6" in time_cells
    assert "unphysical: time scale < 10 µs" in time_legend
