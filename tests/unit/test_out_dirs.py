"""Output folders and files (issue 10): refused early, in one line, with nothing lost.

``check_out_dir`` (run folders), ``ensure_writable_dir`` (create and probe) and
``check_out_file`` (a file such as a plot or an animation).
"""

from __future__ import annotations

import os

import pytest

from quadmanip.errors import QuadmanipInputError
from quadmanip.io import results
from quadmanip.io.results import check_out_dir, check_out_file, ensure_writable_dir


def _tree(root) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(root.rglob("*"))
    }


def test_a_folder_under_a_file_is_refused_before_anything_is_made(tmp_path) -> None:
    blocker = tmp_path / "results.txt"
    blocker.write_text("keep me")
    for create in (False, True):
        with pytest.raises(QuadmanipInputError, match="results.txt is a file, so no folder") as e:
            check_out_dir(blocker / "sub" / "deeper", create=create)
        assert "\n" not in str(e.value) and "--out" in str(e.value)
    with pytest.raises(QuadmanipInputError, match="is a file, not a folder"):
        check_out_dir(blocker)
    assert blocker.read_text() == "keep me" and _tree(tmp_path) == {"results.txt": b"keep me"}


@pytest.mark.parametrize(
    "output",
    [
        "figures/fig04_trajectory.png",
        "trajectories.nc",
        "summary.json",
        "animation.mp4",
        "animation.html",
    ],
)
def test_any_run_output_protects_the_folder(tmp_path, output) -> None:
    out = tmp_path / "run"
    (out / output).parent.mkdir(parents=True, exist_ok=True)
    (out / output).write_bytes(b"earlier")
    with pytest.raises(QuadmanipInputError, match="overwrite") as info:
        check_out_dir(out, create=True)
    assert output.split("/")[0] in str(info.value) or "earlier run" in str(info.value)
    assert (out / output).read_bytes() == b"earlier"
    assert check_out_dir(out, overwrite=True, create=True) == out


def test_an_empty_figures_folder_or_other_files_do_not_count(tmp_path) -> None:
    out = tmp_path / "run"
    (out / "figures").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    assert check_out_dir(out, create=True) == out
    assert sorted(p.name for p in out.iterdir()) == ["figures", "notes.txt"]  # no probe left


def test_create_makes_the_folder_and_leaves_no_probe(tmp_path) -> None:
    out = tmp_path / "a" / "b" / "c"
    assert check_out_dir(out, create=True) == out
    assert out.is_dir() and list(out.iterdir()) == []
    assert not (tmp_path / "x").exists()
    check_out_dir(tmp_path / "x")  # without create: nothing is made
    assert not (tmp_path / "x").exists()


def test_a_folder_that_cannot_be_written_is_refused_and_what_was_made_removed(
    tmp_path, monkeypatch
) -> None:
    def denied(folder) -> None:
        raise PermissionError(13, "Permission denied", str(folder))

    monkeypatch.setattr(results, "_probe", denied)
    with pytest.raises(QuadmanipInputError, match=r"cannot write there \(Permission denied\)"):
        ensure_writable_dir(tmp_path / "new" / "out", "--out")
    assert list(tmp_path.iterdir()) == []  # the folders it made are gone again
    (tmp_path / "kept").mkdir()
    with pytest.raises(QuadmanipInputError, match="choose another --out"):
        check_out_dir(tmp_path / "kept", create=True)
    assert (tmp_path / "kept").is_dir()  # not made by the call: not removed either


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(tmp_path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(QuadmanipInputError, match="cannot write there"):
            check_out_dir(locked / "run", create=True)
        with pytest.raises(QuadmanipInputError, match="cannot write there"):
            check_out_file(locked / "plot.png")
    finally:
        locked.chmod(0o700)


def test_check_out_file(tmp_path) -> None:
    (tmp_path / "a.png").write_bytes(b"old")
    assert check_out_file(tmp_path / "a.png") == tmp_path / "a.png"  # replaced when written
    assert (tmp_path / "a.png").read_bytes() == b"old"
    assert check_out_file(tmp_path / "new" / "dir" / "b.png") == tmp_path / "new" / "dir" / "b.png"
    assert not (tmp_path / "new").exists()  # checked, not made
    with pytest.raises(QuadmanipInputError, match="is a folder; give --out a file name"):
        check_out_file(tmp_path)
    with pytest.raises(QuadmanipInputError, match="a.png is a file, so no folder"):
        check_out_file(tmp_path / "a.png" / "c.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]


def test_control_characters_in_the_path_are_escaped(tmp_path) -> None:
    blocker = tmp_path / "f\rile"
    blocker.write_text("x")
    with pytest.raises(QuadmanipInputError) as info:
        check_out_dir(blocker / "sub")
    assert "\r" not in str(info.value) and "f\\rile" in str(info.value)


@pytest.mark.parametrize(
    ("name", "folder"), [("figures", False), ("trajectories.nc", True), ("summary.json", True)]
)
def test_something_in_the_way_of_the_outputs_is_refused_even_with_overwrite(
    tmp_path, name, folder
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    if folder:
        (out / name).mkdir()
    else:
        (out / name).write_text("x")
    for overwrite in (False, True):
        with pytest.raises(QuadmanipInputError, match=f"where the run writes its {name}"):
            check_out_dir(out, overwrite=overwrite, create=True)
