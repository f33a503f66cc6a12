"""Animations of a short real run in every format, read back and checked.

One 2 s run of Example 2 (the robots carry plates) is simulated once per module; mp4 and
gif are rendered small and read back for frame count and size, and the HTML viewer is
driven end to end in headless Chromium (Debian's ``chromium``; ``make test`` installs it).
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from quadmanip.analysis import animation, viewer
from quadmanip.cli import main
from quadmanip.errors import QuadmanipInputError

DURATION = 2.0
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from quadmanip.runfolder import write_run
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(load_scenario("example2", overrides={"duration": DURATION}))
    assert result.status == "completed"
    out = tmp_path_factory.mktemp("run") / "example2"
    write_run(result, out, figures=False)
    return out


def synthetic_run(path: Path, n: int, steps: int, component: bool = False) -> Path:
    """A run folder with only what the animations read: q, time and the attributes."""
    import xarray as xr

    t = np.arange(steps) * 0.1
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    phase = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    q = np.zeros((steps, n, 8))
    q[:, :, 0] = 3.0 * grid[:, 0] + np.cos(0.3 * t[:, None] + phase)
    q[:, :, 1] = 3.0 * grid[:, 1] + np.sin(0.3 * t[:, None] + phase)
    q[:, :, 2] = 5.0
    scenario = {
        "name": f"synthetic-{n}",
        "robot": {"preset": "paper", "component": component},
        "avoidance": {"detection_radius": 1.5, "safe_distance": 0.5},
    }
    ds = xr.Dataset(
        {"q": (("time", "agent", "dof"), q)},
        coords={
            "time": t,
            "agent": np.arange(n),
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


# ----------------------------------------------------------------- mp4 and gif
def test_mp4_frame_count_and_size(run_dir: Path, tmp_path: Path) -> None:
    import imageio

    fps = 10
    out = animation.render_video(
        run_dir, tmp_path / "a.mp4", fps=fps, size="320x240", spheres=True, progress=False
    )
    assert out == tmp_path / "a.mp4"
    reader = imageio.get_reader(out, format="FFMPEG")
    try:
        frames = [frame for frame in reader]
        meta = reader.get_meta_data()
    finally:
        reader.close()
    assert len(frames) == int(DURATION * fps) + 1
    assert frames[0].shape == (240, 320, 3)
    assert meta["fps"] == pytest.approx(fps)
    assert np.asarray(frames[0], dtype=float).std() > 5  # not a blank picture
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically: no temporary left


def test_gif_frame_count_size_and_motion(run_dir: Path, tmp_path: Path) -> None:
    import imageio.v3 as iio
    from PIL import Image

    fps, speed = 10, 2.0
    out = animation.render_video(
        run_dir,
        tmp_path / "a.gif",
        "gif",
        fps=fps,
        speed=speed,
        agents="1,3",
        size=(320, 240),
        progress=False,
    )
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (int(DURATION * fps / speed) + 1, 240, 320)
    with Image.open(out) as im:
        assert im.n_frames == frames.shape[0]
        assert im.info["duration"] == 100  # 1 / fps
        assert im.info.get("loop") == 0
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 0  # they moved


def gif_delays(path: Path) -> list[int]:
    from PIL import Image

    with Image.open(path) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    return delays


def test_gif_plays_as_long_as_the_run(run_dir: Path, tmp_path: Path) -> None:
    # 30 fps would need 33.3 ms frames, which a gif cannot store: it gets 25 fps (40 ms).
    with pytest.warns(UserWarning, match="--fps 30: a gif frame lasts whole hundredths"):
        out = animation.render_video(
            run_dir, tmp_path / "a.gif", fps=30, size="160x128", progress=False
        )
    delays = gif_delays(out)
    assert set(delays) == {40}
    assert abs(sum(delays) - 1000 * DURATION) <= 40  # the run's length, within one frame
    speed = 4.0
    fast = animation.render_video(
        run_dir, tmp_path / "fast.gif", speed=speed, size="160x128", progress=False
    )
    delays = gif_delays(fast)
    assert len(delays) == int(DURATION * animation.GIF_FPS / speed) + 1
    assert abs(sum(delays) - 1000 * DURATION / speed) <= 40


def test_gif_max_mb_drops_frames_and_keeps_the_clock(run_dir: Path, tmp_path: Path) -> None:
    full = animation.render_video(
        run_dir, tmp_path / "full.gif", size="320x240", max_mb=0, progress=False
    )
    size = full.stat().st_size
    bound = size / 3
    with pytest.warns(UserWarning, match="kept 1 frame in"):
        small = animation.render_video(
            run_dir, tmp_path / "small.gif", size="320x240", max_mb=bound / 1e6, progress=False
        )
    assert small.stat().st_size <= bound
    delays = gif_delays(small)
    assert len(delays) < len(gif_delays(full))
    assert abs(sum(delays) - 1000 * DURATION) <= max(delays)  # within one (longer) frame


def test_render_frame_png(run_dir: Path, tmp_path: Path) -> None:
    from PIL import Image

    out = animation.render_frame(run_dir, tmp_path / "end.png", size="480x368")
    with Image.open(out) as im:
        assert im.size == (480, 368)
        assert np.asarray(im.convert("L"), dtype=float).std() > 5


def test_points_mode_for_large_teams(tmp_path: Path) -> None:
    import imageio.v3 as iio

    run = synthetic_run(tmp_path / "big", animation.POINTS_ABOVE + 50, 11)
    out = animation.render_video(run, tmp_path / "big.gif", fps=5, size="256x192", progress=False)
    assert iio.imread(out, index=None).shape[:3] == (6, 192, 256)


# ----------------------------------------------------------------- html
def test_html_payload_and_decimation(tmp_path: Path) -> None:
    run = synthetic_run(tmp_path / "team", 1000, 800)
    payload = viewer.viewer_payload(run)
    assert payload["mode"] == "points" and payload["K"] == 1
    frames = len(payload["times"])
    assert 2 <= frames <= viewer.MAX_FRAMES
    assert frames * 1000 * 3 <= viewer.VALUE_BUDGET
    assert len(payload["points"]) == 4 * -(-frames * 1000 * 3 * 2 // 3)  # base64 of uint16
    assert payload["distance"]["series"][0]["label"] == "min over pairs"
    page = viewer.render_html(payload)
    assert len(page) < 6_000_000
    assert "http://" not in page and "https://" not in page  # nothing to fetch


def test_html_needs_no_network_and_names_agents(run_dir: Path, tmp_path: Path) -> None:
    out = viewer.write_viewer(run_dir, tmp_path / "v.html", agents=[2, 4])
    page = out.read_text()
    for tag in ("<script src", "<link ", "@import", "url("):
        assert tag not in page
    data = page.split('id="quadmanip-data">', 1)[1].split("</script>", 1)[0]
    payload = json.loads(data)
    assert payload["agents"] == [2, 4]
    assert payload["K"] == 1 + 4 + 3 + 4  # centre, rotors, arm chain, plate corners
    assert [s["label"] for s in payload["distance"]["series"]] == ["d24"]


@pytest.mark.skipif(
    not Path(CHROMIUM).exists(),
    reason=f"{CHROMIUM} missing: install Debian's package 'chromium' "
    "(apt-get install chromium; `make test` does so as root, saying so first)",
)
def test_html_in_headless_chromium(run_dir: Path, tmp_path: Path) -> None:
    pytest.importorskip("playwright.sync_api", reason="playwright not installed")
    from PIL import Image
    from playwright.sync_api import sync_playwright

    out = viewer.write_viewer(run_dir, tmp_path / "viewer.html", spheres=True)
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1100, "height": 700})
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.route(
                "http*://**", lambda route: (errors.append(route.request.url), route.abort())
            )
            page.goto(out.as_uri())
            page.wait_for_function(
                "window.quadmanipViewer && window.quadmanipViewer.ready", timeout=15_000
            )
            canvas = page.locator("canvas#view")
            assert canvas.is_visible()
            n = page.evaluate("quadmanipViewer.nFrames")
            assert n == int(DURATION / 0.02) + 1  # every logged sample: under the 600 cap
            first = np.asarray(Image.open(_shot(canvas, tmp_path / "first.png")).convert("L"))

            slider = page.locator("input#slider")
            drawn = page.evaluate("quadmanipViewer.draws")
            slider.fill(str(n - 1))
            assert page.evaluate("quadmanipViewer.frame") == n - 1
            assert "2.00 s" in page.locator("#clock").inner_text()
            page.wait_for_function(f"quadmanipViewer.draws > {drawn}", timeout=5_000)
            last = np.asarray(Image.open(_shot(canvas, tmp_path / "last.png")).convert("L"))
            assert last.std() > 10  # not blank
            assert np.abs(last.astype(int) - first.astype(int)).max() > 0  # the robots moved

            drawn = page.evaluate("quadmanipViewer.draws")
            page.locator("#agents input[type=checkbox]").first.uncheck()  # hide agent 1
            page.wait_for_function(f"quadmanipViewer.draws > {drawn}", timeout=5_000)
            hidden = np.asarray(Image.open(_shot(canvas, tmp_path / "hidden.png")).convert("L"))
            assert np.abs(hidden.astype(int) - last.astype(int)).max() > 0
            page.locator("#play").click()
            page.wait_for_function(
                f"quadmanipViewer.playing && quadmanipViewer.frame < {n - 1}", timeout=5_000
            )
            plot = np.asarray(
                Image.open(_shot(page.locator("canvas#plot"), tmp_path / "plot.png")).convert("L")
            )
            assert plot.std() > 5
        finally:
            browser.close()
    assert errors == []


def _shot(locator: object, path: Path) -> Path:
    locator.screenshot(path=str(path))  # type: ignore[attr-defined]
    return path


# ----------------------------------------------------------------- command line
def test_cli_animate_and_run_animate(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli.html"
    assert (
        main(
            [
                "animate",
                str(run_dir),
                "--format",
                "html",
                "--out",
                str(out),
                "--agents",
                "1,3",
                "--quiet",
            ]
        )
        == 0
    )
    assert out.is_file() and str(out) in capsys.readouterr().out
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    assert (
        main(
            ["animate", str(copy), "--format", "gif", "--fps", "4", "--size", "160x128", "--quiet"]
        )
        == 0
    )
    assert (copy / "animation.gif").is_file()

    ran = tmp_path / "ran"
    assert (
        main(
            [
                "run",
                "example2",
                "--duration",
                "0.2",
                "--out",
                str(ran),
                "--quiet",
                "--no-figures",
                "--animate",
                "html",
            ]
        )
        == 0
    )
    assert (ran / "animation.html").is_file()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--agents", "5"], "--agents"),
        (["--agents", "0,1"], "--agents"),
        (["--agents", "two"], "--agents"),
        (["--speed", "0"], "--speed"),
        (["--fps", "-3"], "--fps"),
        (["--out", "x.gif", "--format", "mp4"], "--out"),
        (["--size", "big"], "--size"),
        (["--max-mb", "-1", "--format", "gif"], "--max-mb"),
        (["--max-mb", "5"], "--max-mb"),  # an mp4 is not size-bounded
        (["--max-mb", "5", "--format", "html"], "--max-mb"),
    ],
)
def test_bad_options_name_the_option(
    run_dir: Path, args: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["animate", str(run_dir), "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadmanip: error: ") and needle in err and "\n" not in err


def test_bad_folders(tmp_path: Path) -> None:
    with pytest.raises(QuadmanipInputError, match="does not exist"):
        animation.animate_run(tmp_path / "nowhere", "mp4")
    with pytest.raises(QuadmanipInputError, match="not a run folder"):
        animation.animate_run(tmp_path, "gif")
    (tmp_path / "file").write_text("x")
    with pytest.raises(QuadmanipInputError, match="is a file"):
        viewer.write_viewer(tmp_path / "file")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "trajectories.nc").write_text("not netCDF")
    with pytest.raises(QuadmanipInputError, match="cannot be read"):
        animation.animate_run(broken, "html")
    assert not (broken / "animation.html").exists()
