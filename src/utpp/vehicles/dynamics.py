"""CommonRoad's ``ks``, ``st`` and ``std`` models for one state vector, from Python.

The closed loop runs the same compiled functions (:mod:`utpp.kernels.dynamics`): this is
their NumPy-facing door, for a user's own loop or a check against the vehiclemodels package.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.kernels import dynamics as kd
from utpp.kernels.codes import VehicleModel
from utpp.vehicles.parameters import VehicleParameters

__all__ = ["integrate", "rear_axle", "state_size"]

_SIZES = {"ks": 5, "st": 7, "std": 9}


def state_size(model: str) -> int:
    """The length of CommonRoad's state vector of ``model`` (5, 7 or 9)."""
    if model not in _SIZES:
        raise ParameterError(f"model must be one of {sorted(_SIZES)}, got {model!r}")
    return _SIZES[model]


def integrate(
    model: str,
    state: ArrayLike,
    steering_velocity: float,
    acceleration: float,
    parameters: VehicleParameters,
    dt: float,
) -> NDArray[np.float64]:
    """CommonRoad state ``state`` (``x, y, delta, v, psi[, psi_dot, beta[, omega_f,
    omega_r]]`` [m, m, rad, m/s, rad, rad/s, rad, rad/s, rad/s]) after ``dt`` [s] of the
    inputs held constant (steering velocity [rad/s], acceleration [m/s^2]), by the fixed-step
    RK4 of :func:`utpp.kernels.dynamics.integrate`. ``ks``'s position is the rear axle's,
    ``st``'s and ``std``'s the centre of gravity's (:func:`rear_axle`)."""
    n = state_size(model)
    q0 = np.asarray(state, dtype=np.float64)
    if q0.shape != (n,):
        raise ParameterError(f"state must have shape ({n},) for model {model!r}, got {q0.shape}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt must be a finite number > 0, got {dt!r}")
    if not (math.isfinite(steering_velocity) and math.isfinite(acceleration)):
        raise ParameterError("steering_velocity and acceleration must be finite")
    q = np.zeros(9)
    q[:n] = q0
    code = int(VehicleModel[model.upper()])
    kd.integrate(code, q, float(steering_velocity), float(acceleration), parameters.vector(),
                 float(dt), np.empty((5, 9)))  # fmt: skip
    return q[:n].copy()


def rear_axle(model: str, state: ArrayLike, parameters: VehicleParameters) -> NDArray[np.float64]:
    """The rear-axle pose ``(x, y, yaw)`` [m, m, rad] of a CommonRoad state: ``b`` behind the
    centre of gravity for ``st`` and ``std`` (:func:`utpp.kernels.dynamics.cg_to_rear`), the
    state's own position for ``ks``."""
    n = state_size(model)
    q = np.asarray(state, dtype=np.float64)
    if q.shape != (n,):
        raise ParameterError(f"state must have shape ({n},) for model {model!r}, got {q.shape}")
    lr = 0.0 if model == "ks" else parameters.values["b"]
    x, y = kd.cg_to_rear(float(q[0]), float(q[1]), float(q[4]), lr)
    return np.array([x, y, float(q[4])])
