"""A sweep's output folder: whose it is, that it can be written, one writer at a time.

``DIR/sweep.json`` (the manifest) carries the sweep's fingerprint
(:func:`~quadmanip.sweep.spec.sweep_fingerprint`: its name and run ids). A sweep started
again on its own folder resumes; a *different* sweep (another file, or this one edited) is
refused unless ``overwrite``, since it would replace the folder's table. With
``overwrite`` the row files stay: a row whose run id the new sweep has is its result (the
id hashes everything that decides it), the others are left out of the new table.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.sweep.spec import SweepSpec, sweep_fingerprint
from quadmanip.sweep.table import ROWS_DIR, TABLE_NAME, TRAJECTORIES_DIR

__all__ = ["LOCK_NAME", "MANIFEST_NAME", "SWEEP_COPY_NAME", "check_folder", "sweep_folder"]

MANIFEST_NAME = "sweep.json"
SWEEP_COPY_NAME = "sweep.toml"
LOCK_NAME = ".sweep.lock"


def _refuse(out: Path, what: str) -> QuadmanipInputError:
    return QuadmanipInputError(
        one_line(
            f"{out}: {what}; pass --overwrite to replace its table (rows of runs that did not "
            "change are reused) or choose another --out"
        )
    )


def _stored_fingerprint(manifest: Any) -> str | None:
    if not isinstance(manifest, dict):
        return None
    stored = manifest.get("fingerprint")
    if isinstance(stored, str):
        return stored
    name, run_ids = manifest.get("name"), manifest.get("run_ids")  # before fingerprints
    if isinstance(name, str) and isinstance(run_ids, list):
        return sweep_fingerprint(name, run_ids)
    return None


def _has_files(folder: Path) -> bool:
    return folder.is_dir() and any(not p.name.startswith(".") for p in folder.iterdir())


def check_folder(spec: SweepSpec, out: Path, overwrite: bool = False) -> None:
    """Refuse ``out`` if it holds another sweep's results (unless ``overwrite``).

    Creates nothing. A missing or empty folder, or one that holds this sweep, is fine.
    """
    from quadmanip.io.results import check_parents

    check_parents(out, "--out")
    if not out.is_dir():
        return
    for entry, folder in (
        (ROWS_DIR, True),
        (TRAJECTORIES_DIR, True),
        (TABLE_NAME, False),
        (MANIFEST_NAME, False),
        (SWEEP_COPY_NAME, False),
    ):
        path = out / entry  # in the way of what the sweep writes, even with overwrite
        if path.exists() and path.is_dir() != folder:
            raise QuadmanipInputError(
                one_line(
                    f"{path}: is {'a file' if folder else 'a folder'}, where the sweep writes its "
                    f"{entry}; move it away or choose another --out"
                )
            )
    if overwrite:
        return
    manifest_path = out / MANIFEST_NAME
    if manifest_path.exists():
        try:
            manifest = json.loads(manifest_path.read_text("utf-8"))
        except (OSError, ValueError):
            raise _refuse(
                out,
                f"{MANIFEST_NAME} cannot be read, so it is not known which sweep wrote this folder",
            ) from None
        if _stored_fingerprint(manifest) == spec.fingerprint:
            return
        name = manifest.get("name") if isinstance(manifest, dict) else None
        n = manifest.get("n_runs") if isinstance(manifest, dict) else None
        label = f"'{name}'" if isinstance(name, str) else "unnamed"
        runs = f", {n} run{'s' if n != 1 else ''}" if isinstance(n, int) else ""
        same = " (the sweep file changed since)" if name == spec.name else ""
        raise _refuse(out, f"holds another sweep ({label}{runs}){same}")
    if (
        (out / TABLE_NAME).exists()
        or _has_files(out / ROWS_DIR)
        or _has_files(out / TRAJECTORIES_DIR)
    ):
        raise _refuse(out, f"holds sweep results but no {MANIFEST_NAME}")


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One sweep process per folder at a time (the lock dies with the process)."""
    import fcntl

    handle = open(out / LOCK_NAME, "a+")  # noqa: SIM115 - held for the whole block
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise QuadmanipInputError(
                one_line(
                    f"{out}: another `quadmanip sweep` is writing to this folder; wait for it or "
                    "choose another --out"
                )
            ) from None
        yield
    finally:
        handle.close()


def _write_manifest(spec: SweepSpec, out: Path) -> None:
    from quadmanip.io.results import atomic_write_text

    for folder in (out, out / ROWS_DIR, out / TRAJECTORIES_DIR):  # left by a killed sweep
        for stale in folder.glob(".*.tmp.*"):
            with contextlib.suppress(OSError):
                stale.unlink()
    atomic_write_text(out / MANIFEST_NAME, json.dumps(spec.manifest(), indent=2) + "\n")
    if spec.text:
        atomic_write_text(out / SWEEP_COPY_NAME, spec.text)


@contextlib.contextmanager
def sweep_folder(spec: SweepSpec, out: Path, overwrite: bool = False) -> Iterator[Path]:
    """Check, create and lock ``out`` for ``spec``, write its manifest; yield it.

    Whose folder it is is checked before anything is created, then again under the lock
    (another sweep may have started there meanwhile). The folder is created and probed
    (a file written and removed) so that no run is wasted on a folder that cannot be
    written.
    """
    from quadmanip.io.results import ensure_writable_dir

    check_folder(spec, out, overwrite)
    ensure_writable_dir(out, "--out")
    (out / ROWS_DIR).mkdir(exist_ok=True)
    with _locked(out):
        check_folder(spec, out, overwrite)
        _write_manifest(spec, out)
        yield out
