"""The kernels in CasADi's virtual machine: the compiled path's functions, no C compiler.

:class:`VMLibrary` takes the same per-agent CasADi functions as
:class:`~quadmanip.sim.fast.native.NativeLibrary` (the same ``build``) and evaluates them
in CasADi's virtual machine, batched over the agents with ``Function.map``: the same
interface (``lib[name]`` a batch function with ``__call__``/``call_block``, ``rk4``), the
same numbers up to the evaluation order of floating-point sums, several times slower.
``solver.backend = "casadi-vm"`` picks it, and "auto" where no C compiler is found (or
``QUADMANIP_NO_COMPILE`` is set): :func:`load_library` decides.
"""

from __future__ import annotations

import contextvars
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import casadi as ca
import numpy as np

from quadmanip.model.compiled import find_compiler
from quadmanip.sim.fast.native import FunctionInfo, NativeLibrary

__all__ = ["VMBatchFunction", "VMLibrary", "load_library", "use_vm", "vm_selected"]

_FORCE_VM: contextvars.ContextVar[bool] = contextvars.ContextVar("quadmanip_vm", default=False)


@contextmanager
def use_vm(on: bool = True) -> Iterator[None]:
    """Within the block, kernels built by :func:`vm_selected` callers run in the VM."""
    token = _FORCE_VM.set(on)
    try:
        yield
    finally:
        _FORCE_VM.reset(token)


def vm_selected() -> bool:
    """True: the kernels run in CasADi's VM (asked for, or no C compiler)."""
    return _FORCE_VM.get() or find_compiler() is None


def _flat(fun: ca.Function) -> ca.Function:
    """``fun`` on and to flat nonzero vectors: inputs (nnz_in_i,), one output (Σ nnz_out)."""
    ins = [ca.MX.sym(f"i{i}", fun.nnz_in(i)) for i in range(fun.n_in())]
    args = [ca.MX(fun.sparsity_in(i), ins[i]) for i in range(fun.n_in())]
    outs = fun.call(args)
    flat = ca.vertcat(*[o.nz[:] for o in outs]) if outs else ca.MX(0, 1)
    return ca.Function(f"flat_{fun.name()}", ins, [flat])


class VMBatchFunction:
    """:class:`~quadmanip.sim.fast.native.BatchFunction`'s interface in CasADi's VM."""

    def __init__(self, fun: ca.Function) -> None:
        self.info = FunctionInfo.of(fun)
        self.name = self.info.name
        self.nnz_in, self.nnz_out = self.info.nnz_in, self.info.nnz_out
        self.offsets = np.concatenate([[0], np.cumsum(self.nnz_out)]).astype(int)
        self.width_out = int(self.offsets[-1])
        self._flat = _flat(fun)
        self._maps: dict[int, ca.Function] = {}

    def check(self, n: int, *inputs: np.ndarray) -> None:
        for i, a in enumerate(inputs):
            size = self.nnz_in[i]
            if not (a.shape == (size,) or a.shape == (n, size)):
                raise ValueError(
                    f"{self.name}: input {i} must be of shape ({size},) or "
                    f"({n}, {size}), got {a.shape}"
                )

    def _mapped(self, n: int) -> ca.Function:
        if n not in self._maps:
            self._maps[n] = self._flat.map(n, "serial")
        return self._maps[n]

    def __call__(self, n: int, *inputs: np.ndarray) -> list[np.ndarray]:
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in inputs]
        self.check(n, *arrays)
        block = self.call_block(n, arrays, [])
        return [block[:, self.offsets[o] : self.offsets[o + 1]] for o in range(len(self.nnz_out))]

    def call_block(
        self, n: int, arrays: Sequence[np.ndarray], pointers: Sequence[int] = ()
    ) -> np.ndarray:
        """All agents' outputs as one (n, Σ nnz_out) block (``pointers`` unused)."""
        if n == 0:
            return np.empty((0, self.width_out))
        args = [ca.DM(a) if a.ndim == 1 else ca.DM(a.T) for a in arrays]
        out = self._mapped(n).call(args)[0]
        return np.array(out, dtype=np.float64).reshape(self.width_out, n).T.copy()


class VMLibrary:
    """:class:`~quadmanip.sim.fast.native.NativeLibrary`'s interface, no C: ``build``'s
    functions in CasADi's VM (no cache, nothing written)."""

    path = None
    indexed = False
    compiled = False
    #: no small-team C loop in the VM: run_sampled_fast runs its Python loop there
    team_loop = None

    def __init__(
        self,
        build: Callable[[], tuple[list[ca.Function], ca.Function | None]],
        tag: str = "cl",
        robot: str | None = None,
        key: str | None = None,
    ) -> None:
        functions, rk4 = build()
        self.functions = {f.name(): VMBatchFunction(f) for f in functions}
        self._rk4 = None if rk4 is None else VMBatchFunction(rk4)

    def __getitem__(self, name: str) -> VMBatchFunction:
        return self.functions[name]

    def rk4(
        self, x: np.ndarray, thrust: np.ndarray, torque: np.ndarray, h: float, substeps: int
    ) -> np.ndarray:
        """``substeps`` RK4 steps of length h of every agent's plant; x is (n, 2k)."""
        if self._rk4 is None:
            raise RuntimeError("this library has no plant step")
        x = np.ascontiguousarray(x, dtype=np.float64)
        n = x.shape[0]
        thrust = np.ascontiguousarray(thrust, dtype=np.float64).reshape(n, -1)
        torque = np.ascontiguousarray(torque, dtype=np.float64).reshape(n, -1)
        step = np.array([float(h)])
        for _ in range(int(substeps)):
            x = self._rk4.call_block(n, [x, thrust, torque, step])
        return x


def load_library(
    build: Callable[[], tuple[list[ca.Function], ca.Function | None]],
    tag: str = "cl",
    robot: str | None = None,
    key: str | None = None,
    vm: bool = False,
) -> Any:
    """The kernels of ``build``: compiled C (:class:`NativeLibrary`), or in CasADi's VM
    (:class:`VMLibrary`) when ``vm`` or no C compiler is found."""
    if vm or find_compiler() is None:
        return VMLibrary(build, tag=tag, robot=robot, key=key)
    return NativeLibrary(build, tag=tag, robot=robot, key=key)
