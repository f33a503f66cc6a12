"""quadmanip.backends: which backend runs, from the law's and the backend's names (issue 11)."""

from __future__ import annotations

import pytest

from quadmanip import backends
from quadmanip.model.compiled import find_compiler


def test_every_registered_law_runs_on_every_backend(monkeypatch) -> None:
    reason = backends.fast_path_obstacle("no-such-law")
    assert reason is not None and "control.law = 'no-such-law' is not a registered law" in reason
    assert "full, " in reason and "simplified" in reason
    for backend in ("auto", "casadi-vm"):
        assert backends.fast_path_obstacle("full", backend) is None
    if find_compiler() is not None:
        assert backends.fast_path_obstacle("full", "compiled") is None
        assert backends.resolve_backend("auto") == "compiled"
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")
    assert backends.resolve_backend("auto") == "casadi-vm"
    assert backends.resolve_backend("casadi-vm") == "casadi-vm"
    for name in ("compiled", "fast"):
        reason = backends.fast_path_obstacle("simplified", name)
        assert reason is not None and reason.startswith(f"'{name}' cannot run this scenario")
        assert "no C compiler (or QUADMANIP_NO_COMPILE is set)" in reason


@pytest.mark.parametrize("name", ["fast", "compiled"])
def test_fast_is_the_old_name_of_compiled(name: str) -> None:
    if find_compiler() is not None:
        assert backends.resolve_backend(name) == "compiled"


def test_reference_is_refused_in_one_line() -> None:
    reason = backends.backend_obstacle("reference")
    assert reason is not None and "\n" not in reason
    assert "test oracle" in reason and all(f"'{b}'" in reason for b in backends.BACKENDS)
