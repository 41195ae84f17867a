"""Global <-> vehicle coordinate transforms (paper, section B, eq. 3 and 7).

A pose is an array ``(..., 3)`` holding ``(x, y, yaw)`` of the vehicle's rear axle in the
global frame [m, m, rad]. The vehicle frame has its origin at the rear axle, its x axis
along the vehicle's heading and its y axis to the left.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError

__all__ = ["as_poses", "to_global", "to_vehicle", "wrap_angle"]


def as_poses(poses: ArrayLike, name: str = "poses") -> NDArray[np.float64]:
    """Return ``poses`` as a float64 array of shape ``(..., 3)``.

    Parameters
    ----------
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x [m], y [m], yaw [rad])``.
    name : str
        Name used in the error message.

    Raises
    ------
    ValueError
        If the last axis is not of length 3 or a value is not finite.
    """
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ParameterError(f"{name} must have shape (..., 3) for (x, y, yaw), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got a NaN or infinite value")
    return arr


def to_vehicle(points: ArrayLike, poses: ArrayLike) -> NDArray[np.float64]:
    """Transform global points into the frames of the given vehicle poses (eq. 7).

    ``p^V = R(yaw)^T (p^G - t)``.

    Parameters
    ----------
    points : array_like, shape (..., 2)
        Global points [m].
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad]; broadcast against ``points``.

    Returns
    -------
    ndarray, shape (..., 2)
        The points in the vehicle frames [m].
    """
    p = np.asarray(points, dtype=np.float64)
    q = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    dx, dy = p[..., 0] - q[..., 0], p[..., 1] - q[..., 1]
    return np.stack((c * dx + s * dy, -s * dx + c * dy), axis=-1)


def to_global(points: ArrayLike, poses: ArrayLike) -> NDArray[np.float64]:
    """Transform points given in vehicle frames into the global frame (eq. 3).

    ``p^G = R(yaw) p^V + t``.

    Parameters
    ----------
    points : array_like, shape (..., 2)
        Points in the vehicle frames [m].
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad]; broadcast against ``points``.

    Returns
    -------
    ndarray, shape (..., 2)
        Global points [m].
    """
    p = np.asarray(points, dtype=np.float64)
    q = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    return np.stack(
        (c * p[..., 0] - s * p[..., 1] + q[..., 0], s * p[..., 0] + c * p[..., 1] + q[..., 1]),
        axis=-1,
    )


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to the interval ``[-pi, pi)`` [rad]."""
    a = np.asarray(angle, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi
