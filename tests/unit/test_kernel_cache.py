"""The compiled-kernel cache is keyed on the generated C, behind an index (issue 10).

A library is named by a hash of its C file (with the compiler, flags and CasADi's
version), so code built from a changed model gets a library of its own instead of an old
one; the same code loads the cached library without compiling. An index in front of that
key (the package's source, the caller's key, the compiler's fingerprint, flags, CasADi,
CPU) lets a hit load the library without building a CasADi expression or writing C. Tiny
functions keep these fast; tests/integration/test_kernel_rebuild.py does the same with the
real model and across processes.
"""

from __future__ import annotations

import logging
import subprocess

import casadi as ca
import numpy as np
import pytest

from quadmanip.model import compiled
from quadmanip.model.compiled import clear_index, compile_function, function_digest
from quadmanip.sim.fast import native
from quadmanip.sim.fast.native import NativeLibrary, library_digest, library_index_name

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")

#: Stands for a constant of the model the kernels are built from.
MODEL = {"scale": 2.0}


def _build() -> tuple[list[ca.Function], ca.Function | None]:
    x = ca.SX.sym("x", 2)
    return [ca.Function("tiny", [x], [MODEL["scale"] * x])], None


def _library(robot: str = "tiny", key: str | None = "tiny") -> NativeLibrary:
    return NativeLibrary(_build, tag="t", robot=robot, key=key)


def _tiny(lib: NativeLibrary) -> np.ndarray:
    (out,) = lib["tiny"](1, np.array([[1.0, 3.0]]))
    return out


def _refuse(*args, **kwargs):
    raise AssertionError("an index hit built CasADi functions, wrote C or ran a program")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADMANIP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setitem(MODEL, "scale", 2.0)
    return tmp_path / "cache"


def _compile_lines(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "quadmanip.kernels"]


def test_a_changed_model_rebuilds_the_library_and_the_same_one_hits(cache, caplog) -> None:
    caplog.set_level(logging.INFO, logger="quadmanip.kernels")
    first = _library(key=f"scale={MODEL['scale']}")
    assert first.compiled and not first.indexed
    np.testing.assert_array_equal(_tiny(first), [[2.0, 6.0]])
    mtime = first.path.stat().st_mtime_ns

    again = _library(key=f"scale={MODEL['scale']}")
    assert again.indexed and not again.compiled and again.path == first.path
    assert again.path.stat().st_mtime_ns == mtime  # loaded, not rebuilt
    np.testing.assert_array_equal(_tiny(again), [[2.0, 6.0]])

    MODEL["scale"] = 5.0  # the model changed, and so did the caller's key
    changed = _library(key=f"scale={MODEL['scale']}")
    assert changed.compiled and not changed.indexed and changed.path != first.path
    np.testing.assert_array_equal(_tiny(changed), [[5.0, 15.0]])
    assert sorted(p.name for p in cache.glob("t_*.so")) == sorted(
        [first.path.name, changed.path.name]
    )
    # announced once for this robot and folder, before the first compile only
    assert _compile_lines(caplog) == [
        f"compiling kernels for robot 'tiny' (once, cached in {cache})"
    ]


def test_an_in_memory_change_is_seen_once_the_index_is_cleared(cache) -> None:
    first = _library()
    MODEL["scale"] = 5.0  # not in the source, not in the key: the index cannot see it
    hidden = _library()
    assert hidden.indexed and hidden.path == first.path
    clear_index()
    changed = _library()  # the C is written again: a new hash, a new library
    assert changed.compiled and not changed.indexed and changed.path != first.path
    np.testing.assert_array_equal(_tiny(changed), [[5.0, 15.0]])


def test_a_hit_builds_no_function_writes_no_c_and_runs_nothing(cache, monkeypatch) -> None:
    first = _library()
    for module, name in [
        (compiled, "generate_c"),
        (native, "generate_c"),
        (native, "library_source"),
        (native, "compiler_identity"),
        (compiled.subprocess, "run"),
    ]:
        monkeypatch.setattr(module, name, _refuse)
    hit = NativeLibrary(_refuse, tag="t", robot="tiny", key="tiny")  # type: ignore[arg-type]
    assert hit.indexed and not hit.compiled and hit.path == first.path
    np.testing.assert_array_equal(_tiny(hit), [[2.0, 6.0]])


def test_without_a_key_the_c_is_always_written(cache, monkeypatch) -> None:
    _library(key=None)
    assert not list((cache / "index").glob("t_*.json"))
    monkeypatch.setattr(native, "generate_c", _refuse)
    with pytest.raises(AssertionError, match="index hit"):
        _library(key=None)


def test_an_edit_of_the_package_source_misses_the_index(cache, tmp_path, monkeypatch) -> None:
    root = tmp_path / "pkg"
    (root / "model").mkdir(parents=True)
    (root / "model" / "constants.py").write_text("SCALE = 2.0\n")
    monkeypatch.setattr(compiled, "PACKAGE_ROOT", root)
    first = _library()
    assert _library().indexed
    (root / "model" / "constants.py").write_text("SCALE = 3.0\n")
    compiled._source_digest.cache_clear()  # as a new process would start
    edited = _library()
    # the index missed, so the C was written again; the same C finds the same library
    assert not edited.indexed and not edited.compiled and edited.path == first.path
    assert _library().indexed
    assert len(list((cache / "index").glob("t_*.json"))) == 2


def test_a_damaged_or_dangling_entry_is_rebuilt(cache) -> None:
    first = _library()
    (entry,) = (cache / "index").glob("t_*.json")
    entry.write_text("{not json")
    damaged = _library()
    assert not damaged.indexed and not damaged.compiled and damaged.path == first.path
    entry.write_text('{"library": "t_gone.so", "functions": [], "rk4": false}')
    assert not _library().indexed
    first.path.unlink()
    rebuilt = _library()
    assert rebuilt.compiled and rebuilt.path == first.path
    np.testing.assert_array_equal(_tiny(rebuilt), [[2.0, 6.0]])
    assert _library().indexed


def test_compile_function_is_keyed_on_its_c_too(cache, caplog) -> None:
    caplog.set_level(logging.INFO, logger="quadmanip.kernels")
    x = ca.SX.sym("x")

    def native_twin(scale: float) -> ca.Function:
        return compile_function(ca.Function("twin", [x], [scale * x]), robot="twin-robot")

    assert float(native_twin(2.0)(3.0)) == 6.0
    assert float(native_twin(7.0)(3.0)) == 21.0
    assert float(native_twin(2.0)(3.0)) == 6.0
    assert len(list(cache.glob("twin_*.so"))) == 2
    assert len(list((cache / "index").glob("twin_*.json"))) == 2
    assert _compile_lines(caplog) == [
        f"compiling kernels for robot 'twin-robot' (once, cached in {cache})"
    ]


def test_compile_function_hits_its_index_without_writing_c(cache, monkeypatch) -> None:
    x = ca.SX.sym("x")
    fun = ca.Function("hit_twin", [x], [3 * x])
    compile_function(fun)
    monkeypatch.setattr(compiled, "generate_c", _refuse)
    monkeypatch.setattr(compiled.subprocess, "run", _refuse)
    # a function built anew, as in a later process: the same serialization, the same entry
    assert float(compile_function(ca.Function("hit_twin", [x], [3 * x]))(2.0)) == 6.0
    with pytest.raises(AssertionError, match="index hit"):  # a changed one writes its C
        compile_function(ca.Function("hit_twin", [x], [4 * x]))


def test_the_compiler_is_run_once_per_process_at_most(monkeypatch) -> None:
    cc = compiled.find_compiler()
    assert cc is not None
    compiled.compiler_identity(cc)
    monkeypatch.setattr(subprocess, "run", _refuse)
    assert compiled.compiler_identity(cc) == compiled.compiler_identity(cc)
    assert compiled.compiler_fingerprint(cc).count("|") == 2  # path, size, mtime: a stat


def test_the_key_holds_the_compiler_flags_and_casadi_version(monkeypatch) -> None:
    cc = compiled.find_compiler()
    assert cc is not None
    base = library_digest("int f;", cc)
    assert library_digest("int f;", cc) == base
    assert library_digest("int g;", cc) != base
    monkeypatch.setattr(native, "compiler_identity", lambda name: "another compiler")
    assert library_digest("int f;", cc) != base
    monkeypatch.undo()
    monkeypatch.setattr(native, "compile_flags", lambda: ["-O0"])
    assert library_digest("int f;", cc) != base
    monkeypatch.undo()
    monkeypatch.setattr(ca.CasadiMeta, "version", staticmethod(lambda: "0.0.0"))
    assert library_digest("int f;", cc) != base
    assert function_digest("int f;", cc) != function_digest("int g;", cc)


def test_the_index_key_holds_source_inputs_compiler_flags_casadi_and_cpu(
    monkeypatch,
) -> None:
    cc = compiled.find_compiler()
    assert cc is not None
    base = library_index_name("t", "spec", cc)
    assert base.startswith("t_") and library_index_name("t", "spec", cc) == base
    assert library_index_name("u", "spec", cc) != base
    assert library_index_name("t", "another spec", cc) != base
    changes = [
        (compiled, "package_source_digest", lambda: "edited"),
        (native, "compiler_fingerprint", lambda name: "another compiler"),
        (native, "compile_flags", lambda: ["-O0"]),
        (native, "_cpu_tag", lambda: "another cpu"),
        (ca.CasadiMeta, "version", staticmethod(lambda: "0.0.0")),
    ]
    for owner, name, value in changes:
        monkeypatch.setattr(owner, name, value)
        assert library_index_name("t", "spec", cc) != base, name
        monkeypatch.undo()
    monkeypatch.setenv("QUADMANIP_OPENMP", "0")  # on by default (issue 16)
    assert library_index_name("t", "spec", cc) != base


def test_a_cache_hit_says_nothing(cache, caplog) -> None:
    _library(robot="hit")
    compiled._announced.clear()  # as a new process would start
    caplog.set_level(logging.INFO, logger="quadmanip.kernels")
    assert not _library(robot="hit").compiled
    clear_index()
    assert not _library(robot="hit").compiled
    assert _compile_lines(caplog) == []


def test_the_library_is_quiet_by_default(cache, capfd) -> None:
    logging.getLogger("quadmanip.kernels").setLevel(logging.NOTSET)
    _library(robot="quiet")
    captured = capfd.readouterr()
    assert "compiling" not in captured.err + captured.out
