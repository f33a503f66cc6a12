"""What the command line imports: `quadmanip --help` loads none of the heavy libraries,
and the package root's names are imported on first use (issue 12, item 2)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("casadi", "scipy", "matplotlib", "xarray", "dask", "pydantic", "h5py", "pandas")


def _modules_after(code: str) -> set[str]:
    """The top-level modules loaded by running ``code`` in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout
    return {name.split(".")[0] for name in json.loads(out.splitlines()[-1])}


@pytest.mark.parametrize(
    "argv", [["--help"], ["run", "--help"], ["sweep", "--help"], ["animate", "--help"]]
)
def test_help_imports_no_heavy_library(argv: list[str]) -> None:
    code = (
        "import contextlib, io\nfrom quadmanip.cli import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    main({argv!r})"
    )
    assert not _modules_after(code) & set(HEAVY)


def test_package_root_is_lazy_and_still_exports_every_name() -> None:
    assert not _modules_after("import quadmanip") & set(HEAVY)
    import quadmanip

    for name in quadmanip.__all__:
        assert getattr(quadmanip, name) is not None, name
    assert set(quadmanip.__all__) <= set(dir(quadmanip))
    from quadmanip import simulate
    from quadmanip.scenario.build import simulate as defined

    assert simulate is defined
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = quadmanip.not_a_name


def test_a_run_without_figures_imports_no_plotting_or_xarray(tmp_path) -> None:
    code = (
        "from quadmanip.cli import main\n"
        f"main(['run', 'example1', '--duration', '0.2', '--quiet', '--no-figures', "
        f"'--out', {str(tmp_path / 'run')!r}])"
    )
    loaded = _modules_after(code)
    assert not loaded & {"matplotlib", "xarray", "dask", "pandas"}
    assert (tmp_path / "run" / "trajectories.nc").is_file()
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "completed"
