"""Kinematic bicycle model referenced at the rear axle (paper, section E, eq. 30-33)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.kernels import vehicle as kv
from utpp.kernels.codes import VehicleModel
from utpp.vehicles import REGULATED_MIN_SPEED
from utpp.vehicles.parameters import VehicleParameters

__all__ = [
    "DYNAMIC_MODELS",
    "REGULATED_MIN_SPEED",
    "Actuator",
    "Vehicle",
    "exact_arc_update",
    "paper_update",
]


def _step(
    model: int, poses: ArrayLike, steer: ArrayLike, speed: ArrayLike, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """Broadcast a batch to rows and move them with the compiled model of code ``model``."""
    q = np.asarray(poses, dtype=np.float64)
    if q.shape[-1:] != (3,):
        raise ParameterError(f"poses must have shape (..., 3), got {q.shape}")
    d = np.asarray(steer, dtype=np.float64)
    v = np.asarray(speed, dtype=np.float64)
    shape = np.broadcast_shapes(q.shape[:-1], d.shape, v.shape)
    rows = np.ascontiguousarray(np.broadcast_to(q, (*shape, 3)).reshape(-1, 3))
    n = rows.shape[0]
    out = np.empty((n, 3))
    kv.step_many(
        int(model),
        rows,
        np.ascontiguousarray(np.broadcast_to(d, shape).reshape(n)),
        np.ascontiguousarray(np.broadcast_to(v, shape).reshape(n)),
        float(wheelbase),
        float(dt),
        out,
    )
    return out.reshape(*shape, 3)


def paper_update(
    poses: ArrayLike, steer: ArrayLike, speed: ArrayLike, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """The paper's pose update over one period ``T``.

    ``beta = v T tan(delta) / L_V`` (eq. 30); the rear axle moves by ``v T (cos beta,
    sin beta)`` in the vehicle frame (eq. 31), i.e. along the *final* heading, and
    ``psi' = psi + beta`` (eq. 32); eq. 33 maps the move to the global frame. This is a first
    order approximation of the arc: see :func:`exact_arc_update`. Computed by the compiled
    :func:`utpp.kernels.vehicle.paper_update`, the one implementation the closed loop runs.

    Parameters
    ----------
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
    steer : array_like, shape (...)
        Steering angle ``delta`` [rad], ``|delta| < pi/2``; broadcast against the poses.
    speed : float or array_like, shape (...)
        ``v_V`` [m/s], broadcast against the poses.
    wheelbase, dt : float
        ``L_V`` [m], ``T`` [s].

    Returns
    -------
    ndarray, shape (..., 3)
        The moved poses; the yaw is not wrapped.

    References
    ----------
    Paper eq. 30-33.
    """
    return _step(VehicleModel.PAPER, poses, steer, speed, wheelbase, dt)


def exact_arc_update(
    poses: ArrayLike, steer: ArrayLike, speed: ArrayLike, wheelbase: float, dt: float
) -> NDArray[np.float64]:
    """Exact integration of the rear-axle kinematic bicycle over one period ``T``.

    With constant ``v`` and ``delta``, the rear axle follows an arc of curvature
    ``tan(delta) / L_V`` and turns by ``beta = v T tan(delta) / L_V``; its chord in the
    vehicle frame is ``v T (sin(beta) / beta, (1 - cos(beta)) / beta)``, written with
    ``sinc`` so that ``beta = 0`` (straight driving) is exact. Computed by the compiled
    :func:`utpp.kernels.vehicle.exact_arc_update`.

    Parameters and returns as :func:`paper_update`.
    """
    return _step(VehicleModel.EXACT, poses, steer, speed, wheelbase, dt)


_MODELS = {m.name.lower(): m for m in VehicleModel}
MAX_DELAY = 100
"""Longest actuator dead time [periods] (``utpp.kernels.loop.MAX_DELAY``)."""
DYNAMIC_MODELS = ("ks", "st", "std")
"""The CommonRoad models: they keep velocity states between periods
(:mod:`utpp.kernels.dynamics`), so only the closed loop runs them."""


@dataclass(frozen=True)
class Vehicle:
    """A vehicle at a commanded speed: a kinematic bicycle or one of CommonRoad's models.

    Parameters
    ----------
    wheelbase : float
        ``L_V`` [m], > 0; for ``ks``, ``st`` and ``std`` it must be the parameters' ``a + b``
        (to 1e-9 m).
    speed : float
        ``v_V`` [m/s], > 0: the commanded speed (the start speed of the CommonRoad models).
    model : {"paper", "exact", "ks", "st", "std"}
        ``"paper"``: eq. 30-33 (:func:`paper_update`); ``"exact"``: the exact arc
        (:func:`exact_arc_update`); ``"ks"``, ``"st"``, ``"std"``: CommonRoad's kinematic
        single track, single track and single-track drift models
        (:mod:`utpp.kernels.dynamics`), whose rear-axle pose the rows report.
    parameters : VehicleParameters or None
        The CommonRoad parameter set of ``ks``, ``st`` and ``std`` (default ``bmw_320i``);
        not read by ``paper`` and ``exact``.
    """

    wheelbase: float = 1.0
    speed: float = 1.0
    model: Literal["paper", "exact", "ks", "st", "std"] = "paper"
    parameters: VehicleParameters | None = None

    def __post_init__(self) -> None:
        for name in ("wheelbase", "speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"Vehicle.{name} must be a finite number > 0, got {value!r}")
        if self.model not in _MODELS:
            raise ParameterError(
                f"Vehicle.model must be one of {sorted(_MODELS)}, got {self.model!r}"
            )
        if self.model in DYNAMIC_MODELS:
            if self.parameters is None:
                object.__setattr__(self, "parameters", VehicleParameters())
            assert self.parameters is not None
            if abs(self.parameters.wheelbase - self.wheelbase) > 1e-9:
                raise ParameterError(
                    f"Vehicle.wheelbase = {self.wheelbase!r}: the {self.model!r} model's is a + b "
                    f"= {self.parameters.wheelbase!r} m of its parameters"
                )

    @property
    def dynamic(self) -> bool:
        """Whether the model keeps velocity states (``ks``, ``st``, ``std``)."""
        return self.model in DYNAMIC_MODELS

    def step(
        self, poses: ArrayLike, steer: ArrayLike, dt: float, speed: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Advance rear-axle poses ``(..., 3)`` by ``dt`` [s] at steering ``steer`` [rad].

        ``speed`` [m/s], broadcast against ``steer`` (e.g. one per run), replaces the
        vehicle's constant :attr:`speed` for this step (a regulated speed); default the
        constant speed.
        """
        if self.dynamic:
            raise ParameterError(
                f"Vehicle.step: the {self.model!r} model keeps velocity states between "
                "periods; simulate it (utpp.sim.simulate) or integrate its state with "
                "utpp.vehicles.dynamics.integrate"
            )
        v = self.speed if speed is None else np.asarray(speed, dtype=np.float64)
        return _step(_MODELS[self.model], poses, steer, v, self.wheelbase, dt)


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

    With a dead time or a lag (the delay-and-lag actuator of Autoware's
    ``simple_planning_simulator``): the command of period ``k`` reaches the steering at period
    ``k + n`` (``n = steer_delay / dt``; 0 before), is clipped to the angle limit, then
    lags, ``delta_k = u + (delta_{k-1} - u) exp(-dt / tau)`` (``tau`` =
    :attr:`steer_time_constant`, exact for a held input: a step gives ``1 - exp(-t / tau)``
    at the end of each period after the dead time), then the rate limit applies. The speed
    (the vehicle's, or the regulated one) goes the same way through :attr:`speed_delay` and
    :attr:`speed_time_constant`, its change per period then within ``[-max_braking dt,
    max_acceleration dt]``. The closed loop (:func:`utpp.sim.simulate`, the Gymnasium
    environment) runs all of it; :meth:`steering` and :meth:`speed` are the delay-free limits.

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
    steer_time_constant, speed_time_constant : float
        ``tau`` [s], >= 0; 0: no lag.
    steer_delay, speed_delay : float
        Dead times [s], >= 0, whole periods of at most :data:`MAX_DELAY` ``dt``
        (:meth:`delay_periods`).
    max_acceleration, max_braking : float or None
        [m/s^2], > 0; None: no limit.

    References
    ----------
    S. Macenski, S. Singh, F. Martin, J. Gines, "Regulated pure pursuit for robot path
    tracking", Autonomous Robots 47, 2023.
    """

    max_steer: float | None = None
    max_steer_rate: float | None = None
    regulated_min_radius: float = 0.0
    regulated_min_speed: float = REGULATED_MIN_SPEED
    steer_time_constant: float = 0.0
    steer_delay: float = 0.0
    speed_time_constant: float = 0.0
    speed_delay: float = 0.0
    max_acceleration: float | None = None
    max_braking: float | None = None

    def __post_init__(self) -> None:
        for name in ("steer_time_constant", "steer_delay", "speed_time_constant", "speed_delay"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f"Actuator.{name} must be a finite number >= 0, got {value!r}")
        for name in ("max_acceleration", "max_braking"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"Actuator.{name} must be a finite number > 0, got {value!r}")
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

    def delay_periods(self, dt: float) -> tuple[int, int]:
        """The steering and speed dead times in periods of ``dt`` [s]; each must be a whole
        number of periods (to 1e-6) and at most :data:`MAX_DELAY`."""
        out = []
        for name in ("steer_delay", "speed_delay"):
            value = getattr(self, name)
            n = round(value / dt)
            if abs(value / dt - n) > 1e-6 or n > MAX_DELAY:
                raise ParameterError(
                    f"Actuator.{name} = {value!r}: must be a whole number of periods dt = "
                    f"{dt!r} s, at most {MAX_DELAY}"
                )
            out.append(int(n))
        return out[0], out[1]

    @property
    def shapes_speed(self) -> bool:
        """Whether the speed has a dead time, a lag or an acceleration limit."""
        return (
            self.speed_delay > 0.0
            or self.speed_time_constant > 0.0
            or self.max_acceleration is not None
            or self.max_braking is not None
        )

    @property
    def regulates_speed(self) -> bool:
        """Whether the speed is regulated (``R_min > 0``)."""
        return self.regulated_min_radius > 0.0

    def steering(self, command: ArrayLike, previous: ArrayLike, dt: float) -> NDArray[np.float64]:
        """The applied steering [rad] from the commanded and the previous applied one
        (broadcast together), by the compiled :func:`utpp.kernels.vehicle.actuator_steering`."""
        u = np.asarray(command, dtype=np.float64)
        prev = np.asarray(previous, dtype=np.float64)
        shape = np.broadcast_shapes(u.shape, prev.shape)
        n = math.prod(shape)
        out = np.empty(n)
        kv.actuator_many(
            np.ascontiguousarray(np.broadcast_to(u, shape).reshape(n)),
            np.ascontiguousarray(np.broadcast_to(prev, shape).reshape(n)),
            float(dt),
            math.inf if self.max_steer is None else self.max_steer,
            math.inf if self.max_steer_rate is None else self.max_steer_rate,
            out,
        )
        return out.reshape(shape)

    def speed(self, steer: ArrayLike, speed: float, wheelbase: float) -> NDArray[np.float64]:
        """The regulated speed [m/s] of each run for the applied steering ``steer`` [rad], by
        the compiled :func:`utpp.kernels.vehicle.regulated_speed`."""
        d = np.asarray(steer, dtype=np.float64)
        out = np.empty(d.size)
        kv.regulated_speed_many(
            np.ascontiguousarray(d.reshape(-1)),
            float(speed),
            float(wheelbase),
            self.regulated_min_radius,
            self.regulated_min_speed,
            out,
        )
        return out.reshape(d.shape)
