"""One run's files: the atomic writers, the NetCDF dataset, and reading a run folder back.

The NetCDF layout and its writers live in :mod:`quadmanip.io.dataset` and are re-exported
here (``to_dataset``, ``write_netcdf``, ``dataset_parts``, ``netcdf_engine``).

Every file goes to a temporary name in its own directory and is moved into place with
``os.replace``, so a reader never sees half a file. :func:`check_out_dir` refuses a folder
that already holds a run unless ``overwrite``. This module writes and reads files and
draws nothing: :func:`quadmanip.runfolder.write_run` composes a whole run folder
(trajectories.nc, figures/*.png, summary.json) from it and :mod:`quadmanip.analysis`.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.io.dataset import (
    NETCDF_ENGINE,
    dataset_parts,
    netcdf_engine,
    to_dataset,
    write_netcdf,
)

SUMMARY_NAME = "summary.json"
TRAJECTORIES_NAME = "trajectories.nc"
FIGURES_DIR = "figures"

__all__ = [
    "FIGURES_DIR",
    "NETCDF_ENGINE",
    "SUMMARY_NAME",
    "TRAJECTORIES_NAME",
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_out_dir",
    "check_out_file",
    "check_parents",
    "ensure_writable_dir",
    "load_run",
    "load_summary",
    "dataset_parts",
    "netcdf_engine",
    "to_dataset",
    "write_netcdf",
]


# ----------------------------------------------------------------- atomic files
@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The temporary file keeps ``path``'s suffix (so writers that look at the extension
    work) and is removed if the block raises. The parent directory is created.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Not tempfile.mkstemp: its 0600 mode would stick to the final file; this honours umask.
    while True:
        tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, os.replace)."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode(encoding))


# ----------------------------------------------------------------- run folders
#: What a run (``quadmanip.runfolder.write_run``, ``quadmanip animate``) puts in its folder.
RUN_OUTPUTS = (
    SUMMARY_NAME,
    TRAJECTORIES_NAME,
    FIGURES_DIR,
    "animation.mp4",
    "animation.gif",
    "animation.html",
)


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # e.g. a parent without search permission: creating it will say so
        return False


def check_parents(out: Path, flag: str, subject: Path | None = None) -> None:
    """Refuse the folder ``out`` when it, or the nearest existing path above it, is a file.

    ``subject`` is what the message names (default ``out``; a file to write in ``out``).
    """
    subject = out if subject is None else subject
    for place in (out, *out.parents):
        if _exists(place):
            if place.is_dir():
                return
            where = (
                "is a file, not a folder"
                if place == subject
                else (f"{place} is a file, so no folder can be made under it")
            )
            raise QuadmanipInputError(one_line(f"{subject}: {where}; choose another {flag}"))


def _earlier_output(out: Path) -> str | None:
    """The first quadmanip output found in ``out`` (an empty figures/ does not count)."""
    for name in RUN_OUTPUTS:
        path = out / name
        if name == FIGURES_DIR:
            try:
                if path.is_dir() and any(path.iterdir()):
                    return f"{FIGURES_DIR}/"
            except OSError:  # unreadable: it may hold anything
                return f"{FIGURES_DIR}/"
        elif _exists(path):
            return name
    return None


def _probe(folder: Path) -> None:
    """Write and remove a file in ``folder``; raise an OSError if that fails."""
    probe = folder / f".quadmanip-probe-{secrets.token_hex(6)}"
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        os.write(fd, b"quadmanip")
    finally:
        os.close(fd)
        probe.unlink()


def _cannot_write(out: Path, flag: str, exc: OSError) -> QuadmanipInputError:
    reason = exc.strerror or type(exc).__name__
    return QuadmanipInputError(
        one_line(f"{out}: cannot write there ({reason}); choose another {flag}")
    )


def _missing_folders(out: Path) -> list[Path]:
    """``out`` and the folders above it that do not exist yet, deepest first."""
    missing: list[Path] = []
    for place in (out, *out.parents):
        if _exists(place):
            break
        missing.append(place)
    return missing


def ensure_writable_dir(out_dir: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Create ``out_dir`` (and its parents) and check a file can be written in it.

    A probe file is written and removed. If either step fails, the folders this call made
    are removed again and a one-line :class:`QuadmanipInputError` names the folder and
    ``flag`` (the option that chose it).
    """
    out = Path(out_dir)
    check_parents(out, flag)
    made: list[Path] = []
    try:
        for place in reversed(_missing_folders(out)):
            try:
                place.mkdir()
            except FileExistsError:  # made meanwhile by someone else: fine if a folder
                if not place.is_dir():
                    raise
                continue
            made.append(place)
        _probe(out)
    except OSError as exc:
        for place in reversed(made):
            with contextlib.suppress(OSError):
                place.rmdir()
        raise _cannot_write(out, flag, exc) from None
    return out


def check_out_file(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check, creating nothing, that the file ``path`` can be written; return it.

    Refused: an existing folder at ``path``, a file where a folder above it should be, and
    a nearest existing folder in which no file can be written (probed). An existing file
    at ``path`` is fine (writing replaces it).
    """
    target = Path(path)
    if target.is_dir():
        raise QuadmanipInputError(
            one_line(f"{target}: is a folder; give {flag} a file name inside it")
        )
    check_parents(target.parent, flag, subject=target)
    missing = _missing_folders(target.parent)
    folder = missing[-1].parent if missing else target.parent
    try:
        _probe(folder)
    except OSError as exc:
        raise _cannot_write(folder, flag, exc) from None
    return target


def check_out_dir(
    out_dir: str | os.PathLike[str], overwrite: bool = False, create: bool = False
) -> Path:
    """Refuse a folder that holds quadmanip output (unless ``overwrite``); return it.

    Output is any of :data:`RUN_OUTPUTS`, so a folder with ``figures/`` but no summary (a
    run that was stopped while writing) is protected too. With ``create`` the folder is
    made and probed by :func:`ensure_writable_dir`, so that a run cannot finish only to
    find it cannot write its results.
    """
    out = Path(out_dir)
    check_parents(out, "--out")
    for name, folder in ((SUMMARY_NAME, False), (TRAJECTORIES_NAME, False), (FIGURES_DIR, True)):
        path = out / name  # in the way of what the run writes, even with overwrite
        if _exists(path) and path.is_dir() != folder:
            kind = "a file" if folder else "a folder"
            raise QuadmanipInputError(
                one_line(
                    f"{path}: is {kind}, where the run writes its {name}; move it away or choose "
                    "another --out"
                )
            )
    if not overwrite:
        found = _earlier_output(out) if out.is_dir() else None
        if found == SUMMARY_NAME or found == TRAJECTORIES_NAME:
            raise QuadmanipInputError(
                one_line(
                    f"{out}: holds an earlier run; pass overwrite=True (--overwrite on the command "
                    "line) to replace it, or choose another folder (--out)"
                )
            )
        if found is not None:
            raise QuadmanipInputError(
                one_line(
                    f"{out}: holds quadmanip output ({found}) but no {SUMMARY_NAME}; pass "
                    "overwrite=True (--overwrite on the command line) to replace it, or choose "
                    "another folder (--out)"
                )
            )
    if create:
        ensure_writable_dir(out, "--out")
    return out


def load_run(out_dir: str | os.PathLike[str]) -> Any:
    """The trajectories of a written run as an in-memory :class:`xarray.Dataset`."""
    import xarray as xr

    path = Path(out_dir) / TRAJECTORIES_NAME
    if not path.is_file():
        raise QuadmanipInputError(
            f"{Path(out_dir)}: no {TRAJECTORIES_NAME} here; is it a run folder?"
        )
    with xr.open_dataset(path, engine=netcdf_engine()) as ds:
        return ds.load()


def load_summary(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The summary.json of a written run."""
    path = Path(out_dir) / SUMMARY_NAME
    if not path.is_file():
        raise QuadmanipInputError(f"{Path(out_dir)}: no {SUMMARY_NAME} here; is it a run folder?")
    return json.loads(path.read_text(encoding="utf-8"))
