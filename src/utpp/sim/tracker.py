"""A path tracker for a real control loop: one steering command per call.

:class:`Tracker` is what a ROS 2 node, a CARLA client or any vehicle's own loop calls every
cycle: it keeps the road station (the local search of the next call starts there), the
previous steering angle (for the rate limit) and the controller's random stream (MC-PP)
between calls, and runs the same compiled steering law as :func:`utpp.sim.simulate`
(:func:`utpp.kernels.control.steer`).

Example
-------
>>> tracker = Tracker.from_config("examples/curves_utpp.toml")     # doctest: +SKIP
>>> while running:                                                  # doctest: +SKIP
...     pose = localization()            # rear axle (x, y, yaw) [m, m, rad]
...     delta = tracker.steer(pose, speed=odometry_speed())
...     send_steering(delta)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.compiled import controller_vector
from utpp.controllers.python import PythonController
from utpp.errors import ConfigError, ParameterError
from utpp.kernels import codes
from utpp.kernels import control as kc
from utpp.kernels import vehicle as kv
from utpp.kernels.loop import CONTROLLER
from utpp.kernels.rng import fill_row
from utpp.kernels.road import RoadTable, project
from utpp.roads.base import Road
from utpp.roads.keys import (
    MAX_COORDINATE,
    MAX_SPEED,
    PERIOD,
    SPEED,
    coordinate,
    covariance_problem,
)
from utpp.roads.table import build_table
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.experiment import build_experiment
from utpp.uncertainty.unscented import sqrt_covariance
from utpp.vehicles.kinematic import MAX_DELAY, Actuator

__all__ = ["Tracker"]

_LQR = int(codes.ControlLaw.LQR)


@njit(cache=True)
def _tracker_step(tab, ctrl, x, y, yaw, hint, speed, factor, has_factor, z, limits, state, k):
    """Project from ``hint``, steer, apply the actuator ``(active, max_steer, max_rate, dt,
    time constant, dead time [periods])`` at call ``k``; writes ``state = (station,
    applied, command, fallback, ring of the dead time...)``."""
    s0 = project(tab, x, y, hint)
    if int(ctrl[kc.C_TYPE]) == _LQR:
        z[0, 0] = state[1]  # LQR's heading-error rate: the steering on the wheels
    command, fb = kc.steer(tab, ctrl, x, y, yaw, s0, speed, factor, has_factor, z)
    applied = command
    if limits[0] != 0.0:
        target = command
        if limits[5] > 0.0:
            target = kv.delayed(state[4:], int(limits[5]), k, command)
        applied = kv.lagged_steering(target, state[1], limits[3], limits[1], limits[2], limits[4])
    state[0], state[1], state[2], state[3] = s0, applied, command, 1.0 if fb else 0.0
    return applied


@njit(cache=True)
def _tracker_steps(tab, ctrl, poses, speeds, factors, has_factor, seed, first, limits, state, out):
    """:func:`_tracker_step` for each pose in turn, as consecutive calls of
    :meth:`Tracker.steer` from call number ``first``; ``out[i]`` the state after pose ``i``."""
    samples = max(int(ctrl[kc.C_SAMPLES]), 1)
    z_flat = np.zeros(3 * samples)
    z = z_flat.reshape(samples, 3)
    for i in range(poses.shape[0]):
        if ctrl[kc.C_SAMPLES] > 0:
            fill_row(seed, 0, first + i, CONTROLLER, z_flat)
        _tracker_step(
            tab, ctrl, poses[i, 0], poses[i, 1], poses[i, 2], state[0], speeds[i], factors[i],
            has_factor, z, limits, state, first + i,
        )  # fmt: skip
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = state[0], state[1], state[2], state[3]


class Tracker:
    """Steering for one vehicle, one pose per call, with state kept between calls.

    Parameters
    ----------
    road : Road
        :class:`~utpp.roads.Line`, :class:`~utpp.roads.Circle` or
        :class:`~utpp.roads.curve.CurveRoad`.
    controller : PurePursuit, UnscentedPurePursuit, MonteCarloPurePursuit,
        ConfidencePurePursuit or Stanley
    speed : float
        Speed [m/s] of the look-ahead law when :meth:`steer` is called without one.
    dt : float
        Control period [s] (the steering-rate limit allows ``max_steer_rate * dt`` per call).
    actuator : Actuator, optional
        Applied after the controller: the steering's dead time and lag, then its angle and
        rate limits (the speed settings of the Actuator are the vehicle's, not read here).
    seed : int
        Seed of MC-PP's samples (call ``k`` draws ``(seed, 0, k, 1, ...)`` as run 0 of
        :func:`utpp.sim.simulate`).
    start_pose : array_like, optional
        The pose ``(x, y, yaw)`` the experiment starts from (:attr:`start_pose`).
    """

    def __init__(
        self,
        road: Road,
        controller: object,
        *,
        speed: float = 1.0,
        dt: float = 0.1,
        actuator: Actuator | None = None,
        seed: int = 0,
        start_pose: ArrayLike | None = None,
    ) -> None:
        for name, value in (("speed", speed), ("dt", dt)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParameterError(f"Tracker.{name} must be a finite number > 0, got {value!r}")
        if speed > MAX_SPEED:
            raise ParameterError(f"Tracker.speed = {speed!r}: {_speed_problem(speed)}")
        if PERIOD(dt) is not None:
            raise ParameterError(f"Tracker.dt = {dt!r}: {PERIOD(dt)}")
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ParameterError(f"Tracker.seed must be an integer in [0, 2**63), got {seed!r}")
        if actuator is not None and not isinstance(actuator, Actuator):
            raise ParameterError(f"Tracker.actuator must be an Actuator, got {actuator!r}")
        self.road = road
        self.controller = controller
        self.speed = float(speed)
        self.dt = float(dt)
        self.actuator = actuator
        self.seed = int(seed)
        self._table: RoadTable = build_table(road)
        if isinstance(controller, PythonController):
            raise ParameterError(
                f"Tracker: [controller] type = {controller.type!r} steers from Python (call its "
                "class yourself); Tracker steers the compiled controllers"
            )
        self._ctrl, self._own = controller_vector(controller)
        self._has_own = self._ctrl[kc.C_TYPE] in (
            kc.ControlLaw.UTPP,
            kc.ControlLaw.UTPP_SECOND_ORDER,
            kc.ControlLaw.MCPP,
            kc.ControlLaw.CIPP,
        )
        samples = max(int(self._ctrl[kc.C_SAMPLES]), 1)
        self._z_flat = np.zeros(3 * samples)
        self._z = self._z_flat.reshape(samples, 3)
        limits = np.zeros(6)
        if actuator is not None:
            limits[0] = 1.0
            limits[1] = math.inf if actuator.max_steer is None else actuator.max_steer
            limits[2] = math.inf if actuator.max_steer_rate is None else actuator.max_steer_rate
            limits[4] = actuator.steer_time_constant
            limits[5] = actuator.delay_periods(self.dt)[0]
        limits[3] = self.dt
        self._limits = limits
        if int(self._ctrl[kc.C_TYPE]) not in codes.NO_LOOKAHEAD:
            pursuit: Any = getattr(controller, "pursuit", controller)
            pursuit.lookahead_distance(self.speed)
        self._start = None if start_pose is None else _pose(start_pose, "start_pose")
        self._state = np.zeros(4 + MAX_DELAY)
        table = self._table
        self._end = math.inf if table.closed else float(table.length) - 1e-9
        self.reset()

    @classmethod
    def from_config(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> Tracker:
        """Road, controller, speed, period, actuator limits and start pose of an experiment
        file (``overrides``: dotted keys, as ``utpp compare``'s specs)."""

        config = load_config(path)
        if overrides:
            config = apply_overrides(config, overrides)
        e = build_experiment(config)
        if e.loop_only_key is not None:
            raise ConfigError(
                f"{e.loop_only_key}: Tracker steers the pose and speed it is given, one call at "
                "a time, and keeps neither a speed profile nor a localization delay (use "
                "utpp.sim.simulate or the Gymnasium environment)"
            )
        return cls(
            e.road,
            e.controller,
            speed=e.vehicle.speed,
            dt=e.dt,
            actuator=e.actuator,
            seed=e.seed,
            start_pose=e.start,
        )

    @property
    def start_pose(self) -> tuple[float, float, float]:
        """The experiment's start pose ``(x, y, yaw)`` [m, m, rad]."""
        if self._start is None:
            raise ParameterError("this Tracker was built without a start_pose")
        return self._start

    @property
    def station(self) -> float:
        """Road station [m] of the last pose (NaN before the first call)."""
        return float(self._state[0])

    @property
    def at_end(self) -> bool:
        """Whether the last pose projects onto the end of an open road or beyond it (its
        station is at least the road's length; always False on a loop and on a line).
        Past the end the tracker keeps steering toward the road's end tangent: stop the
        vehicle, or switch to the next road, when this turns True."""
        return bool(self._state[0] >= self._end)

    @property
    def last_fallback(self) -> bool:
        """Whether the last command used the look-ahead fallback."""
        return bool(self._state[3])

    @property
    def last_command(self) -> float:
        """The controller's command [rad] of the last call, before the actuator limits."""
        return float(self._state[2])

    def reset(self) -> None:
        """Forget the station, the previous steering (0: wheels straight), the commands in
        the dead time (0) and the step count, as at the start of a run."""
        self._state[:] = 0.0
        self._state[0] = np.nan
        self._calls = 0

    def steer(
        self, pose: ArrayLike, speed: float | None = None, covariance: ArrayLike | None = None
    ) -> float:
        """The steering angle [rad] for one rear-axle pose ``(x, y, yaw)`` [m, m, rad].

        Parameters
        ----------
        pose : array_like, shape (3,)
            ``x``, ``y`` within ``[-1e7, 1e7]`` m and a finite ``yaw``, the ranges of an
            experiment file (:mod:`utpp.roads.keys`).
        speed : float, optional
            Current speed [m/s] for the look-ahead law (default :attr:`speed`), in
            ``(0, 1000]``.
        covariance : array_like, shape (3, 3), optional
            The pose covariance [m^2, m^2, rad^2] (for instance from the vehicle's filter);
            default the controller's own (UTPP, MC-PP, CI-PP). Finite, symmetric, positive
            semidefinite, variances at most 1e14 m^2 and (2 pi)^2 rad^2.

        Raises
        ------
        ParameterError
            A ValueError naming the argument and the value outside its range; nothing is
            kept from a refused call.

        Past the end of an open road the command steers toward the end tangent and
        :attr:`at_end` turns True.
        """
        x, y, yaw = _pose(pose, "pose")
        v = self.speed if speed is None else speed
        if not (isinstance(v, int | float | np.floating) and 0.0 < v <= MAX_SPEED):
            raise ParameterError(f"speed = {speed!r}: {_speed_problem(v)}")
        if covariance is None:
            factor, has = self._own, self._has_own
        else:
            factor, has = sqrt_covariance(covariance, "covariance"), True
            problem = covariance_problem(covariance)
            if problem is not None:
                raise ParameterError(f"covariance: {problem}")
        if self._ctrl[kc.C_SAMPLES] > 0:
            fill_row(self.seed, 0, self._calls, CONTROLLER, self._z_flat)
        k = self._calls
        self._calls += 1
        return _tracker_step(
            self._table, self._ctrl, x, y, yaw, self._state[0], float(v), factor, has,
            self._z, self._limits, self._state, k,
        )  # fmt: skip

    def steer_sequence(
        self,
        poses: ArrayLike,
        speeds: ArrayLike,
        factors: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """:meth:`steer` for each of a sequence of poses in turn, in one compiled call.

        The result is that of calling :meth:`steer` once per pose (the station of each call
        searched from the previous one's, MC-PP's draws of the same call numbers), with the
        covariance given by its lower-triangular factor.

        Parameters
        ----------
        poses : array_like, shape (n, 3)
            Rear-axle poses ``(x, y, yaw)`` [m, m, rad], in the ranges of :meth:`steer`.
        speeds : array_like, shape (n,)
            Speed [m/s] of each call, in ``[0, 1000]``; the look-ahead distance of the
            smallest must be > 0.
        factors : array_like, shape (n, 3, 3), optional
            Lower-triangular factors ``S`` (``S S^T`` the pose covariance [m^2, m^2, rad^2],
            :func:`utpp.uncertainty.unscented.sqrt_covariance`); default the controller's own.

        Returns
        -------
        ndarray, shape (n, 4)
            Per pose: the station [m], the applied steering [rad] (after the actuator
            limits), the controller's command [rad] and the fallback flag (0 or 1).

        Raises
        ------
        ParameterError
            A pose, speed or factor outside its range; nothing is kept from a refused call.
        """
        q = np.ascontiguousarray(poses, dtype=np.float64)
        n = q.shape[0] if q.ndim == 2 else -1
        if q.ndim != 2 or q.shape[1] != 3:
            raise ParameterError(f"poses must have shape (n, 3), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ParameterError(f"poses must be finite; pose {_first_bad(np.isfinite(q))} is not")
        if not np.all(np.abs(q[:, :2]) <= MAX_COORDINATE):
            i = _first_bad(np.abs(q[:, :2]) <= MAX_COORDINATE)
            raise ParameterError(f"pose {i} = {q[i].tolist()}: {coordinate(1e300)}")
        v = np.ascontiguousarray(speeds, dtype=np.float64)
        if v.shape != (n,):
            raise ParameterError(f"speeds must have shape ({n},), got {v.shape}")
        ok = (v >= 0.0) & (v <= MAX_SPEED)
        if not np.all(ok):
            i = _first_bad(ok)
            raise ParameterError(f"speed {i} = {v[i]!r}: must be in [0, {MAX_SPEED:g}] m/s")
        if n and int(self._ctrl[kc.C_TYPE]) not in codes.NO_LOOKAHEAD:  # as __init__'s
            pursuit: Any = getattr(self.controller, "pursuit", self.controller)
            pursuit.lookahead_distance(float(v.min()))
        if factors is None:
            f = np.ascontiguousarray(np.broadcast_to(self._own, (n, 3, 3)))
            has = self._has_own
        else:
            f = np.ascontiguousarray(factors, dtype=np.float64)
            if f.shape != (n, 3, 3):
                raise ParameterError(f"factors must have shape ({n}, 3, 3), got {f.shape}")
            if not np.all(np.isfinite(f)):
                raise ParameterError(
                    f"factors must be finite; factor {_first_bad(np.isfinite(f))} is not"
                )
            has = True
        out = np.empty((n, 4))
        if n:
            _tracker_steps(
                self._table, self._ctrl, q, v, f, has, self.seed, self._calls, self._limits,
                self._state, out,
            )  # fmt: skip
            self._calls += n
        return out


def _first_bad(ok: NDArray[np.bool_]) -> int:
    """The first row of ``ok`` (n, ...) that is not all True."""
    return int(np.argmax(~ok.reshape(ok.shape[0], -1).all(axis=1)))


def _speed_problem(v: object) -> str:
    """What a refused speed must be (:data:`utpp.roads.keys.SPEED`)."""
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating):
        return "must be a number [m/s]"
    return SPEED(float(v)) or "must be a finite number > 0 m/s"


def _pose(value: ArrayLike, name: str) -> tuple[float, float, float]:
    try:
        items: Any = value  # any three numbers; what is not is refused just below
        x, y, yaw = (float(v) for v in items)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be three numbers (x, y, yaw), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise ParameterError(f"{name} must be finite, got {(x, y, yaw)!r}")
    if not (abs(x) <= MAX_COORDINATE and abs(y) <= MAX_COORDINATE):
        axis, value = ("x", x) if coordinate(x) else ("y", y)
        raise ParameterError(f"{name} {axis} = {value!r}: {coordinate(value)}")
    return x, y, yaw
