"""The event lines `quadmanip run` prints for a run that stopped early (issue 10).

tests/integration/test_cli_output.py provokes a real flip; these cover the other kinds
and the wording from a hand-made log.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from quadmanip.cli import _event_lines
from quadmanip.sim.result import Event


def _result(events: list[Event], t_end: float, n: int = 4) -> SimpleNamespace:
    q = np.zeros((2, n, 8))
    q[-1, :, 0] = np.arange(n) * 3.0
    q[-1, 1, 0] = 0.5  # agent 1 at 0.5 m from agent 0
    q[-1, 2, 4] = np.deg2rad(-86.2)  # agent 2 pitched past the limit
    q[-1, 3, 3] = np.deg2rad(85.4)  # agent 3 rolled past it
    return SimpleNamespace(time=np.array([0.0, t_end]), q=q, events=events, safe_distance=0.5)


def test_a_flip_gives_each_agents_tilt() -> None:
    event = Event("flipped", 2.7123, (2, 3), "roll or pitch beyond 85 deg")
    assert _event_lines(_result([event], 2.7123)) == [
        "event: flipped — agents 2, 3 at t = 2.712 s: pitch -86.2°, roll 85.4° "
        "(roll or pitch beyond 85 deg)"
    ]


def test_a_collision_gives_the_distance() -> None:
    event = Event("collision", 4.25, (0, 1), "agents 0 and 1 at 0.5000 m <= r = 0.5 m")
    assert _event_lines(_result([event], 4.25)) == [
        "event: collision — agents 0, 1 at t = 4.25 s: distance 0.5000 m <= r = 0.5 m"
    ]


def test_without_a_sample_at_the_event_the_message_stands() -> None:
    event = Event("flipped", 1.5, (2,), "roll or pitch beyond 85 deg")
    assert _event_lines(_result([event], 2.0)) == [
        "event: flipped — agent 2 at t = 1.5 s: roll or pitch beyond 85 deg"
    ]


def test_divergence_and_interruption_have_no_agents_and_errors_no_event_line() -> None:
    events = [
        Event("diverged", 3.0, (), "state is not finite or beyond 1e6"),
        Event("interrupted", 3.0, (), "interrupted by the user"),
        Event("error", 3.0, (), "the run failed at t = 3 s: boom"),
    ]
    assert _event_lines(_result(events, 3.0)) == [
        "event: diverged at t = 3 s: state is not finite or beyond 1e6",
        "event: interrupted at t = 3 s: interrupted by the user",
    ]


def test_a_large_flip_lists_a_few_agents_and_the_count() -> None:
    event = Event("flipped", 1.0, tuple(range(20)), "roll or pitch beyond 85 deg")
    (line,) = _event_lines(_result([event], 2.0, n=20))
    assert line.startswith("event: flipped — agents 0, 1, 2, 3, 4, 5, … (20 in all) at t = 1 s")
