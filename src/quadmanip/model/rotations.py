"""Rotation matrix R_b of eq. (2) and the Euler-rate map Q of eq. (3), batched in numpy.

R_b = Rz(ψ)·Rx(φ)·Ry(θ) (a Z-X-Y convention, errata 1); Q maps Euler rates to the
**body-frame** angular velocity, ω_b = Q φ̇, with det Q = cos φ (errata 2). The symbolic
twins used to build the dynamics live in :mod:`quadmanip.model.symbolic`.
"""

from __future__ import annotations

import numpy as np


def rotation_body(euler: np.ndarray) -> np.ndarray:
    """R_b of eq. (2) for Euler angles ``[..., (φ, θ, ψ)]``; returns ``[..., 3, 3]``."""
    euler = np.asarray(euler, dtype=float)
    cf, sf = np.cos(euler[..., 0]), np.sin(euler[..., 0])
    ct, st = np.cos(euler[..., 1]), np.sin(euler[..., 1])
    cp, sp = np.cos(euler[..., 2]), np.sin(euler[..., 2])
    out = np.empty(euler.shape[:-1] + (3, 3))
    out[..., 0, 0] = ct * cp - sf * st * sp
    out[..., 0, 1] = -cf * sp
    out[..., 0, 2] = st * cp + sf * ct * sp
    out[..., 1, 0] = ct * sp + sf * st * cp
    out[..., 1, 1] = cf * cp
    out[..., 1, 2] = st * sp - sf * ct * cp
    out[..., 2, 0] = -cf * st
    out[..., 2, 1] = sf
    out[..., 2, 2] = cf * ct
    return out


def euler_rate_matrix(euler: np.ndarray) -> np.ndarray:
    """Q of eq. (3): ω_b = Q(φ, θ) φ̇ (body frame); returns ``[..., 3, 3]``."""
    euler = np.asarray(euler, dtype=float)
    cf, sf = np.cos(euler[..., 0]), np.sin(euler[..., 0])
    ct, st = np.cos(euler[..., 1]), np.sin(euler[..., 1])
    out = np.zeros(euler.shape[:-1] + (3, 3))
    out[..., 0, 0] = ct
    out[..., 0, 2] = -cf * st
    out[..., 1, 1] = 1.0
    out[..., 1, 2] = sf
    out[..., 2, 0] = st
    out[..., 2, 2] = cf * ct
    return out


def body_z_axis(euler: np.ndarray) -> np.ndarray:
    """R_b e3, the thrust direction in the world frame; returns ``[..., 3]``."""
    euler = np.asarray(euler, dtype=float)
    cf, sf = np.cos(euler[..., 0]), np.sin(euler[..., 0])
    ct, st = np.cos(euler[..., 1]), np.sin(euler[..., 1])
    cp, sp = np.cos(euler[..., 2]), np.sin(euler[..., 2])
    return np.stack([st * cp + sf * ct * sp, st * sp - sf * ct * cp, cf * ct], axis=-1)


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about unit ``axis`` (Rodrigues); batched over ``angle``."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)
