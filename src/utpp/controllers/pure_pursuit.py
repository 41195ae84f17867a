"""Pure pursuit on the kinematic bicycle model (paper, section C, eq. 18-23)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.frames import as_poses
from utpp.roads.base import Road

__all__ = ["PHYSICAL_STEER_LIMIT", "PurePursuit", "Steering", "pursuit_angle"]

PHYSICAL_STEER_LIMIT = math.radians(89.0)
"""Bound [rad] on every returned steering angle. The bicycle model's ``tan(delta)`` is undefined
at 90 degrees; a UT average (weights near -1e6) can land beyond it in degenerate cases."""


@dataclass(frozen=True)
class Steering:
    """Steering commands for a batch of poses.

    Attributes
    ----------
    angle : ndarray, shape (...)
        Steering angle ``delta`` [rad], positive to the left, within the steering limit.
    fallback : ndarray of bool, shape (...)
        True where the look-ahead circle missed the road (for UTPP: at any sigma point) and
        the nearest-road-point fallback of :class:`utpp.roads.Lookahead` was used.
    """

    angle: NDArray[np.float64]
    fallback: NDArray[np.bool_]


def pursuit_angle(
    road: Road,
    poses: ArrayLike,
    distance: ArrayLike,
    wheelbase: float,
    station: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Unlimited pure-pursuit steering of each pose: ``delta = arctan(2 y_e L_V / d_l^2)``.

    ``y_e`` is the lateral coordinate of the look-ahead point in the vehicle frame (eq. 18);
    the arc through it has radius ``R = d_l^2 / (2 y_e)`` (eq. 21) and the bicycle steers
    ``arctan(L_V / R)`` (eq. 23). Where the fallback target is used, ``d_l^2`` is replaced by
    its squared distance ``|q|^2``, the same arc-through-the-target rule.

    Parameters
    ----------
    road : Road
        The road to track.
    poses : array_like, shape (..., 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
    distance : array_like
        Look-ahead distance ``d_l`` [m], broadcast against ``poses[..., 0]``.
    wheelbase : float
        ``L_V`` [m].
    station : array_like, optional
        Road station [m] to start the road's searches from (see :class:`utpp.roads.Road`).

    Returns
    -------
    angle : ndarray, shape (...)
        [rad], in ``(-pi/2, pi/2)``.
    fallback : ndarray of bool, shape (...)

    References
    ----------
    Paper eq. 18-23.
    """
    look = road.lookahead(poses, distance, station)
    d = np.asarray(distance, dtype=np.float64)
    x, y = look.point[..., 0], look.point[..., 1]
    r2 = np.where(look.fallback, x * x + y * y, d * d)
    return np.arctan(2.0 * wheelbase * y / r2), look.fallback


@dataclass(frozen=True)
class PurePursuit:
    """Pure-pursuit controller with look-ahead distance ``d_l = max(K_d v, d_min)`` (eq. 22).

    Parameters
    ----------
    wheelbase : float
        ``L_V`` [m], > 0.
    lookahead_gain : float
        ``K_d`` [s], >= 0 (the paper: 1 s).
    min_lookahead : float
        ``d_min`` [m], >= 0; ``d_l`` must come out > 0.
    max_steer : float or None
        Steering limit [rad] in ``(0, pi/2)``; None applies only the physical bound
        :data:`PHYSICAL_STEER_LIMIT`.
    """

    wheelbase: float = 1.0
    lookahead_gain: float = 1.0
    min_lookahead: float = 0.0
    max_steer: float | None = None

    def __post_init__(self) -> None:
        _check(type(self).__name__, "wheelbase", self.wheelbase, lower=0.0, strict=True)
        _check(type(self).__name__, "lookahead_gain", self.lookahead_gain, lower=0.0)
        _check(type(self).__name__, "min_lookahead", self.min_lookahead, lower=0.0)
        if self.max_steer is not None:
            _check(type(self).__name__, "max_steer", self.max_steer, lower=0.0, strict=True)
            if self.max_steer >= math.pi / 2:
                raise ValueError(
                    f"{type(self).__name__}.max_steer must be < pi/2 rad, got {self.max_steer}"
                )

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the returned steering angle."""
        if self.max_steer is None:
            return PHYSICAL_STEER_LIMIT
        return min(self.max_steer, PHYSICAL_STEER_LIMIT)

    def lookahead_distance(self, speed: float) -> float:
        """``d_l = max(K_d v, d_min)`` [m] for the speed ``v`` [m/s]."""
        d = max(self.lookahead_gain * float(speed), self.min_lookahead)
        if not d > 0.0:
            raise ValueError(
                f"look-ahead distance must be > 0 m, got {d} (lookahead_gain * speed = "
                f"{self.lookahead_gain} * {speed}, min_lookahead = {self.min_lookahead})"
            )
        return d

    def limit(self, angle: ArrayLike) -> NDArray[np.float64]:
        """Clip steering angles [rad] to :attr:`steer_limit`."""
        lim = self.steer_limit
        return np.clip(np.asarray(angle, dtype=np.float64), -lim, lim)

    def steer(
        self, road: Road, poses: ArrayLike, speed: float, station: ArrayLike | None = None
    ) -> Steering:
        """Steering for each rear-axle pose ``(..., 3)`` at speed ``v`` [m/s].

        ``station`` [m] optionally gives the road stations of the poses (from
        :meth:`utpp.roads.Road.project`), where the road starts its searches.
        """
        q = as_poses(poses)
        d = self.lookahead_distance(speed)
        angle, fallback = pursuit_angle(road, q, d, self.wheelbase, station)
        return Steering(self.limit(angle), fallback)


def _check(owner: str, name: str, value: float, *, lower: float, strict: bool = False) -> None:
    ok = math.isfinite(value) and (value > lower if strict else value >= lower)
    if not ok:
        op = ">" if strict else ">="
        raise ValueError(f"{owner}.{name} must be a finite number {op} {lower}, got {value!r}")
