"""quadmanip.backends: what each path can run, from the law's name (issue 11)."""

from __future__ import annotations

from quadmanip import backends
from quadmanip.model.compiled import find_compiler


def test_the_fast_path_runs_every_registered_law(monkeypatch) -> None:
    reason = backends.fast_path_obstacle("no-such-law")
    assert reason is not None and "control.law = 'no-such-law' is not a registered law" in reason
    assert "full, simplified" in reason
    if find_compiler() is not None:
        assert backends.fast_path_obstacle("full") is None  # compiled too (issue 11)
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")
    for law in ("simplified", "full"):
        assert backends.fast_path_obstacle(law) == (
            "no C compiler (or QUADMANIP_NO_COMPILE is set)"
        )


def test_the_reference_path_runs_the_paper_laws_only() -> None:
    assert backends.reference_path_obstacle("simplified") is None
    assert backends.reference_path_obstacle("full") is None
    reason = backends.reference_path_obstacle("pd-gravity")
    assert reason is not None and "control.law = 'pd-gravity'" in reason
    assert "'simplified' and 'full'" in reason
