"""Compile CasADi functions to native code once and keep the library on disk.

CasADi's code generator writes C for a function; we build it with the system C compiler
into ``$QUADMANIP_CACHE`` (default ``~/.cache/quadmanip``), named by a hash of that C file
with the compiler, its flags and CasADi's version, and load it with ``casadi.external``.
A later process, or another robot with the same spec, loads the library in milliseconds;
a changed model writes different C and so gets a library of its own. Without a compiler
(or with ``QUADMANIP_NO_COMPILE=1``) the function runs in CasADi's virtual machine instead:
the same numbers, a few times slower.

Generating the C costs time on every call, even when the library is cached, so an index
(``$QUADMANIP_CACHE/index/*.json``) stands in front of that key: it maps a cheap key —
the bytes of every ``.py`` file of this package (:func:`package_source_digest`), the
compiler's path, size and mtime (:func:`compiler_fingerprint`, no subprocess), the flags,
CasADi's version and what the caller's inputs are (here: the function's serialization) —
to the C-hash library it led to last time. An index hit whose library exists loads it
without writing any C; a miss generates the C, hashes it, compiles only if that library
is missing, and records the entry (atomically). An edit of the package's source, a new
compiler or CasADi thus never reuses an entry; an in-memory change the index cannot see
(a monkeypatched function in a test) needs :func:`clear_index`.

A compile takes seconds (the fast path's kernels: about ten), so the first one for each
robot is announced, once per process, on the ``quadmanip.kernels`` logger at INFO: quiet
in a library unless logging is configured, shown by the command line.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

import casadi as ca

CFLAGS = ("-O2", "-fPIC", "-shared")
#: A C file with a function of more than this many CasADi instructions is compiled at -O1
#: (:data:`LARGE_KERNEL_PRAGMA` on its first line): gcc -O2 takes over 15 minutes on the
#: 190k-instruction closed-loop Jacobian of the 11-DOF Hextilt hexarotor, -O1 under a
#: minute (benchmarks/large_kernels.py), and its right-hand side ran 2 % slower at -O1
#: than at -O2. The presets' kernels (at most 83k: the three-joint Jacobian) stay at -O2.
LARGE_KERNEL_INSTRUCTIONS = 100_000
#: GCC's per-file optimisation level (clang, which also defines __GNUC__, is left alone).
LARGE_KERNEL_PRAGMA = (
    '#if defined(__GNUC__) && !defined(__clang__)\n#pragma GCC optimize ("O1")\n#endif\n'
)

#: Where :func:`announce_compile` speaks (INFO).
logger = logging.getLogger("quadmanip.kernels")
_announced: set[tuple[str, str]] = set()


#: The package whose ``.py`` files key the index (tests point it at a changed copy).
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def cache_dir() -> Path:
    root = os.environ.get("QUADMANIP_CACHE") or Path.home() / ".cache" / "quadmanip"
    return Path(root)


def find_compiler() -> str | None:
    """The C compiler to build kernels with ($CC, gcc, cc, clang), or None: none found or
    ``QUADMANIP_NO_COMPILE`` set (then functions run in CasADi's virtual machine)."""
    if os.environ.get("QUADMANIP_NO_COMPILE"):
        return None
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    return None


#: The old name, still imported by quadmanip.sim.fast.build and .native (issue 11 renames
#: it there: import find_compiler instead, then delete this line).
_compiler = find_compiler


@lru_cache(maxsize=8)
def compiler_identity(cc: str) -> str:
    """The compiler as a cache key sees it: its resolved path and ``--version`` banner."""
    path = shutil.which(cc) or cc
    try:
        banner = subprocess.run(
            [path, "--version"], capture_output=True, text=True, timeout=30
        ).stdout
    except (OSError, subprocess.SubprocessError):
        banner = ""
    return f"{os.path.realpath(path)}\n{banner}"


def compiler_fingerprint(cc: str) -> str:
    """The compiler as the index sees it, without running it: resolved path, size, mtime."""
    path = os.path.realpath(shutil.which(cc) or cc)
    try:
        stat = os.stat(path)
    except OSError:
        return path
    return f"{path}|{stat.st_size}|{stat.st_mtime_ns}"


@lru_cache(maxsize=4)
def _source_digest(root: str) -> str:
    digest = hashlib.sha256()
    base = Path(root)
    files = sorted((p.relative_to(base).as_posix(), p) for p in base.rglob("*.py"))
    for name, path in files:
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def package_source_digest() -> str:
    """A hash of every ``.py`` file under :data:`PACKAGE_ROOT` (bytes, sorted by path).

    Computed once per process: the code a process runs is the code it imported.
    """
    return _source_digest(str(PACKAGE_ROOT))


def index_name(prefix: str, *parts: str) -> str:
    """An index entry's name: ``prefix`` and a hash of ``parts`` and the package source."""
    text = "\0".join([package_source_digest(), ca.CasadiMeta.version(), *parts])
    return f"{prefix}_{hashlib.sha256(text.encode()).hexdigest()[:20]}"


def _index_path(name: str) -> Path:
    return cache_dir() / "index" / f"{name}.json"


def read_index(name: str) -> dict | None:
    """The index entry ``name`` if it names a library that exists in the cache, else None."""
    try:
        data = json.loads(_index_path(name).read_text())
    except (OSError, ValueError):
        return None
    library = data.get("library") if isinstance(data, dict) else None
    if not isinstance(library, str) or Path(library).name != library:
        return None
    return data if (cache_dir() / library).exists() else None


def write_index(name: str, data: dict) -> None:
    """Record an index entry (atomically; a read-only cache just goes without)."""
    path = _index_path(name)
    staged = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        staged.write_text(json.dumps(data))
        os.replace(staged, path)
    except OSError:
        staged.unlink(missing_ok=True)


def clear_index() -> None:
    """Forget every index entry (the libraries stay): the next call generates C again."""
    shutil.rmtree(cache_dir() / "index", ignore_errors=True)


def announce_compile(robot: str | None, what: str = "") -> None:
    """Say, once per process for each robot and cache folder, that a compile begins.

    ``robot`` is the robot's name (``AerialManipulatorSpec.name``); without one the line
    names the compiled function ``what`` instead.
    """
    where = str(cache_dir())
    subject = f"robot {robot!r}" if robot else f"{what!r}"
    if (subject, where) in _announced:
        return
    _announced.add((subject, where))
    logger.info("compiling kernels for %s (once, cached in %s)", subject, where)


def instructions(fun: ca.Function) -> int:
    """How many instructions ``fun``'s algorithm has (0 where CasADi cannot say)."""
    try:
        return int(fun.n_instructions())
    except RuntimeError:  # not an SX/MX function (an external one, say)
        return 0


def generate_c(functions: list[ca.Function], name: str) -> str:
    """The C source CasADi's code generator writes for ``functions`` (no header), with
    :data:`LARGE_KERNEL_PRAGMA` first when one has over :data:`LARGE_KERNEL_INSTRUCTIONS`
    (so the cache key, a hash of the C, tells the two builds apart)."""
    with tempfile.TemporaryDirectory() as tmp:
        src_name = f"{name}.c"
        gen = ca.CodeGenerator(src_name, {"with_header": False})
        for fun in functions:
            gen.add(fun)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen.generate()
        finally:
            os.chdir(cwd)
        source = Path(tmp, src_name).read_text()
    if max((instructions(f) for f in functions), default=0) > LARGE_KERNEL_INSTRUCTIONS:
        source = LARGE_KERNEL_PRAGMA + source
    return source


def function_digest(source: str, cc: str) -> str:
    """The cache key of one function's library: its C, the compiler, flags, CasADi."""
    parts = [source, compiler_identity(cc), " ".join(CFLAGS), ca.CasadiMeta.version()]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def compile_function(fun: ca.Function, robot: str | None = None) -> ca.Function:
    """A native-code twin of ``fun`` (same name, inputs and outputs), or ``fun`` itself.

    ``robot`` names the robot in the line that announces a compile (cache misses only).
    """
    cc = find_compiler()
    if cc is None:
        return fun
    entry = _function_index_name(fun, cc)
    hit = read_index(entry) if entry else None
    if hit is not None:
        return ca.external(fun.name(), str(cache_dir() / hit["library"]))
    source = generate_c([fun], fun.name())
    target = cache_dir() / f"{fun.name()}_{function_digest(source, cc)}.so"
    if not target.exists():
        announce_compile(robot, fun.name())
        with tempfile.TemporaryDirectory() as tmp:
            src_path = Path(tmp, f"{fun.name()}.c")
            src_path.write_text(source)
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = Path(tmp, target.name)
            result = subprocess.run(
                [cc, *CFLAGS, str(src_path), "-o", str(partial), "-lm"],
                capture_output=True,
                text=True,
            )
            if result.returncode != 0:
                return fun
            # atomic publish: concurrent processes never load a half-written library
            staged = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(partial, staged)
            os.replace(staged, target)
    if entry:
        write_index(entry, {"library": target.name})
    return ca.external(fun.name(), str(target))


def _function_index_name(fun: ca.Function, cc: str) -> str | None:
    """The index key of one function: its serialization (exact, 4x cheaper than its C)."""
    try:
        serialized = fun.serialize()
    except RuntimeError:  # not serializable: always generate the C
        return None
    body = hashlib.sha256(serialized.encode()).hexdigest()
    return index_name(fun.name(), body, compiler_fingerprint(cc), " ".join(CFLAGS))
