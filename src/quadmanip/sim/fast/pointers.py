"""Data pointers of the kernels' inputs, with the constant ones remembered (issue 11).

``ndarray.ctypes.data`` builds a ctypes object per call (about 2 µs); a continuous run
calls its kernels tens of thousands of times with four or five inputs each, of which the
parameter vector and a held joint reference never change. :class:`PointerCache` keeps
the address of such arrays (holding the array, so its id cannot be reused), and
:func:`data_pointer` reads a fresh array's address through a ctypes buffer view, about a
third of the cost.
"""

from __future__ import annotations

import ctypes

import numpy as np

__all__ = ["PointerCache", "data_pointer"]


def data_pointer(a: np.ndarray) -> int:
    """The address of ``a``'s first element (a C-contiguous array)."""
    try:  # a writable, C-contiguous, non-empty buffer
        return ctypes.addressof(ctypes.c_char.from_buffer(a))  # type: ignore[arg-type]
    except (TypeError, ValueError, BufferError):
        return int(a.ctypes.data)


class PointerCache:
    """Addresses of arrays that are passed again and again unchanged (the parameters, a
    cached reference): looked up by identity, the array held so its id stays its own."""

    def __init__(self, limit: int = 16) -> None:
        self._known: dict[int, tuple[np.ndarray, int]] = {}
        self._limit = limit

    def __call__(self, a: np.ndarray) -> int:
        """The address of ``a``, remembered for the next call with the same array."""
        hit = self._known.get(id(a))
        if hit is not None and hit[0] is a:
            return hit[1]
        if len(self._known) >= self._limit:
            self._known.clear()
        ptr = data_pointer(a)
        self._known[id(a)] = (a, ptr)
        return ptr
