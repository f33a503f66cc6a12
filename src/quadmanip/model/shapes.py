"""Shape checks for the model's batched arrays: one state ``(k,)`` or agents ``(n, k)``.

Every public method of :class:`~quadmanip.model.robot.AerialManipulator` takes one state
or a batch with agents on the leading axis; its inputs are broadcast against each other
over the leading axes (one state against a batch of n gives n results). A wrong last
axis or leading shapes that cannot be broadcast raise
:class:`~quadmanip.errors.QuadmanipInputError` with one line naming the argument.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadmanip.errors import QuadmanipInputError


def check_last_axis(array: np.ndarray, size: int, name: str) -> None:
    """Raise unless ``array`` is ``(size,)`` or ``(..., size)``."""
    if array.ndim == 0 or array.shape[-1] != size:
        raise QuadmanipInputError(
            f"{name}: expected shape ({size},) for one robot or (n, {size}) for n agents, "
            f"got {array.shape}"
        )


def broadcast_leading(arrays: Sequence[np.ndarray], names: Sequence[str]) -> tuple[int, ...]:
    """The common leading shape of ``arrays`` (all but their last axis)."""
    leads = [a.shape[:-1] for a in arrays]
    try:
        return tuple(np.broadcast_shapes(*leads))
    except ValueError:
        shown = ", ".join(f"{name} {a.shape}" for name, a in zip(names, arrays, strict=True))
        raise QuadmanipInputError(
            f"{', '.join(names)}: batches of different sizes ({shown}); give one state, or "
            "the same number of agents n on the leading axis of each"
        ) from None


def batched(arrays: Sequence[np.ndarray], names: Sequence[str]) -> list[np.ndarray]:
    """``arrays`` broadcast to their common leading shape (each keeps its last axis)."""
    lead = broadcast_leading(arrays, names)
    return [np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays]
