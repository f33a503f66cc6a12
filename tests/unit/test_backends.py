"""quadmanip.backends: what the fast path can run, from the law's name (issue 11)."""

from __future__ import annotations

from quadmanip import backends


def test_the_fast_path_rule_takes_the_law_name(monkeypatch) -> None:
    reason = backends.fast_path_obstacle("full")
    assert reason is not None and "control.law = 'full'" in reason
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")
    assert backends.fast_path_obstacle("simplified") == (
        "no C compiler (or QUADMANIP_NO_COMPILE is set)"
    )
