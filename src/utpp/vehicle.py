"""Kinematic bicycle model referenced at the rear axle (paper, section E, eq. 30-33)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Vehicle", "exact_arc_update", "paper_update"]


def paper_update(
    poses: ArrayLike, steer: ArrayLike, speed: float, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """The paper's pose update over one period ``T``.

    ``beta = v T tan(delta) / L_V`` (eq. 30); the rear axle moves by ``v T (cos beta,
    sin beta)`` in the vehicle frame (eq. 31), i.e. along the *final* heading, and
    ``psi' = psi + beta`` (eq. 32); eq. 33 maps the move to the global frame. This is a first
    order approximation of the arc: see :func:`exact_arc_update`.

    Parameters
    ----------
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
    steer : array_like, shape (...)
        Steering angle ``delta`` [rad], ``|delta| < pi/2``.
    speed, wheelbase, dt : float
        ``v_V`` [m/s], ``L_V`` [m], ``T`` [s].

    Returns
    -------
    ndarray, shape (..., 3)

    References
    ----------
    Paper eq. 30-33.
    """
    q = np.asarray(poses, dtype=np.float64)
    step = speed * dt
    beta = step * np.tan(steer) / wheelbase
    heading = q[..., 2] + beta
    return np.stack(
        (q[..., 0] + step * np.cos(heading), q[..., 1] + step * np.sin(heading), heading), axis=-1
    )


def exact_arc_update(
    poses: ArrayLike, steer: ArrayLike, speed: float, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """Exact integration of the rear-axle kinematic bicycle over one period ``T``.

    With constant ``v`` and ``delta``, the rear axle follows an arc of curvature
    ``tan(delta) / L_V`` and turns by ``beta = v T tan(delta) / L_V``; its chord in the
    vehicle frame is ``v T (sin(beta) / beta, (1 - cos(beta)) / beta)``, written with
    ``sinc`` so that ``beta = 0`` (straight driving) is exact.

    Parameters and returns as :func:`paper_update`.
    """
    q = np.asarray(poses, dtype=np.float64)
    step = speed * dt
    beta = step * np.tan(steer) / wheelbase
    forward = step * np.sinc(beta / math.pi)  # v T sin(beta) / beta
    left = step * np.sin(beta / 2.0) * np.sinc(beta / (2.0 * math.pi))  # v T (1 - cos beta)/beta
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    return np.stack(
        (q[..., 0] + c * forward - s * left, q[..., 1] + s * forward + c * left, q[..., 2] + beta),
        axis=-1,
    )


_MODELS = {"paper": paper_update, "exact": exact_arc_update}


@dataclass(frozen=True)
class Vehicle:
    """A kinematic bicycle at constant speed.

    Parameters
    ----------
    wheelbase : float
        ``L_V`` [m], > 0.
    speed : float
        ``v_V`` [m/s], > 0.
    model : {"paper", "exact"}
        ``"paper"``: eq. 30-33 (:func:`paper_update`); ``"exact"``: the exact arc
        (:func:`exact_arc_update`).
    """

    wheelbase: float = 1.0
    speed: float = 1.0
    model: Literal["paper", "exact"] = "paper"

    def __post_init__(self) -> None:
        for name in ("wheelbase", "speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"Vehicle.{name} must be a finite number > 0, got {value!r}")
        if self.model not in _MODELS:
            raise ValueError(f"Vehicle.model must be one of {sorted(_MODELS)}, got {self.model!r}")

    def step(self, poses: ArrayLike, steer: ArrayLike, dt: float) -> NDArray[np.float64]:
        """Advance rear-axle poses ``(..., 3)`` by ``dt`` [s] at steering ``steer`` [rad]."""
        return _MODELS[self.model](poses, steer, self.speed, self.wheelbase, dt)
