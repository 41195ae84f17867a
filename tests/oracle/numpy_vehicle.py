"""Readable NumPy references of the vehicle model and the actuator limits (paper, section E,
eq. 30-33; regulated pure pursuit), vectorized over leading batch axes.

The implementation is the compiled one in :mod:`utpp.kernels.vehicle`, which
:mod:`utpp.vehicles.kinematic` calls; these are the independent transcriptions the tests compare
it with.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def paper_update(
    poses: ArrayLike, steer: ArrayLike, speed: ArrayLike, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """``beta = v T tan(delta) / L_V`` (eq. 30), a move of ``v T`` along the final heading
    (eq. 31, 33), ``psi' = psi + beta`` (eq. 32)."""
    q = np.asarray(poses, dtype=np.float64)
    step = np.asarray(speed, dtype=np.float64) * dt
    beta = step * np.tan(steer) / wheelbase
    heading = q[..., 2] + beta
    return np.stack(
        (q[..., 0] + step * np.cos(heading), q[..., 1] + step * np.sin(heading), heading), axis=-1
    )


def exact_arc_update(
    poses: ArrayLike, steer: ArrayLike, speed: ArrayLike, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """The exact arc: chord ``v T (sin(beta) / beta, (1 - cos(beta)) / beta)`` in the vehicle
    frame, written with ``sinc`` so that ``beta = 0`` is exact."""
    q = np.asarray(poses, dtype=np.float64)
    step = np.asarray(speed, dtype=np.float64) * dt
    beta = step * np.tan(steer) / wheelbase
    forward = step * np.sinc(beta / math.pi)
    left = step * np.sin(beta / 2.0) * np.sinc(beta / (2.0 * math.pi))
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    return np.stack(
        (q[..., 0] + c * forward - s * left, q[..., 1] + s * forward + c * left, q[..., 2] + beta),
        axis=-1,
    )


def actuator_steering(command, previous, dt, max_steer=None, max_steer_rate=None):
    """Angle limit, then rate limit relative to the previous applied steering [rad]."""
    delta = np.asarray(command, dtype=np.float64)
    if max_steer is not None:
        delta = np.clip(delta, -max_steer, max_steer)
    if max_steer_rate is not None:
        prev = np.asarray(previous, dtype=np.float64)
        step = max_steer_rate * dt
        delta = prev + np.clip(delta - prev, -step, step)
    return delta


def regulated_speed(steer, speed, wheelbase, min_radius, min_speed):
    """``v_k = max(v_min, v min(1, R_cmd / R_min))`` with ``R_cmd = L_V / |tan delta|``;
    ``R_min = 0``: the constant speed [m/s]."""
    t = np.abs(np.tan(np.asarray(steer, dtype=np.float64)))
    if min_radius <= 0.0:
        return np.full(t.shape, float(speed))
    with np.errstate(divide="ignore"):
        ratio = np.where(t > 0.0, wheelbase / (min_radius * t), np.inf)
    return np.maximum(min_speed, speed * np.minimum(1.0, ratio))
