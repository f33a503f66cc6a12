"""The columns of a team's state array, by name (issue 11, item 7: typed team state).

A team's state is one ``(n, width)`` array, a row per agent (the compiled kernels'
layout): ``[q (n_dof), q̇ (n_dof), z_φ (filter), m (memory)]`` with q = [p (3), φ θ ψ (3),
α (p)] of eq. (3). z_φ is the first-order φ_d filter's state (3 columns in continuous
runs with ``control.desired_rate = "filtered"``, errata 9; else none) and m the control
law's memory (continuous runs of a law that has one). :class:`StateLayout` names those
columns as slices, so ``x[:, layout.position]`` is a view (no copy) wherever the loops,
the monitor, the fault stages and the log read the state; the same slices index a log
``(T, n, width)`` as ``state[..., layout.q]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = ["EULER", "JOINTS", "POSE", "POSITION", "TILT", "StateLayout", "layout_of"]

#: p, the quadrotor's centre of mass (m), in q and in the state.
POSITION = slice(0, 3)
#: φ, θ, ψ (rad), in q and in the state.
EULER = slice(3, 6)
#: α, the arm's joints, in q (n, n_dof) alone (in a whole state: ``StateLayout.joints``).
JOINTS = slice(6, None)
#: p and φ, θ, ψ together (what a pose sensor measures).
POSE = slice(0, 6)
#: φ, θ: roll and pitch, the flip check's angles (Q is singular at |φ| = π/2, eq. 3).
TILT = slice(3, 5)


@dataclass(frozen=True)
class StateLayout:
    """The named columns of an ``(n, width)`` team state (``filter_size`` the φ_d filter's
    columns, ``memory_size`` the law's memory's).

    Slices: ``q``, ``qd``, ``position`` (p), ``velocity`` (ṗ), ``euler``, ``pose`` (p and
    φ θ ψ), ``tilt`` (φ, θ),
    ``joints`` (α), ``joint_rates`` (α̇), ``filter`` (z_φ), ``memory`` (m); ``width``
    the row's length. :meth:`split` gives the (q, q̇) views.
    """

    n_dof: int
    filter_size: int = 0
    memory_size: int = 0
    q: slice = field(init=False, repr=False, compare=False)
    qd: slice = field(init=False, repr=False, compare=False)
    position: slice = field(init=False, repr=False, compare=False)
    euler: slice = field(init=False, repr=False, compare=False)
    pose: slice = field(init=False, repr=False, compare=False)
    tilt: slice = field(init=False, repr=False, compare=False)
    velocity: slice = field(init=False, repr=False, compare=False)
    joints: slice = field(init=False, repr=False, compare=False)
    joint_rates: slice = field(init=False, repr=False, compare=False)
    filter: slice = field(init=False, repr=False, compare=False)
    memory: slice = field(init=False, repr=False, compare=False)
    width: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k, f, m = int(self.n_dof), int(self.filter_size), int(self.memory_size)
        if k < 6 or f < 0 or m < 0:
            raise ValueError(f"StateLayout: n_dof >= 6, sizes >= 0; got {k}, {f}, {m}")
        # the slices, computed once (the loops read them per evaluation)
        for name, value in (
            ("position", POSITION),
            ("euler", EULER),
            ("pose", POSE),
            ("tilt", TILT),
            ("q", slice(0, k)),
            ("qd", slice(k, 2 * k)),
            ("velocity", slice(k, k + 3)),
            ("joints", slice(6, k)),
            ("joint_rates", slice(k + 6, 2 * k)),
            ("filter", slice(2 * k, 2 * k + f)),
            ("memory", slice(2 * k + f, 2 * k + f + m)),
            ("width", 2 * k + f + m),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, x: np.ndarray) -> StateLayout:
        """The layout of a bare ``[q, q̇]`` state (n, 2 n_dof) (no filter, no memory)."""
        width = int(np.shape(x)[-1])
        if width % 2:
            raise ValueError(f"a [q, q̇] state has an even number of columns, got {width}")
        return layout_of(width // 2)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) of ``x`` (…, width): views, not copies."""
        return x[..., self.q], x[..., self.qd]


@lru_cache(maxsize=64)
def layout_of(n_dof: int, filter_size: int = 0, memory_size: int = 0) -> StateLayout:
    """The :class:`StateLayout` of these sizes, built once (for per-call use)."""
    return StateLayout(n_dof, filter_size, memory_size)
