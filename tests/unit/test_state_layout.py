"""The team state's named columns (quadmanip.sim.layout) and the kernels' input pointers."""

from __future__ import annotations

import numpy as np
import pytest

from quadmanip.sim.fast.pointers import PointerCache, data_pointer
from quadmanip.sim.interface import TeamState
from quadmanip.sim.layout import EULER, JOINTS, POSE, POSITION, TILT, StateLayout, layout_of


def _state(layout: StateLayout, n: int = 3) -> np.ndarray:
    return np.arange(n * layout.width, dtype=float).reshape(n, layout.width)


@pytest.mark.parametrize(("k", "f", "m"), [(6, 0, 0), (8, 3, 0), (9, 3, 2), (8, 0, 4)])
def test_columns_partition_the_row(k: int, f: int, m: int) -> None:
    lay = StateLayout(k, f, m)
    assert lay.width == 2 * k + f + m
    cols = np.arange(lay.width)
    parts = [cols[lay.q], cols[lay.qd], cols[lay.filter], cols[lay.memory]]
    assert np.array_equal(np.concatenate(parts), cols)  # in order, no gap, no overlap
    assert list(cols[lay.position]) == [0, 1, 2]
    assert list(cols[lay.euler]) == [3, 4, 5] and list(cols[lay.tilt]) == [3, 4]
    assert list(cols[lay.velocity]) == [k, k + 1, k + 2]
    assert list(cols[lay.joints]) == list(range(6, k))
    assert list(cols[lay.joint_rates]) == list(range(k + 6, 2 * k))
    q = cols[lay.q]
    assert list(q[JOINTS]) == list(cols[lay.joints])  # the q-only slices agree
    assert list(q[POSE]) == list(cols[POSITION]) + list(cols[EULER])
    assert list(q[TILT]) == [3, 4]


def test_views_not_copies() -> None:
    lay = StateLayout(8, 3, 1)
    x = _state(lay)
    q, qd = lay.split(x)
    assert np.shares_memory(q, x) and np.shares_memory(qd, x)
    x[:, lay.memory] = -1.0
    assert np.all(x[:, -1] == -1.0)
    log = np.stack([x, x + 1.0])  # (T, n, width): the same slices on the last axis
    lq, lqd = lay.split(log)
    assert lq.shape == (2, 3, 8) and np.array_equal(lqd[1], qd + 1.0)


def test_layout_checks_and_cache() -> None:
    with pytest.raises(ValueError, match="n_dof >= 6"):
        StateLayout(5)
    with pytest.raises(ValueError, match="even number"):
        StateLayout.of(np.zeros((2, 15)))
    assert StateLayout.of(np.zeros((2, 16))) == StateLayout(8)
    assert layout_of(8, 3) is layout_of(8, 3)
    assert hash(StateLayout(8, 3)) == hash(layout_of(8, 3))


def test_team_state_round_trip() -> None:
    rng = np.random.default_rng(0)
    q, qd = rng.normal(size=(4, 8)), rng.normal(size=(4, 8))
    x = TeamState(q, qd).as_array()
    assert x.shape == (4, 16) and x.flags.c_contiguous
    assert np.array_equal(x, np.concatenate([q, qd], axis=1))
    back = TeamState.from_array(x)
    assert np.array_equal(back.q, q) and np.array_equal(back.qd, qd)
    assert not np.shares_memory(back.q, x)  # from_array copies


def test_data_pointers() -> None:
    a = np.zeros((4, 3))
    assert data_pointer(a) == a.ctypes.data
    view = a[:, 1:]  # not contiguous: the ctypes fallback
    assert data_pointer(view) == view.ctypes.data
    frozen = a.copy()
    frozen.setflags(write=False)
    assert data_pointer(frozen) == frozen.ctypes.data
    cache = PointerCache(limit=2)
    assert cache(frozen) == frozen.ctypes.data
    assert cache(frozen) == frozen.ctypes.data  # remembered
    others = [np.ones(3) for _ in range(3)]
    assert [cache(o) for o in others] == [o.ctypes.data for o in others]  # past the limit
