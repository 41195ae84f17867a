"""Kinematic bicycle model referenced at the rear axle (paper, section E, eq. 30-33)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError

__all__ = ["Actuator", "Vehicle", "exact_arc_update", "paper_update"]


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
                raise ParameterError(f"Vehicle.{name} must be a finite number > 0, got {value!r}")
        if self.model not in _MODELS:
            raise ParameterError(
                f"Vehicle.model must be one of {sorted(_MODELS)}, got {self.model!r}"
            )

    def step(
        self, poses: ArrayLike, steer: ArrayLike, dt: float, speed: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Advance rear-axle poses ``(..., 3)`` by ``dt`` [s] at steering ``steer`` [rad].

        ``speed`` [m/s], broadcast against ``steer`` (e.g. one per run), replaces the
        vehicle's constant :attr:`speed` for this step (a regulated speed); default the
        constant speed.
        """
        v = self.speed if speed is None else np.asarray(speed, dtype=np.float64)
        return _MODELS[self.model](poses, steer, v, self.wheelbase, dt)


@dataclass(frozen=True)
class Actuator:
    """Steering and speed limits applied by the simulator after every controller.

    Applied in this order to the commanded steering ``u_k`` [rad] of each run:

    1. steering limit: ``delta = clip(u_k, -max_steer, max_steer)`` (when given; the
       controllers already clip to their own limit, so this only matters for a controller
       built without it);
    2. steering-rate limit: ``delta_k = delta_{k-1} + clip(delta - delta_{k-1}, -r dt, r dt)``
       with ``r`` = :attr:`max_steer_rate`. The first step is limited relative to
       ``delta_{-1} = 0`` (the wheels start straight), so ``|delta_k - delta_{k-1}| <= r dt``
       holds for every ``k`` including the first. The result stays within the steering limit
       (it lies between two values within it);
    3. curvature-regulated speed (regulated pure pursuit, Macenski et al. 2023): with the
       commanded turning radius ``R_cmd = L_V / |tan delta_k|``,
       ``v_k = max(v_min, v min(1, R_cmd / R_min))`` (``R_min`` =
       :attr:`regulated_min_radius`, ``v_min`` = :attr:`regulated_min_speed`; off when
       ``R_min = 0``).

    Parameters
    ----------
    max_steer : float or None
        [rad], in ``(0, pi/2)``.
    max_steer_rate : float or None
        [rad/s], > 0; None: no rate limit.
    regulated_min_radius : float
        ``R_min`` [m], >= 0; 0 disables the speed regulation.
    regulated_min_speed : float
        ``v_min`` [m/s], > 0.

    References
    ----------
    S. Macenski, S. Singh, F. Martin, J. Gines, "Regulated pure pursuit for robot path
    tracking", Autonomous Robots 47, 2023.
    """

    max_steer: float | None = None
    max_steer_rate: float | None = None
    regulated_min_radius: float = 0.0
    regulated_min_speed: float = 0.5

    def __post_init__(self) -> None:
        if self.max_steer is not None and not (0.0 < self.max_steer < math.pi / 2):
            raise ParameterError(f"Actuator.max_steer must be in (0, pi/2), got {self.max_steer!r}")
        if self.max_steer_rate is not None and not (
            math.isfinite(self.max_steer_rate) and self.max_steer_rate > 0.0
        ):
            raise ParameterError(
                f"Actuator.max_steer_rate must be a finite number > 0, got {self.max_steer_rate!r}"
            )
        if not (math.isfinite(self.regulated_min_radius) and self.regulated_min_radius >= 0.0):
            raise ParameterError(
                "Actuator.regulated_min_radius must be a finite number >= 0, "
                f"got {self.regulated_min_radius!r}"
            )
        if not (math.isfinite(self.regulated_min_speed) and self.regulated_min_speed > 0.0):
            raise ParameterError(
                "Actuator.regulated_min_speed must be a finite number > 0, "
                f"got {self.regulated_min_speed!r}"
            )

    @property
    def regulates_speed(self) -> bool:
        """Whether the speed is regulated (``R_min > 0``)."""
        return self.regulated_min_radius > 0.0

    def steering(self, command: ArrayLike, previous: ArrayLike, dt: float) -> NDArray[np.float64]:
        """The applied steering [rad] from the commanded and the previous applied one."""
        delta = np.asarray(command, dtype=np.float64)
        if self.max_steer is not None:
            delta = np.clip(delta, -self.max_steer, self.max_steer)
        if self.max_steer_rate is not None:
            prev = np.asarray(previous, dtype=np.float64)
            step = self.max_steer_rate * dt
            delta = prev + np.clip(delta - prev, -step, step)
        return delta

    def speed(self, steer: ArrayLike, speed: float, wheelbase: float) -> NDArray[np.float64]:
        """The regulated speed [m/s] of each run for the applied steering ``steer`` [rad]."""
        t = np.abs(np.tan(np.asarray(steer, dtype=np.float64)))
        if not self.regulates_speed:
            return np.full(t.shape, float(speed))
        with np.errstate(divide="ignore"):
            ratio = np.where(t > 0.0, wheelbase / (self.regulated_min_radius * t), np.inf)
        return np.maximum(self.regulated_min_speed, speed * np.minimum(1.0, ratio))
