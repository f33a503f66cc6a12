"""numpy's Philox4x64-10 draws at chosen indices only (the message losses of a slot).

The reference path draws a slot's losses as one (n, n) matrix,
``counter_generator(seed, STREAM_DROP, slot).random((n, n))``; the fast path needs them
only at its links. Word k of a fresh numpy Philox generator is word k % 4 of the block
cipher (Random123's Philox4x64, 10 rounds) of the counter (k // 4 + 1, 0, 0, 0) under the
generator's key, and ``random()`` maps a word w to (w >> 11) · 2⁻⁵³; so entry (i, j) is
the cipher at counter (i n + j) // 4 + 1. :func:`uniform_at` evaluates that, in C (a
tiny library compiled once into the cache, like the kernels) or, without a compiler, in
vectorised numpy (the same numbers, some 20× slower).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

_M0, _M1 = 0xD2E7470EE14C6C93, 0xCA5A826395121157
_W0, _W1 = 0x9E3779B97F4A7C15, 0xBB67AE8584CAA73B

_SOURCE = f"""
#include <stdint.h>
void philox_uniform(uint64_t k0, uint64_t k1, long long count, const int64_t* flat,
                    double* out) {{
  for (long long e = 0; e < count; ++e) {{
    uint64_t k = (uint64_t)flat[e];
    uint64_t c0 = k / 4 + 1, c1 = 0, c2 = 0, c3 = 0, key0 = k0, key1 = k1;
    for (int r = 0; r < 10; ++r) {{
      if (r) {{ key0 += {_W0:#x}ULL; key1 += {_W1:#x}ULL; }}
      __uint128_t p0 = (__uint128_t){_M0:#x}ULL * c0;
      __uint128_t p1 = (__uint128_t){_M1:#x}ULL * c2;
      uint64_t hi0 = (uint64_t)(p0 >> 64), lo0 = (uint64_t)p0;
      uint64_t hi1 = (uint64_t)(p1 >> 64), lo1 = (uint64_t)p1;
      c0 = hi1 ^ c1 ^ key0; c1 = lo1; c2 = hi0 ^ c3 ^ key1; c3 = lo0;
    }}
    uint64_t word = (k % 4 == 0) ? c0 : (k % 4 == 1) ? c1 : (k % 4 == 2) ? c2 : c3;
    out[e] = (double)(word >> 11) * (1.0 / 9007199254740992.0);
  }}
}}
"""


@lru_cache(maxsize=1)
def _native() -> Any:
    """The C function, compiled into the cache on first use; None without a compiler."""
    from quadmanip.model.compiled import _compiler, cache_dir, compiler_identity

    cc = _compiler()
    if cc is None:
        return None
    digest = hashlib.sha256((_SOURCE + compiler_identity(cc)).encode()).hexdigest()[:20]
    target = cache_dir() / f"philox_{digest}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp, "philox.c")
            src.write_text(_SOURCE)
            built = Path(tmp, "philox.so")
            result = subprocess.run(
                [cc, "-O2", "-fPIC", "-shared", str(src), "-o", str(built)],
                capture_output=True,
                text=True,
            )
            if result.returncode != 0:
                return None
            staged = target.with_suffix(f".{os.getpid()}.tmp")
            staged.write_bytes(built.read_bytes())
            os.replace(staged, target)
    fun = ctypes.CDLL(str(target)).philox_uniform
    fun.restype = None
    fun.argtypes = [
        ctypes.c_uint64,
        ctypes.c_uint64,
        ctypes.c_longlong,
        ctypes.c_void_p,
        ctypes.c_void_p,
    ]
    return fun


def _key(words: list[int]) -> tuple[int, int]:
    state = np.random.Philox(np.random.SeedSequence(words)).state["state"]
    k0, k1 = (int(v) for v in state["key"])
    return k0, k1


def uniform_numpy(k0: int, k1: int, flat: np.ndarray) -> np.ndarray:
    """The draws at ``flat`` in vectorised numpy (64×64 → 128-bit products by halves)."""
    low, s32 = np.uint64(0xFFFFFFFF), np.uint64(32)

    def mulhilo(a: int, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a64 = np.uint64(a)
        al, ah = a64 & low, a64 >> s32
        bl, bh = b & low, b >> s32
        ll, lh, hl, hh = al * bl, al * bh, ah * bl, ah * bh
        mid = (ll >> s32) + (lh & low) + (hl & low)
        return hh + (lh >> s32) + (hl >> s32) + (mid >> s32), a64 * b

    idx = np.asarray(flat, dtype=np.uint64)
    zero = np.zeros_like(idx)
    c0, c1, c2, c3 = idx // np.uint64(4) + np.uint64(1), zero, zero, zero
    key0, key1 = np.uint64(k0), np.uint64(k1)
    with np.errstate(over="ignore"):
        for r in range(10):
            if r:
                key0, key1 = key0 + np.uint64(_W0), key1 + np.uint64(_W1)
            hi0, lo0 = mulhilo(_M0, c0)
            hi1, lo1 = mulhilo(_M1, c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ key0, lo1, hi0 ^ c3 ^ key1, lo0
    word = np.choose((idx % np.uint64(4)).astype(np.intp), (c0, c1, c2, c3))
    return (word >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def uniform_at(words: list[int], flat: np.ndarray) -> np.ndarray:
    """``np.random.Generator(np.random.Philox(np.random.SeedSequence(words))).random(N)
    .ravel()[flat]`` for any N > max(flat), computed only at ``flat``."""
    k0, k1 = _key(words)
    idx = np.ascontiguousarray(flat, dtype=np.int64)
    fun = _native()
    if fun is None:
        return uniform_numpy(k0, k1, idx)
    out = np.empty(idx.size)
    fun(k0, k1, idx.size, idx.ctypes.data, out.ctypes.data)
    return out
