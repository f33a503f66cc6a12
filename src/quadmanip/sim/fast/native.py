"""Native batch kernels: CasADi-generated C for one agent, looped over agents in C.

CasADi writes C for each per-agent function; we append, for every function ``f``, a
wrapper ``batch_f(n, in0, stride0, in1, stride1, …, out0, …)`` that runs ``f`` on agent
0 … n−1 (an input with stride 0 is shared by all agents, e.g. the gains), split over
threads with OpenMP for large batches (:mod:`.threads`). ``plant_step`` also gets
``batch_rk4(n, x, thrust, torque, h, substeps, x_out)``: several RK4 sub-steps per agent.

The library is compiled once with the system C compiler into the cache folder of
:mod:`quadmanip.model.compiled`, named by a hash of the C file itself (with the compiler,
its flags, CasADi's version and the CPU), and loaded with ctypes: one call per batch, no
Python loop over agents, no CasADi objects at run time. Whatever the kernels are built
from (the model, the laws, a constant anywhere) is in that C file, so a changed model can
never load a library built from an older one.

Building the CasADi functions and writing their C takes a few tenths of a second, so an
index entry (:func:`quadmanip.model.compiled.read_index`) keyed on the package's source,
the caller's inputs (the spec, the loop's options), the compiler's fingerprint, the flags,
CasADi's version and the CPU names the library that those inputs led to: a later process
loads it without building any CasADi expression (:class:`NativeLibrary`).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.model.compiled import (
    _compiler,
    announce_compile,
    cache_dir,
    compiler_fingerprint,
    compiler_identity,
    generate_c,
    index_name,
    read_index,
    write_index,
)
from quadmanip.sim.fast import threads
from quadmanip.sim.fast.loopkernel import LOOP_SYMBOL, team_loop_source

CFLAGS = ("-O2", "-fPIC", "-shared", "-fno-math-errno")
#: Tuned for the machine that compiles (FMA, AVX): the plant's RK4 step runs 1.7x faster
#: (docs/performance.md). The cache key holds the CPU's identity, so a cache folder
#: shared between different machines never loads a library built for another CPU.
#: QUADMANIP_PORTABLE=1 leaves it out.
NATIVE_FLAGS = ("-march=native",)


@lru_cache(maxsize=1)
def _cpu_identity() -> str:
    """What -march=native depends on: the CPU model and its feature flags."""
    import platform

    text = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    text += line
                    if line.startswith(("flags", "Features")):
                        break
    except OSError:
        pass
    return text


def compile_flags() -> list[str]:
    flags = list(CFLAGS)
    if not os.environ.get("QUADMANIP_PORTABLE"):
        flags += NATIVE_FLAGS
    return flags


def _cpu_tag() -> str:
    """The CPU as far as the flags depend on it (nothing with QUADMANIP_PORTABLE=1)."""
    return "" if os.environ.get("QUADMANIP_PORTABLE") else _cpu_identity()


#: quadmanip_team_loop's argument types (loopkernel.team_loop_source), one letter each
#: (p: a pointer, passed as an address; i: long long; d: double), in its C order: n, x, z,
#: mem | k0, k1, last | scale, ref, c_rest (each with its stride), c_pos | W_pos, W_rest as
#: CSR | par, rate_on, blend | avoid, R², r² | h, sub, bound, flip, r² of the collision
#: check | ctl_log, x_log, min_d2, reached, steps.
LOOP_ARGTYPES = [
    {"p": ctypes.c_void_p, "i": ctypes.c_longlong, "d": ctypes.c_double}[c]
    for c in "ipppiiipipipippppppppididddidddppppp"
]


class NativeUnavailable(RuntimeError):
    """No C compiler (or QUADMANIP_NO_COMPILE is set): the fast path cannot be built."""


def _wrapper(fun: ca.Function) -> str:
    """C: batch_NAME(n, in0, s0, in1, s1, …, out, out_stride).

    Input i of agent a is at in_i + a·s_i (s_i = 0: shared by all agents); the outputs of
    agent a are written one after the other from out + a·out_stride.
    """
    name = fun.name()
    n_in, n_out = fun.n_in(), fun.n_out()
    params = ["long long n"]
    for i in range(n_in):
        params += [f"const double* in{i}", f"long long s{i}"]
    params += ["double* out", "long long out_stride"]
    body = []
    for i in range(n_in):
        body.append(f"    arg[{i}] = in{i} + a * s{i};")
    offset = 0
    for o in range(n_out):
        body.append(f"    res[{o}] = out + a * out_stride + {offset};")
        offset += fun.nnz_out(o)
    return f"""
CASADI_SYMBOL_EXPORT int batch_{name}({", ".join(params)}) {{
  int status = 0;
  {threads.parallel_for("n")}
  for (long long a = 0; a < n; ++a) {{
    const casadi_real* arg[{max(fun.sz_arg(), 1)}] = {{0}};
    casadi_real* res[{max(fun.sz_res(), 1)}] = {{0}};
    casadi_int iw[{fun.sz_iw() + 1}];
    casadi_real w[{fun.sz_w() + 1}];
{chr(10).join(body)}
    status |= {name}(arg, res, iw, w, 0);
  }}
  return status;
}}
"""


def _rk4_wrapper(fun: ca.Function) -> str:
    """batch_rk4: ``substeps`` calls of the one-step function ``fun``(x, thrust, torque, h)."""
    name = fun.name()
    nx = fun.nnz_in(0)
    return f"""
CASADI_SYMBOL_EXPORT int batch_rk4(long long n, const double* x, const double* thrust,
    const double* torque, double h, long long substeps, double* x_out) {{
  int status = 0;
  {threads.parallel_for("n * substeps")}
  for (long long a = 0; a < n; ++a) {{
    const casadi_real* arg[{max(fun.sz_arg(), 4)}] = {{0}};
    casadi_real* res[{max(fun.sz_res(), 1)}] = {{0}};
    casadi_int iw[{fun.sz_iw() + 1}];
    casadi_real w[{fun.sz_w() + 1}];
    casadi_real buf[2][{nx}];
    const double* src = x + a * {nx};
    double* dst = x_out + a * {nx};
    for (long long i = 0; i < {nx}; ++i) buf[0][i] = src[i];
    arg[1] = thrust + a * {fun.nnz_in(1)};
    arg[2] = torque + a * {fun.nnz_in(2)};
    arg[3] = &h;
    int cur = 0;
    for (long long k = 0; k < substeps; ++k) {{
      arg[0] = buf[cur];
      res[0] = buf[1 - cur];
      status |= {name}(arg, res, iw, w, 0);
      cur = 1 - cur;
    }}
    for (long long i = 0; i < {nx}; ++i) dst[i] = buf[cur][i];
  }}
  return status;
}}
"""


def library_source(functions: Sequence[ca.Function], rk4: ca.Function | None, tag: str) -> str:
    """The whole C file of a library: CasADi's code for ``functions`` and our batch loops."""
    source = generate_c(list(functions), tag)
    # The generated file ends its extern "C" block; our wrappers go after it.
    source += threads.parallel_source()
    source += "\n".join(_wrapper(f) for f in functions)
    if rk4 is not None:
        source += _rk4_wrapper(rk4)
    # a sampled library's small-team loop, when its pieces are there (loopkernel.py)
    source += team_loop_source({f.name(): f for f in functions})
    return source


def library_flags(cc: str) -> list[str]:
    openmp = threads.openmp_requested() and threads.openmp_available(cc)
    return [*compile_flags(), *(["-fopenmp"] if openmp else [])]


def library_digest(source: str, cc: str) -> str:
    """The cache key: the C file, the compiler, its flags, CasADi's version and the CPU."""
    parts = [
        source,
        compiler_identity(cc),
        " ".join(library_flags(cc)),
        ca.CasadiMeta.version(),
        _cpu_tag(),
    ]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def library_index_name(tag: str, key: str, cc: str) -> str:
    """The index entry of a library: the package source, ``key``, compiler, flags, CPU.

    No subprocess: the compiler by its fingerprint, OpenMP by whether it was asked for.
    """
    openmp = "openmp" if threads.openmp_requested() else ""
    flags = " ".join([*compile_flags(), openmp])
    return index_name(tag, key, compiler_fingerprint(cc), flags, _cpu_tag())


def _compile(source: str, cc: str, target: Path) -> None:
    tag = target.stem
    with tempfile.TemporaryDirectory() as tmp:
        flags = library_flags(cc)
        target.parent.mkdir(parents=True, exist_ok=True)
        src_path = Path(tmp, f"{tag}.c")
        src_path.write_text(source)
        partial = Path(tmp, target.name)
        result = subprocess.run(
            [cc, *flags, str(src_path), "-o", str(partial), "-lm"],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0 and any(f in flags for f in NATIVE_FLAGS):
            portable = [f for f in flags if f not in NATIVE_FLAGS]
            result = subprocess.run(
                [cc, *portable, str(src_path), "-o", str(partial), "-lm"],
                capture_output=True,
                text=True,
            )
        if result.returncode != 0:
            raise NativeUnavailable(
                f"fast path: compiling {tag} failed: {result.stderr.strip()[:500]}"
            )
        staged = target.with_suffix(f".{os.getpid()}.tmp")
        shutil.copyfile(partial, staged)
        os.replace(staged, target)


@dataclass(frozen=True)
class FunctionInfo:
    """What the Python side needs to know about one compiled per-agent function."""

    name: str
    nnz_in: tuple[int, ...]
    nnz_out: tuple[int, ...]
    shape_out: tuple[tuple[int, int], ...]
    # Structural nonzeros of each output, in CasADi's column-major order: (rows, cols).
    pattern_out: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]

    @classmethod
    def of(cls, fun: ca.Function) -> FunctionInfo:
        patterns = []
        for o in range(fun.n_out()):
            sparsity = fun.sparsity_out(o)
            rows, cols = sparsity.get_triplet()
            patterns.append((tuple(int(r) for r in rows), tuple(int(c) for c in cols)))
        return cls(
            fun.name(),
            tuple(fun.nnz_in(i) for i in range(fun.n_in())),
            tuple(fun.nnz_out(o) for o in range(fun.n_out())),
            tuple(tuple(fun.size_out(o)) for o in range(fun.n_out())),  # type: ignore[misc]
            tuple(patterns),
        )

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "nnz_in": self.nnz_in,
            "nnz_out": self.nnz_out,
            "shape_out": self.shape_out,
            "pattern_out": self.pattern_out,
        }

    @classmethod
    def from_json(cls, data: dict) -> FunctionInfo:
        return cls(
            data["name"],
            tuple(data["nnz_in"]),
            tuple(data["nnz_out"]),
            tuple(tuple(s) for s in data["shape_out"]),  # type: ignore[misc]
            tuple((tuple(r), tuple(c)) for r, c in data["pattern_out"]),
        )


class BatchFunction:
    """``f(n, *inputs) -> outputs``: one per-agent CasADi function run over n agents in C.

    Inputs are C-contiguous float64 arrays, either ``(n, nnz_in)`` (per agent) or
    ``(nnz_in,)`` (shared by all agents). The outputs come back as column blocks of one
    ``(n, Σ nnz_out)`` array: output o of agent a is ``block[a, offsets[o]:offsets[o+1]]``,
    the output's structural nonzeros in CasADi's column-major order
    (``info.pattern_out[o]`` gives their (rows, cols)).
    """

    def __init__(self, lib: ctypes.CDLL, info: FunctionInfo, switch: threads.Switch) -> None:
        self.info, self._switch, self._chooser = info, switch, threads.Chooser()
        self.name = info.name
        self.nnz_in, self.nnz_out = info.nnz_in, info.nnz_out
        self.offsets = np.concatenate([[0], np.cumsum(self.nnz_out)]).astype(int)
        self.width_out = int(self.offsets[-1])
        c = getattr(lib, f"batch_{self.name}")
        c.restype = ctypes.c_int
        c.argtypes = (
            [ctypes.c_longlong]
            + [ctypes.c_void_p, ctypes.c_longlong] * len(self.nnz_in)
            + [ctypes.c_void_p, ctypes.c_longlong]
        )
        self._c = c

    def check(self, n: int, *inputs: np.ndarray) -> None:
        """Raise if an input has the wrong size, dtype or layout (once, before the loop)."""
        for i, a in enumerate(inputs):
            size = self.nnz_in[i]
            ok = (
                a.dtype == np.float64
                and a.flags.c_contiguous
                and (a.shape == (size,) or a.shape == (n, size))
            )
            if not ok:
                raise ValueError(
                    f"{self.name}: input {i} must be C-contiguous float64 of shape ({size},) "
                    f"or ({n}, {size}), got {a.dtype} {a.shape}"
                )

    def __call__(self, n: int, *inputs: np.ndarray) -> list[np.ndarray]:
        """Checked call; the outputs as separate (n, nnz) views of one block."""
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in inputs]
        self.check(n, *arrays)
        block = self.call_block(n, arrays, [a.ctypes.data for a in arrays])
        return [block[:, self.offsets[o] : self.offsets[o + 1]] for o in range(len(self.nnz_out))]

    def call_block(
        self, n: int, arrays: Sequence[np.ndarray], pointers: Sequence[int]
    ) -> np.ndarray:
        """Unchecked call with the inputs' data pointers given (kept alive by ``arrays``)."""
        args: list[object] = [n]
        for a, ptr in zip(arrays, pointers, strict=True):
            args += [ptr, 0 if a.ndim == 1 else a.shape[1]]
        block = np.empty((n, self.width_out))
        args += [block.ctypes.data, self.width_out]
        status = self._switch.run(self._chooser, n, lambda: self._c(*args))
        if status:
            raise RuntimeError(f"{self.name}: the compiled function failed ({status})")
        return block


class NativeLibrary:
    """The compiled kernels of one robot, loaded from the cache (built on first use).

    ``build`` returns the per-agent CasADi functions (and the one-step plant function for
    ``batch_rk4``, or None). The library is named by a hash of their C
    (:func:`library_digest`), so it is compiled only when the code itself is new.
    ``key`` names what ``build`` depends on besides the package's source (the spec's
    repr, the loop's options): with it, an index entry (:func:`library_index_name`)
    records which library these inputs led to, and a later process whose entry names an
    existing library loads it without calling ``build`` or writing C (``indexed``
    true). Without ``key`` the C is always generated. ``robot`` names the robot in the one
    line that says a compile is under way (:func:`quadmanip.model.compiled.announce_compile`).
    """

    def __init__(
        self,
        build: Callable[[], tuple[list[ca.Function], ca.Function | None]],
        tag: str = "cl",
        robot: str | None = None,
        key: str | None = None,
    ) -> None:
        cc = _compiler()
        if cc is None:
            raise NativeUnavailable(
                "fast path: no C compiler found (or QUADMANIP_NO_COMPILE is set)"
            )
        entry = None if key is None else library_index_name(tag, key, cc)
        loaded = self._from_index(entry)
        self.indexed = loaded is not None  # True: found by the index, no C written
        self.compiled = False  # True: this process compiled the library (a cache miss)
        if loaded is None:
            functions, rk4 = build()
            source = library_source(functions, rk4, tag)
            target = cache_dir() / f"{tag}_{library_digest(source, cc)}.so"
            self.compiled = not target.exists()
            if self.compiled:
                announce_compile(robot, tag)
                _compile(source, cc, target)
            infos, has_rk4 = [FunctionInfo.of(f) for f in functions], rk4 is not None
            if entry is not None:
                write_index(
                    entry,
                    {
                        "library": target.name,
                        "functions": [i.to_json() for i in infos],
                        "rk4": has_rk4,
                    },
                )
        else:
            target, infos, has_rk4 = loaded
        self.path = target
        with threads.passive_waits():  # idle OpenMP threads sleep (threads.py)
            self._lib = ctypes.CDLL(str(target))
        configure = getattr(self._lib, threads.PARALLEL_SYMBOL)
        configure.restype, configure.argtypes = ctypes.c_int, [ctypes.c_int, ctypes.c_longlong]
        use = getattr(self._lib, threads.USE_SYMBOL)
        use.restype, use.argtypes = ctypes.c_int, [ctypes.c_int]
        self._switch = threads.switch_for(str(target), configure, use)
        self._rk4_chooser = threads.Chooser()
        self.functions = {i.name: BatchFunction(self._lib, i, self._switch) for i in infos}
        self.openmp = False  #: built with OpenMP: large batch calls split over threads
        self.threads = 1  #: the threads a large batch call gets (1: serial)
        threads.track(self)  # the process's thread count (threads.set_threads)
        self._rk4 = None
        if has_rk4:
            c = self._lib.batch_rk4
            c.restype = ctypes.c_int
            c.argtypes = [
                ctypes.c_longlong,
                ctypes.c_void_p,
                ctypes.c_void_p,
                ctypes.c_void_p,
                ctypes.c_double,
                ctypes.c_longlong,
                ctypes.c_void_p,
            ]
            self._rk4 = c
        #: the small-team sampled loop (loopkernel.LOOP_SYMBOL), None if not in the library
        self.team_loop: Any = None
        try:
            loop = getattr(self._lib, LOOP_SYMBOL)
        except AttributeError:
            loop = None
        if loop is not None:
            loop.restype = ctypes.c_int
            loop.argtypes = LOOP_ARGTYPES
            self.team_loop = loop

    @staticmethod
    def _from_index(entry: str | None) -> tuple[Path, list[FunctionInfo], bool] | None:
        data = None if entry is None else read_index(entry)
        if data is None:
            return None
        try:
            infos = [FunctionInfo.from_json(d) for d in data["functions"]]
            return cache_dir() / data["library"], infos, bool(data["rk4"])
        except (KeyError, TypeError, ValueError):  # a damaged entry: rebuild it
            return None

    def __getitem__(self, name: str) -> BatchFunction:
        return self.functions[name]

    def set_threads(
        self, count: int, min_work: int = threads.PARALLEL_MIN_WORK, adaptive: bool = True
    ) -> int:
        """Split batch calls of ``min_work`` agent evaluations or more over ``count``
        threads (1: serial; ``adaptive``: where timing says it pays, threads.Chooser);
        returns the threads such a call gets (1 where built without OpenMP). For every
        library of the process: :func:`quadmanip.sim.fast.threads.set_threads`."""
        self.threads = self._switch.set(count, min_work, adaptive)
        self.openmp = self._switch.openmp
        return self.threads

    def rk4(
        self,
        x: np.ndarray,
        thrust: np.ndarray,
        torque: np.ndarray,
        h: float,
        substeps: int,
    ) -> np.ndarray:
        """``substeps`` RK4 steps of length h of every agent's plant; x is (n, 2k)."""
        if self._rk4 is None:
            raise RuntimeError("this library has no plant step")
        x = np.ascontiguousarray(x, dtype=np.float64)
        thrust = np.ascontiguousarray(thrust, dtype=np.float64)
        torque = np.ascontiguousarray(torque, dtype=np.float64)
        out, n, sub = np.empty_like(x), x.shape[0], int(substeps)
        pointers = (x.ctypes.data, thrust.ctypes.data, torque.ctypes.data)
        call = self._rk4
        status = self._switch.run(
            self._rk4_chooser, n * sub, lambda: call(n, *pointers, float(h), sub, out.ctypes.data)
        )
        if status:
            raise RuntimeError(f"plant step: the compiled function failed ({status})")
        return out
