"""A hexarotor in the animation and the HTML viewer (issue 15 follow-up): six rotors drawn
where the layout puts them, each ring in its (tilted) disc, in headless Chromium too."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from quadmanip.analysis import viewer
from quadmanip.analysis.animation import render_frame

CHROMIUM = "/usr/bin/chromium"


@pytest.fixture(autouse=True)
def _no_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QUADMANIP_NO_COMPILE", "1")


def hex_run(path: Path, steps: int = 21) -> Path:
    """A run folder of two paper robots on tilted hexarotor rotors, turning as they fly."""
    import xarray as xr

    t = np.arange(steps) * 0.1
    q = np.zeros((steps, 2, 8))
    q[:, :, 0] = [-1.0, 1.0]
    q[:, :, 2] = 2.0 + 0.1 * t[:, None]
    q[:, :, 3] = 0.3 * np.sin(t)[:, None]  # roll
    q[:, :, 5] = t[:, None]  # yaw
    scenario = {
        "name": "hex-viewer",
        "robot": {"preset": "paper", "rotors": "hex-tilted"},
        "avoidance": {"detection_radius": 1.5, "safe_distance": 0.5},
    }
    ds = xr.Dataset(
        {"q": (("time", "agent", "dof"), q)},
        coords={
            "time": t,
            "agent": np.arange(2),
            "dof": ["x", "y", "z", "phi", "theta", "psi", "alpha1", "alpha2"],
        },
        attrs={
            "scenario_json": json.dumps(scenario),
            "status": "completed",
            "detection_radius": 1.5,
            "safe_distance": 0.5,
        },
    )
    path.mkdir(parents=True)
    ds.to_netcdf(path / "trajectories.nc", engine="h5netcdf")
    return path


def test_viewer_payload_carries_every_rotor(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        payload = viewer.viewer_payload(hex_run(tmp_path / "run"))
    layout = payload["layout"]
    assert payload["K"] == 1 + 6 + 3  # centre, six hubs, arm chain (no plate)
    assert layout["nRotors"] == 6 and layout["links"] == 7 and layout["nLinks"] == 3
    assert layout["arms"] == [[0, 3], [1, 4], [2, 5]]  # three diameters
    assert len(layout["rotorBasis"]["m"]) == 6


def test_a_hexarotor_frame_renders(tmp_path: Path) -> None:
    run = hex_run(tmp_path / "run")
    from PIL import Image

    out = render_frame(run, tmp_path / "frame.png", 1.0, size="480x320", robot_scale=1.0)
    image = np.asarray(Image.open(out).convert("L"))
    assert image.shape == (320, 480) and image.std() > 5


@pytest.mark.slow
@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"{CHROMIUM} missing")
def test_a_hexarotor_in_headless_chromium(tmp_path: Path) -> None:
    pytest.importorskip("playwright.sync_api", reason="playwright not installed")
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = viewer.write_viewer(hex_run(tmp_path / "run"), tmp_path / "hex.html")
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 900, "height": 600})
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(out.as_uri())
            page.wait_for_function(
                "window.quadmanipViewer && window.quadmanipViewer.ready", timeout=15_000
            )
            shot = tmp_path / "hex.png"
            page.locator("canvas#view").screenshot(path=str(shot))
            assert np.asarray(Image.open(shot).convert("L")).std() > 5
        finally:
            browser.close()
    assert errors == []
