"""The text of `quadmanip run`'s progress bar (issue 10).

It used to pass its total by round-off (tqdm warned "clamping frac to range [0, 1]" in the
middle of the bar and ended on a negative ETA, ``<-00:00``), and its rate switched to
seconds per simulated second (``s/s sim``) while the kernels compiled. These drive the
bar with a fake clock and read every frame it draws.
"""

from __future__ import annotations

import io
import re
import warnings

import pytest

from quadmanip.cli import _progress_bar

FRAME = re.compile(
    r"^\s*\d{1,3}%\|[^|]*\| (?P<n>\d+\.\d\d)/(?P<total>\d+\.\d\d) s sim "
    r"\[(?P<elapsed>\d\d:\d\d)<(?P<remaining>\d\d:\d\d|\?), (?P<speed>[^ ]+)× real time\]\s*$"
)


def _frames(
    times: list[float], total: float, wall_per_step: float, compile_s: float = 0.0
) -> list[str]:
    """Every frame the bar draws for the progress calls ``times`` on a fake clock."""
    out = io.StringIO()
    now = [0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # tqdm's "clamping frac" is a TqdmWarning
        bar, update = _progress_bar(total, True, file=out)
        bar._time = lambda: now[0]
        now[0] += compile_s  # the kernels compile before the first step
        for t in times:
            now[0] += wall_per_step
            update(t)
        bar.close()
    text = out.getvalue()
    assert "clamping" not in text
    return [f for f in re.split(r"[\r\n]", text) if f.strip()]


def _check(frames: list[str], total: float) -> list[re.Match[str]]:
    matches = []
    for frame in frames:
        match = FRAME.match(frame)
        assert match, f"unexpected frame {frame!r}"
        assert "<-" not in frame and "s/s" not in frame
        assert float(match["n"]) <= float(match["total"]) == pytest.approx(total, abs=0.005)
        matches.append(match)
    return matches


def test_rounded_steps_never_pass_the_total_nor_go_negative() -> None:
    # steps that do not add up to the total in floating point, and a last step past it
    times = [k * 0.0107 for k in range(1, 187)] + [1.9999999999, 2.0, 2.0000004, 2.013]
    frames = _frames(times, 2.0, 0.05)
    matches = _check(frames, 2.0)
    last = matches[-1]
    assert last["n"] == "2.00" and frames[-1].lstrip().startswith("100%")
    assert last["remaining"] == "00:00"


def test_the_unit_stays_put_when_the_run_is_slower_than_real_time() -> None:
    # 1 s of wall clock per 0.01 s simulated: tqdm's own rate turns into "s/s sim" here
    times = [k * 0.01 for k in range(1, 101)]
    matches = _check(_frames(times, 1.0, 1.0), 1.0)
    speeds = {m["speed"] for m in matches}
    assert "0.01" in speeds and speeds <= {"?", "0.01"}


def test_the_clock_starts_with_the_first_step_not_the_compile() -> None:
    times = [k * 0.04 for k in range(1, 101)]  # 4 s simulated, 0.025 s of wall clock a step
    matches = _check(_frames(times, 4.0, 0.025, compile_s=13.0), 4.0)
    assert matches[-1]["elapsed"] == "00:02"  # 99 steps after the first: 2.475 s
    assert matches[-1]["speed"] == "1.6"


def test_a_run_that_stops_early_ends_where_it_stopped() -> None:
    frames = _frames([k * 0.1 for k in range(1, 28)], 4.0, 0.01)
    last = _check(frames, 4.0)[-1]
    assert last["n"] == "2.70" and frames[-1].lstrip().startswith("68%")


def test_a_disabled_bar_writes_nothing() -> None:
    out = io.StringIO()
    bar, update = _progress_bar(3.0, False, file=out)
    for t in (1.0, 2.0, 3.0):
        update(t)
    bar.close()
    assert out.getvalue() == ""
