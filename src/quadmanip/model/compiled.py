"""Compile CasADi functions to native code once and keep the library on disk.

CasADi's code generator writes C for a function; we build it with the system C compiler
into ``$QUADMANIP_CACHE`` (default ``~/.cache/quadmanip``), named by a hash of the source,
and load it with ``casadi.external``. A later process, or another robot with the same
spec, loads the library in milliseconds. Without a compiler (or with
``QUADMANIP_NO_COMPILE=1``) the function runs in CasADi's virtual machine instead: the
same numbers, a few times slower.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

CFLAGS = ("-O2", "-fPIC", "-shared")


def cache_dir() -> Path:
    root = os.environ.get("QUADMANIP_CACHE") or Path.home() / ".cache" / "quadmanip"
    return Path(root)


def _compiler() -> str | None:
    if os.environ.get("QUADMANIP_NO_COMPILE"):
        return None
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def generate_c(functions: list[ca.Function], name: str) -> str:
    """The C source CasADi's code generator writes for ``functions`` (no header)."""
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
        return Path(tmp, src_name).read_text()


def compile_function(fun: ca.Function) -> ca.Function:
    """A native-code twin of ``fun`` (same name, inputs and outputs), or ``fun`` itself."""
    cc = _compiler()
    if cc is None:
        return fun
    with tempfile.TemporaryDirectory() as tmp:
        src_name = f"{fun.name()}.c"
        Path(tmp, src_name).write_text(generate_c([fun], fun.name()))
        source = Path(tmp, src_name).read_bytes()
        digest = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:20]
        target = cache_dir() / f"{fun.name()}_{digest}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = Path(tmp, target.name)
            result = subprocess.run(
                [cc, *CFLAGS, str(Path(tmp, src_name)), "-o", str(partial), "-lm"],
                capture_output=True,
                text=True,
            )
            if result.returncode != 0:
                return fun
            # atomic publish: concurrent processes never load a half-written library
            staged = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(partial, staged)
            os.replace(staged, target)
    return ca.external(fun.name(), str(target))
