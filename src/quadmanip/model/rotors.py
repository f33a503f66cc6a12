"""Rotor layouts and the mixer Ω of eq. (35) for any of them.

A layout is a tuple of :class:`~quadmanip.model.spec.Rotor` (hub position and thrust axis
in Σ_b, spin sign, drag factor c). Rotor k contributes the column
``[a_k; r_k × a_k + s_k c_k a_k]`` of Ω: body force and torque per newton of its thrust.
The paper's '+' quadrotor (34)-(35) is :func:`plus_layout`; :func:`cross_layout` is the
'×' quadrotor and :func:`hex_layout` a hexarotor (optionally with tilted rotors).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from quadmanip.model.spec import Quadrotor, Rotor

__all__ = [
    "LAYOUTS",
    "cross_layout",
    "hex_layout",
    "plus_layout",
    "rotor_layout",
    "rotor_mixer",
]


def _ring(count: int, radius: float, drag: float, start: float, tilt: float) -> tuple[Rotor, ...]:
    """``count`` rotors on a circle, the first at angle ``start`` from +x, spins alternating.

    ``tilt`` turns each thrust axis by that angle about the rotor's arm (alternating sign,
    the usual fully-actuated hexarotor); 0 gives parallel axes along body z.
    """
    rotors = []
    for k in range(count):
        angle = start + 2.0 * math.pi * k / count
        c, s = math.cos(angle), math.sin(angle)
        sign = 1.0 if k % 2 == 0 else -1.0
        lean = sign * tilt
        axis = (-s * math.sin(lean), c * math.sin(lean), math.cos(lean))
        rotors.append(Rotor((radius * c, radius * s, 0.0), axis, 1 if k % 2 == 0 else -1, drag))
    return tuple(rotors)


def plus_layout(arm_length: float, drag_factor: float) -> tuple[Rotor, ...]:
    """The paper's '+' quadrotor (34)-(35): 1 at +x, 2 at +y, 3 at −x, 4 at −y, body-z thrust,
    drag torque +c on rotors 1 and 3, −c on 2 and 4."""
    d, c = arm_length, drag_factor
    spots = ((d, 0.0, 0.0), (0.0, d, 0.0), (-d, 0.0, 0.0), (0.0, -d, 0.0))
    return tuple(Rotor(p, (0.0, 0.0, 1.0), 1 if k % 2 == 0 else -1, c) for k, p in enumerate(spots))


def cross_layout(arm_length: float, drag_factor: float) -> tuple[Rotor, ...]:
    """The '×' quadrotor: the '+' turned by 45° about body z (rotor 1 at +x+y)."""
    return _ring(4, arm_length, drag_factor, math.pi / 4.0, 0.0)


def hex_layout(arm_length: float, drag_factor: float, tilt: float = 0.0) -> tuple[Rotor, ...]:
    """A hexarotor: six rotors 60° apart from +x, spins alternating, axes tilted by ±``tilt``."""
    return _ring(6, arm_length, drag_factor, 0.0, tilt)


#: The "hex-tilted" layout's rotor tilt (rad, alternating): Ω is 6 × 6 and invertible,
#: so the hexarotor is fully actuated and (70) is Ω's exact inverse.
TILT = math.radians(20.0)

#: Layouts by name (a scenario's ``robot.rotors``): name -> f(arm_length, drag_factor).
LAYOUTS: dict[str, Callable[[float, float], tuple[Rotor, ...]]] = {
    "+": plus_layout,
    "x": cross_layout,
    "hex": hex_layout,
    "hex-tilted": lambda d, c: hex_layout(d, c, tilt=TILT),
}


def rotor_layout(quad: Quadrotor) -> tuple[Rotor, ...]:
    """The rotors of ``quad``: its own, or the '+' of (35) from its d and c."""
    return quad.rotors or plus_layout(quad.arm_length, quad.drag_factor)


def rotor_mixer(rotors: tuple[Rotor, ...]) -> np.ndarray:
    """Ω (6 × N): body force (3) and torque (3) per newton of each rotor's thrust (eq. 35).

    Column k is [a_k; r_k × a_k + s_k c_k a_k]; ``+ 0.0`` clears negative zeros, so the '+'
    layout gives the bitwise matrix of eq. (35).
    """
    pos = np.array([r.position for r in rotors], dtype=float)
    axis = np.array([r.axis for r in rotors], dtype=float)
    drag = np.array([r.spin * r.drag for r in rotors], dtype=float)
    torque = np.cross(pos, axis) + drag[:, None] * axis
    return np.concatenate([axis, torque], axis=1).T + 0.0
