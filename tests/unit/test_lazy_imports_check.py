"""`quadmanip check` and `--help` load only what they use (issue 12, item 2, second round).

`check` validates a scenario (pydantic, the sparse graph of SciPy, CasADi for the law's
memory size) but integrates nothing: SciPy's ``integrate`` and ``spatial`` (about 0.3 s of
imports together) and matplotlib stay out. `--help` loads not even NumPy.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _modules_after(code: str) -> set[str]:
    """Every module loaded by running ``code`` in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", probe], capture_output=True, text=True, check=True
    ).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_check_imports_neither_the_integrator_nor_the_kd_tree_nor_plots() -> None:
    loaded = _modules_after(
        "import contextlib, io\nfrom quadmanip.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['check', 'example1']) == 0"
    )
    assert "quadmanip.scenario.checks" in loaded  # it did check
    assert not {"scipy.integrate", "scipy.spatial", "matplotlib", "h5py"} & loaded


@pytest.mark.parametrize("argv", [["--help"], ["animate", "--help"], ["check", "--help"]])
def test_help_imports_no_numpy(argv: list[str]) -> None:
    loaded = _modules_after(
        "import contextlib, io\nfrom quadmanip.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    main({argv!r})"
    )
    assert "numpy" not in loaded


def test_lazy_packages_still_export_every_name() -> None:
    import quadmanip.analysis.animation as animation
    import quadmanip.sim as sim
    import quadmanip.sim.faults as faults
    from quadmanip.analysis.animation.video import render_video
    from quadmanip.sim.result import Result

    for package in (sim, faults, animation):
        for name in package.__all__:
            assert getattr(package, name) is not None, (package.__name__, name)
        assert set(package.__all__) <= set(dir(package))
        with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
            _ = package.not_a_name  # type: ignore[attr-defined]
    assert sim.Result is Result and animation.render_video is render_video


def test_the_solver_table_imports_scipy_integrate_on_first_lookup() -> None:
    loaded = _modules_after("from quadmanip.sim.stepping import SOLVERS\nlist(SOLVERS)")
    assert "scipy.integrate" not in loaded
    import scipy.integrate

    from quadmanip.sim.stepping import SOLVERS

    assert list(SOLVERS) == ["LSODA", "BDF", "Radau", "RK45", "DOP853"]
    assert SOLVERS["LSODA"] is scipy.integrate.LSODA and len(SOLVERS) == 5
    assert "RK23" not in SOLVERS
    with pytest.raises(KeyError):
        SOLVERS["RK23"]
