"""save_png (one layout, one render) writes the same pixels as matplotlib's savefig (issue 12).

Every figure of a run is drawn twice: once as the package saves it, once with
``Figure.savefig`` (which lays the figure out and draws it twice); the decoded images must
be equal, pixel for pixel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from quadmanip.analysis import clearance_figure, figure_style, figures
from quadmanip.analysis.figures import paper_figures

from .test_figures import make_result


def _savefig(fig, path: Path, tight: bool = False) -> Path:  # type: ignore[no-untyped-def]
    """The reference: matplotlib's own savefig, as the figures were written before."""
    extra = {"bbox_inches": "tight", "pad_inches": 0.15} if tight else {}
    fig.savefig(path, format="png", dpi=figure_style.DPI, **extra)
    return path


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


def _same_pixels(result, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:  # type: ignore[no-untyped-def]
    ours = paper_figures(result, tmp_path / "ours")
    monkeypatch.setattr(figures, "save_png", _savefig)
    monkeypatch.setattr(clearance_figure, "save_png", _savefig)
    theirs = paper_figures(result, tmp_path / "savefig")
    assert [p.name for p in ours] == [p.name for p in theirs]
    for a, b in zip(ours, theirs, strict=True):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name
    return [p.name for p in ours]


@pytest.mark.parametrize(("n", "spikes", "component"), [(4, True, True), (16, False, False)])
def test_save_png_draws_what_savefig_draws(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, n: int, spikes: bool, component: bool
) -> None:
    names = _same_pixels(
        make_result("example2", n=n, spikes=spikes, component=component), tmp_path, monkeypatch
    )
    assert "thrusts.png" in names and "clearance.png" in names
    assert ("start_3d.png" in names) is component  # the tight (savefig) path is covered too


@pytest.mark.slow
def test_save_png_draws_what_savefig_draws_for_example1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import warnings

    from quadmanip import load_scenario, simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper preset's inertia warning
        result = simulate(load_scenario("example1", overrides={"duration": 20.0}))
    assert len(_same_pixels(result, tmp_path, monkeypatch)) == 8
