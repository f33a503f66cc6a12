"""Serial or threaded batch calls, by their measured cost (sim/fast/threads.py, issue 16).

The compiled batch kernels time their large calls and run in whichever mode has cost less
per unit of work lately, trying the other now and then, at most OVERHEAD of the time.
These drive the chooser and the switch with made-up costs, no compiler needed.
"""

from __future__ import annotations

import numpy as np

from quadmanip.sim.fast.threads import OVERHEAD, PROBE_MIN, Chooser, Switch


def _drive(chooser: Chooser, costs: dict[int, float], calls: int) -> tuple[list[int], float]:
    """The modes of ``calls`` calls of 100 units whose cost per unit is ``costs[mode]``,
    and their total time over that of the cheaper mode throughout."""
    modes, spent = [], 0.0
    for _ in range(calls):
        mode = chooser.choose()
        chooser.record(mode, costs[mode] * 100, 100)
        modes.append(mode)
        spent += costs[mode] * 100
    return modes, spent / (min(costs.values()) * 100 * calls)


def test_threads_that_pay_are_kept_and_serial_tried_at_a_bounded_cost() -> None:
    chooser = Chooser()
    modes, overhead = _drive(chooser, {0: 2.0, 1: 1.0}, 5000)
    assert modes[: PROBE_MIN + 2] == [0] * PROBE_MIN + [1, 1]  # serial, a try of threads
    assert chooser.best == 1 and 0 < modes.count(0) < 120
    assert overhead < 1 + 1.2 * OVERHEAD


def test_threads_that_cost_many_times_serial_are_dropped() -> None:
    chooser = Chooser()
    modes, overhead = _drive(chooser, {0: 1.0, 1: 50.0}, 20000)  # a thread with no core
    assert chooser.best == 0 and modes.count(1) > 2  # still tried now and then
    assert overhead < 1 + 1.3 * OVERHEAD  # the first call and the tries
    later, overhead = _drive(chooser, {0: 1.0, 1: 50.0}, 20000)
    assert overhead < 1 + 1.1 * OVERHEAD


def test_a_lucky_try_does_not_keep_a_losing_mode() -> None:
    """Threads that now and then find a free core (30 % of calls at half the serial cost,
    the rest at 3x): on average dearer, so serial, and the lucky wins cost ~2 %."""
    rng = np.random.default_rng(0)
    chooser, spent, calls = Chooser(), 0.0, 20000
    for _ in range(calls):
        mode = chooser.choose()
        cost = 1.0 if mode == 0 else (0.5 if rng.random() < 0.3 else 3.0)
        chooser.record(mode, cost * 100, 100)
        spent += cost
    assert chooser.best == 0
    assert spent / calls < 1 + 1.5 * OVERHEAD


def test_the_choice_follows_a_change_of_load() -> None:
    chooser = Chooser()
    _drive(chooser, {0: 2.0, 1: 1.0}, 300)
    assert chooser.best == 1
    _drive(chooser, {0: 2.0, 1: 6.0}, 20)  # another process takes the second core
    assert chooser.best == 0
    modes, _ = _drive(chooser, {0: 2.0, 1: 1.0}, 400)  # and gives it back
    assert chooser.best == 1 and modes[-200:].count(1) >= 195  # serial only tried
    assert modes.index(1) <= int(4.0 / OVERHEAD / 2.0) + PROBE_MIN  # the next try won


def test_the_switch_sets_the_threads_only_for_large_calls_and_on_change() -> None:
    used: list[int] = []

    def use(count: int) -> int:
        used.append(count)
        return count

    switch = Switch(lambda count, min_work: count, use)
    assert switch.set(2, 256, adaptive=True) == 2 and switch.openmp
    chooser = Chooser()
    assert switch.run(chooser, 100, lambda: "small") == "small"
    assert chooser.countdown == PROBE_MIN and used == []  # below the threshold: not timed
    switch.run(chooser, 1000, lambda: None)  # serial at first
    switch.run(chooser, 1000, lambda: None)
    assert used == [1] and switch.current == 1 and chooser.countdown == PROBE_MIN - 2
    switch.set(2, 256, adaptive=False)
    switch.run(Chooser(), 1000, lambda: None)
    assert switch.current == 2
    serial = Switch(lambda count, min_work: 0, lambda count: count)  # built without OpenMP
    assert serial.set(4, 0, adaptive=True) == 1 and not serial.openmp
