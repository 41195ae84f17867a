"""Compiled scalar kinematic bicycle, steering limits and regulated speed of one run.

Operation-for-operation transcriptions of :mod:`utpp.vehicles.kinematic` (paper, section E, eq.
30-33;
:class:`utpp.vehicles.kinematic.Actuator`) for one pose, so that compiled loops call the same
formulas.
The functions take validated input (the public objects check it) and never raise.

Model codes for :func:`step`: :class:`utpp.kernels.codes.VehicleModel` (``PAPER``, eq.
30-33, :func:`paper_update`; ``EXACT``, the exact arc, :func:`exact_arc_update`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from utpp.kernels.codes import VehicleModel
from utpp.kernels.jit import KERNEL

__all__ = [
    "actuator_steering",
    "apply_chord",
    "arc_chord",
    "delayed",
    "exact_arc_update",
    "first_order_lag",
    "lagged_speed",
    "lagged_steering",
    "paper_update",
    "regulated_speed",
    "sinc",
    "step",
]


_EPS = 2.220446049250313e-16  # np.finfo(np.float64).eps, the 0 substitute of np.sinc


@njit(**KERNEL)
def sinc(x: float) -> float:
    """Normalized sinc ``sin(pi x) / (pi x)``, exactly as :func:`numpy.sinc` (NumPy >= 2).

    NumPy forms ``y = pi x`` and replaces ``y = 0`` by the float64 machine epsilon, so
    ``sinc(0) = sin(eps) / eps = 1`` exactly; a NaN propagates.

    Parameters
    ----------
    x : float
        Argument [-].

    Returns
    -------
    float
    """
    y = math.pi * x
    if y == 0.0:
        y = _EPS
    return math.sin(y) / y


@njit(**KERNEL)
def paper_update(
    x: float, y: float, yaw: float, steer: float, speed: float, wheelbase: float, dt: float
) -> tuple[float, float, float]:
    """The paper's pose update of one rear-axle pose over one period ``T``.

    ``beta = v T tan(delta) / L_V`` (eq. 30), a move of ``v T`` along the *final* heading
    (eq. 31, 33) and ``psi' = psi + beta`` (eq. 32); as
    :func:`utpp.vehicles.kinematic.paper_update`,
    with the same order of operations (``beta = ((v T) tan delta) / L_V``).

    Parameters
    ----------
    x, y, yaw : float
        Rear-axle pose [m, m, rad].
    steer : float
        Steering angle ``delta`` [rad], ``|delta| < pi/2``.
    speed, wheelbase, dt : float
        ``v_V`` [m/s], ``L_V`` [m], ``T`` [s].

    Returns
    -------
    tuple of float
        ``(x', y', yaw')`` [m, m, rad]; the yaw is not wrapped.

    References
    ----------
    Paper eq. 30-33.
    """
    move = speed * dt
    beta = move * math.tan(steer) / wheelbase
    heading = yaw + beta
    return x + move * math.cos(heading), y + move * math.sin(heading), heading


@njit(**KERNEL)
def arc_chord(
    steer: float, speed: float, wheelbase: float, dt: float
) -> tuple[float, float, float]:
    """The pose-independent part of :func:`exact_arc_update`: ``(forward, left, beta)``.

    Turn ``beta = v T tan(delta) / L_V``; chord in the vehicle frame
    ``forward = v T sinc(beta / pi)`` (``= v T sin(beta) / beta``) and
    ``left = v T sin(beta / 2) sinc(beta / (2 pi))`` (``= v T (1 - cos beta) / beta``), with
    :func:`sinc` as :func:`numpy.sinc`, so that ``steer = 0`` gives the straight move exactly
    (``forward = v T``, ``left = 0``) [m, m, rad]. Poses moved by one steering (the UKF's
    sigma points) share it.
    """
    move = speed * dt
    beta = move * math.tan(steer) / wheelbase
    forward = move * sinc(beta / math.pi)
    left = move * math.sin(beta / 2.0) * sinc(beta / (2.0 * math.pi))
    return forward, left, beta


@njit(**KERNEL)
def apply_chord(
    x: float, y: float, yaw: float, forward: float, left: float, beta: float
) -> tuple[float, float, float]:
    """Move a rear-axle pose by the chord ``(forward, left)`` of its vehicle frame and turn
    it by ``beta`` (:func:`arc_chord`): ``(x', y', yaw')`` [m, m, rad]."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    return x + c * forward - s * left, y + s * forward + c * left, yaw + beta


@njit(**KERNEL)
def exact_arc_update(
    x: float, y: float, yaw: float, steer: float, speed: float, wheelbase: float, dt: float
) -> tuple[float, float, float]:
    """Exact rear-axle kinematic-bicycle arc of one pose over one period ``T``: the chord of
    :func:`arc_chord` applied by :func:`apply_chord`. As
    :func:`utpp.vehicles.kinematic.exact_arc_update`.

    Parameters and returns as :func:`paper_update`.
    """
    forward, left, beta = arc_chord(steer, speed, wheelbase, dt)
    return apply_chord(x, y, yaw, forward, left, beta)


@njit(**KERNEL)
def step(
    model: int,
    x: float,
    y: float,
    yaw: float,
    steer: float,
    speed: float,
    wheelbase: float,
    dt: float,
) -> tuple[float, float, float]:
    """Advance one rear-axle pose by ``dt`` with the model of code ``model``.

    As :meth:`utpp.vehicles.kinematic.Vehicle.step` for one run.

    Parameters
    ----------
    model : int
        ``VehicleModel.PAPER`` (0, :func:`paper_update`) or ``VehicleModel.EXACT`` (1,
        :func:`exact_arc_update`) of :class:`utpp.kernels.codes.VehicleModel`;
        any other code returns NaNs (the caller validates the model).
    x, y, yaw, steer, speed, wheelbase, dt : float
        As :func:`paper_update` [m, m, rad, rad, m/s, m, s].

    Returns
    -------
    tuple of float
        ``(x', y', yaw')`` [m, m, rad].
    """
    if model == VehicleModel.EXACT:
        return exact_arc_update(x, y, yaw, steer, speed, wheelbase, dt)
    if model == VehicleModel.PAPER:
        return paper_update(x, y, yaw, steer, speed, wheelbase, dt)
    return math.nan, math.nan, math.nan


@njit(**KERNEL)
def _clip(value: float, low: float, high: float) -> float:
    """``np.clip`` of a scalar for ``low <= high``: a NaN value propagates."""
    if value < low:
        return low
    if value > high:
        return high
    return value


@njit(**KERNEL)
def actuator_steering(
    command: float, previous: float, dt: float, max_steer: float, max_rate: float
) -> float:
    """Applied steering of one run from the commanded and the previous applied one.

    As :meth:`utpp.vehicles.kinematic.Actuator.steering`: first the angle limit
    ``delta = clip(u_k, -max_steer, max_steer)``, then the rate limit
    ``delta_k = delta_{k-1} + clip(delta - delta_{k-1}, -r dt, r dt)``. An infinite limit
    stands for the Actuator's ``None`` and skips its step entirely (``delta_{k-1} +
    (delta - delta_{k-1})`` is not always ``delta`` in floating point, so it is not applied).

    Parameters
    ----------
    command : float
        Commanded steering ``u_k`` [rad].
    previous : float
        Previous applied steering ``delta_{k-1}`` [rad] (0 before the first step).
    dt : float
        Period ``T`` [s].
    max_steer : float
        Steering limit [rad], in ``(0, pi/2)``, or ``inf`` for none.
    max_rate : float
        Steering-rate limit ``r`` [rad/s], > 0, or ``inf`` for none.

    Returns
    -------
    float
        ``delta_k`` [rad].
    """
    delta = command
    if max_steer != math.inf:
        delta = _clip(delta, -max_steer, max_steer)
    if max_rate != math.inf:
        limit = max_rate * dt
        delta = previous + _clip(delta - previous, -limit, limit)
    return delta


@njit(**KERNEL)
def first_order_lag(target: float, previous: float, dt: float, tau: float) -> float:
    """A first-order lag ``tau y' = u - y`` over one period ``dt`` [s] with its input ``u =
    target`` held: ``y_k = u + (y_{k-1} - u) exp(-dt / tau)``, exact for the held input, so
    that a unit step gives ``1 - exp(-t / tau)`` at the periods' ends. ``tau = 0``: ``u``
    itself (no lag, no arithmetic).

    Parameters
    ----------
    target, previous : float
        ``u`` and ``y_{k-1}`` (any unit: rad, m/s).
    dt, tau : float
        Period and time constant [s], ``tau >= 0``.

    Returns
    -------
    float
        ``y_k``.

    References
    ----------
    The delay-and-lag actuator of Autoware's ``simple_planning_simulator``
    (``SimModelDelaySteerAccGeared``: ``d delta / dt = (delta_cmd(t - T_d) - delta) / tau``).
    """
    if tau == 0.0:
        return target
    return target + (previous - target) * math.exp(-dt / tau)


@njit(**KERNEL)
def lagged_steering(
    command: float, previous: float, dt: float, max_steer: float, max_rate: float, tau: float
) -> float:
    """:func:`actuator_steering` with a first-order lag of time constant ``tau`` [s] between
    its angle limit and its rate limit: ``clip(u, -max_steer, max_steer)``, then
    :func:`first_order_lag`, then the rate limit (the result stays within the angle limit,
    between two values within it). ``tau = 0`` is :func:`actuator_steering` itself."""
    if tau == 0.0:
        return actuator_steering(command, previous, dt, max_steer, max_rate)
    delta = command
    if max_steer != math.inf:
        delta = _clip(delta, -max_steer, max_steer)
    delta = first_order_lag(delta, previous, dt, tau)
    if max_rate != math.inf:
        limit = max_rate * dt
        delta = previous + _clip(delta - previous, -limit, limit)
    return delta


@njit(**KERNEL)
def lagged_speed(
    target: float, previous: float, dt: float, tau: float, max_accel: float, max_brake: float
) -> float:
    """The speed [m/s] of one period from the (delayed) commanded speed ``target`` and the
    previous period's ``previous``: :func:`first_order_lag` of time constant ``tau`` [s],
    then the change limited to ``[-max_brake dt, max_accel dt]`` (``inf``: no limit)
    [m/s^2]."""
    v = first_order_lag(target, previous, dt, tau)
    low = -max_brake * dt if max_brake != math.inf else -math.inf
    high = max_accel * dt if max_accel != math.inf else math.inf
    change = v - previous
    if change < low:
        return previous + low
    if change > high:
        return previous + high
    return v


@njit(**KERNEL)
def delayed(fifo: np.ndarray, n: int, k: int, value: float) -> float:
    """A dead time of ``n`` periods: the value given ``n`` periods before period ``k`` (the
    FIFO's start content before that), with ``value`` stored in its place. ``fifo``: the
    run's ring of at least ``n`` entries, slot ``k mod n``."""
    i = k % n
    out = fifo[i]
    fifo[i] = value
    return out


@njit(**KERNEL)
def _maximum(a: float, b: float) -> float:
    """``np.maximum`` of two scalars: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@njit(**KERNEL)
def _minimum(a: float, b: float) -> float:
    """``np.minimum`` of two scalars: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@njit(**KERNEL)
def regulated_speed(
    steer: float, speed: float, wheelbase: float, min_radius: float, min_speed: float
) -> float:
    """Curvature-regulated speed of one run (regulated pure pursuit, Macenski et al. 2023).

    As :meth:`utpp.vehicles.kinematic.Actuator.speed`: with ``t = |tan delta|`` and the commanded
    radius
    ``R_cmd = L_V / t``, ``v_k = max(v_min, v min(1, L_V / (R_min t)))``; ``t = 0`` (straight,
    and also a NaN steering, as ``np.where(t > 0, ..., inf)``) gives the ratio ``inf`` and
    so ``v_k = max(v_min, v)``. ``R_min <= 0`` disables the regulation: ``v_k = v`` (the
    Actuator's ``regulates_speed``).

    Parameters
    ----------
    steer : float
        Applied steering ``delta_k`` [rad].
    speed : float
        Vehicle speed ``v`` [m/s].
    wheelbase : float
        ``L_V`` [m].
    min_radius : float
        ``R_min`` [m], >= 0; 0 disables the regulation.
    min_speed : float
        ``v_min`` [m/s], > 0.

    Returns
    -------
    float
        ``v_k`` [m/s].

    References
    ----------
    S. Macenski et al., "Regulated pure pursuit for robot path tracking", Autonomous Robots
    47, 2023.
    """
    t = abs(math.tan(steer))
    if not min_radius > 0.0:
        return speed
    ratio = math.inf
    if t > 0.0:
        denominator = min_radius * t
        # NumPy's division by an underflowed 0 gives inf; a compiled one would raise.
        ratio = wheelbase / denominator if denominator != 0.0 else math.inf
    return _maximum(min_speed, speed * _minimum(1.0, ratio))


@njit(cache=True)
def step_many(
    model: int,
    poses: np.ndarray,
    steer: np.ndarray,
    speed: np.ndarray,
    wheelbase: float,
    dt: float,
    out: np.ndarray,
) -> None:
    """:func:`step` for every row of a batch: ``poses`` (n, 3), ``steer`` and ``speed`` (n,)
    [m, m, rad; rad; m/s] into ``out`` (n, 3). The public NumPy-facing functions of
    :mod:`utpp.vehicles.kinematic` call it, so the model is written once."""
    for i in range(poses.shape[0]):
        x, y, yaw = step(model, poses[i, 0], poses[i, 1], poses[i, 2], steer[i], speed[i],
                         wheelbase, dt)  # fmt: skip
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = yaw


@njit(cache=True)
def actuator_many(
    command: np.ndarray,
    previous: np.ndarray,
    dt: float,
    max_steer: float,
    max_rate: float,
    out: np.ndarray,
) -> None:
    """:func:`actuator_steering` for every entry of ``command`` and ``previous`` (n,) [rad]
    into ``out`` (n,)."""
    for i in range(command.shape[0]):
        out[i] = actuator_steering(command[i], previous[i], dt, max_steer, max_rate)


@njit(cache=True)
def regulated_speed_many(
    steer: np.ndarray,
    speed: float,
    wheelbase: float,
    min_radius: float,
    min_speed: float,
    out: np.ndarray,
) -> None:
    """:func:`regulated_speed` for every entry of ``steer`` (n,) [rad] into ``out`` (n,)
    [m/s]."""
    for i in range(steer.shape[0]):
        out[i] = regulated_speed(steer[i], speed, wheelbase, min_radius, min_speed)
