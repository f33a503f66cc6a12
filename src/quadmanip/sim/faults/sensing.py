"""Sensing faults: seeded smooth Gaussian noise on what the controllers see, and a range.

The noise is added to the position, attitude and velocity an agent's controller uses (its
own estimate, which is also what it transmits); the range limits the avoidance term to
agents within that distance, fading in over the range's outer 10 %.

**The protocol** (kind "sensing", :class:`Sensing`): ``estimate(t, x, n_dof)`` -> x̂, the
agents' own estimates of their states [q, q̇, …] (n, width), which feed their
controllers, their messages and the safety filter; ``detection(d)`` -> (f, df/dd), the
factor by which the safety filter senses an agent at distance d, or None (every agent
within the filter's radius, fully). Registered: "ideal" (the truth, no range), "noise"
(:class:`SensingNoise`, ``faults.sensing.*_noise``) and "range" (:class:`RangeSensing`,
``faults.sensing.range``); the fault stages build them from ``[faults.sensing]``. Not a
scenario choice yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from quadmanip.control.references import smoothstep
from quadmanip.registry import register
from quadmanip.sim.faults.common import LRU, RANGE_FADE, STREAM_NOISE, counter_generator
from quadmanip.sim.layout import POSE, POSITION, layout_of

#: The columns of a noise sample z (n, 9): [p (3), φ θ ψ (3), ṗ (3)].
NOISE_POSE, NOISE_POSITION, NOISE_VELOCITY = slice(0, 6), slice(0, 3), slice(6, 9)


@runtime_checkable
class Sensing(Protocol):
    """A sensing model (registered with ``@register("sensing", NAME)``)."""

    def estimate(self, t: float, x: np.ndarray, n_dof: int) -> np.ndarray: ...

    def detection(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None: ...


@register("sensing", "ideal")
class IdealSensing:
    """Every agent knows its own state exactly and senses every agent within the radius."""

    def estimate(self, t: float, x: np.ndarray, n_dof: int) -> np.ndarray:
        return x

    def detection(self, d: np.ndarray) -> None:
        return None


@register("sensing", "noise")
class SensingNoise:
    """Gaussian noise on [p, φ, ṗ] (n, 9), a smooth (C²) pure function of time.

    Independent N(0, 1) knots z_k, ``rate`` per second, from a counter-based generator of
    (seed, k); between them a cubic B-spline Σ b_i z_i normalised by √(Σ b_i²), so the
    noise is exactly N(0, σ²) at every instant, correlated over about 1/rate, and smooth
    enough for a stiff ODE solver (kinks would make it restart at every knot).
    """

    def __init__(
        self, seed: int, n: int, sigma_p: float, sigma_a: float, sigma_v: float, rate: float
    ) -> None:
        self.seed, self.n, self.rate = seed, n, rate
        self.scale = np.repeat(np.array([sigma_p, sigma_a, sigma_v], dtype=float), 3)
        self._knot = LRU(self._draw)
        # the noise at recent times: asked for several times per step (own estimate,
        # kernel input, held messages from the same few instants)
        self._recent: dict[float, np.ndarray] = {}

    def _draw(self, k: int) -> np.ndarray:
        z = counter_generator(self.seed, STREAM_NOISE, k).standard_normal((self.n, 9))
        return z * self.scale

    def __call__(self, t: float) -> np.ndarray:
        """The noise (n, 9) at t (read-only: the same array for the same t)."""
        hit = self._recent.get(t)
        if hit is not None:
            return hit
        u = max(float(t), 0.0) * self.rate
        k = int(math.floor(u))
        w = u - k
        w2, w3 = w * w, w * w * w
        b = (
            (1.0 - w) ** 3 / 6.0,
            (3.0 * w3 - 6.0 * w2 + 4.0) / 6.0,
            (-3.0 * w3 + 3.0 * w2 + 3.0 * w + 1.0) / 6.0,
            w3 / 6.0,
        )
        norm = math.sqrt(sum(c * c for c in b))
        out = b[0] * self._knot(k - 1)
        for i in range(1, 4):
            out = out + b[i] * self._knot(k - 1 + i)
        out = out / norm
        out.setflags(write=False)
        if len(self._recent) >= 64:
            self._recent.clear()
        self._recent[t] = out
        return out

    def estimate(self, t: float, x: np.ndarray, n_dof: int) -> np.ndarray:
        """x̂ = x + the noise at t on p, φ and ṗ (:func:`sense_state`)."""
        return sense_state(self, t, x, n_dof)

    def detection(self, d: np.ndarray) -> None:
        return None


def sense(
    noise: SensingNoise | None, t: float, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) as the agents' own estimates: the truth plus the sensing noise at t."""
    if noise is None:
        return q, qd
    z = noise(t)
    q = q.copy()
    qd = qd.copy()
    q[:, POSE] += z[:, NOISE_POSE]
    qd[:, POSITION] += z[:, NOISE_VELOCITY]
    return q, qd


def sense_state(noise: SensingNoise | None, t: float, x: np.ndarray, n_dof: int) -> np.ndarray:
    """A whole state [q, q̇, …] (n, width) with the noise at t on p, φ and ṗ (a copy)."""
    if noise is None:
        return x
    z = noise(t)
    out = np.array(x, dtype=float, order="C")
    out[:, POSE] += z[:, NOISE_POSE]
    out[:, layout_of(n_dof).velocity] += z[:, NOISE_VELOCITY]
    return out


def range_fade(d: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The detection factor f(d) of a sensing range ``reach`` (1 inside, 0 beyond, a
    smoothstep over the outer 10 %) and df/dd, elementwise."""
    width = RANGE_FADE * reach
    f, slope = smoothstep((reach - np.asarray(d, dtype=float)) / width)
    return f, -slope / width


@register("sensing", "range")
@dataclass(frozen=True)
class RangeSensing:
    """The truth, and the safety filter senses agents within ``reach`` only (fading in
    over its outer 10 %, :func:`range_fade`)."""

    reach: float

    def estimate(self, t: float, x: np.ndarray, n_dof: int) -> np.ndarray:
        return x

    def detection(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return range_fade(d, self.reach)
