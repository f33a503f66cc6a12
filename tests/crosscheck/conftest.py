"""The 11-DOF Hextilt runs its model terms in CasADi's VM here: the same expressions, to
round-off, without a minute of gcc per build on a cold kernel cache (model/compiled.py)."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _large_robots_in_the_vm(
    request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch
) -> None:
    if "hextilt" in request.node.name.lower():
        monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")
