"""Large kernels are compiled at -O1 (a pragma first in their C): gcc -O2 takes over 15
minutes on the 11-DOF Hextilt's closed-loop Jacobian, -O1 under a minute (model/compiled.py).
The preset robots' kernels stay below the threshold, so their C and cache keys are unchanged."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

from quadmanip.model import compiled, presets
from quadmanip.model.compiled import LARGE_KERNEL_PRAGMA, generate_c, instructions
from quadmanip.sim.fast import symbolic
from quadmanip.sim.fast.native import NativeLibrary


def _chain(n: int) -> ca.Function:
    """A function of about ``n`` instructions."""
    x = ca.SX.sym("x")
    y = x
    for _ in range(n):
        y = ca.sin(y) + x
    return ca.Function("chain", [x], [y])


def test_only_a_large_function_gets_the_pragma(monkeypatch: pytest.MonkeyPatch) -> None:
    small = _chain(50)
    assert 50 <= instructions(small) < 300
    monkeypatch.setattr(compiled, "LARGE_KERNEL_INSTRUCTIONS", 1000)
    assert not generate_c([small], "small").startswith(LARGE_KERNEL_PRAGMA)
    source = generate_c([small, _chain(2000)], "large")
    assert source.startswith(LARGE_KERNEL_PRAGMA)
    assert source.count("#pragma GCC optimize") == 1


def test_the_presets_kernels_stay_below_the_threshold() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = presets.three_joint_spec(component=True)  # the largest preset
    for law in ("simplified", "full"):
        functions = symbolic.continuous_functions(spec, True, law=law)
        biggest = max(instructions(f) for f in functions)
        assert 50_000 < biggest < compiled.LARGE_KERNEL_INSTRUCTIONS


@pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")
def test_a_library_with_the_pragma_compiles_and_runs(
    tmp_path: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("QUADMANIP_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "LARGE_KERNEL_INSTRUCTIONS", 100)
    fun = _chain(300)
    lib = NativeLibrary(lambda: ([fun], None), tag="t_large", robot="chain", key=None)
    assert lib.compiled
    x = np.array([[0.3], [-1.2]])
    (out,) = lib["chain"](2, x)
    want = np.array([float(fun(v)) for v in x[:, 0]])
    np.testing.assert_allclose(out[:, 0], want, rtol=1e-13)
