"""NumPy oracle of the steering laws: utpp's former implementation, kept to test the compiled
kernels (:mod:`utpp.kernels.control`) against.

The controllers' parameters come from the library's own validated dataclasses; only the
steering itself is computed here, in NumPy, on the oracle roads (:mod:`oracle.numpy_roads`):
PP (eq. 18-23) with the adaptive look-ahead law, UTPP (eq. 3-5, 38-39), MC-PP, CI-PP and
Stanley, each exactly as utpp computed it before the compiled loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
from utpp.controllers.pure_pursuit import PurePursuit
from utpp.controllers.trackers import LqrSteering, RearWheelFeedback, lqr_gains
from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit
from utpp.frames import as_poses, wrap_angle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Steering:
    angle: FloatArray
    fallback: NDArray[np.bool_]


def pursuit_angle(road, poses, distance, wheelbase, station=None):
    """``arctan(2 y_e L_V / d_l^2)``; ``|q|^2`` instead of ``d_l^2`` at the fallback."""
    look = road.lookahead(poses, distance, station)
    d = np.asarray(distance, dtype=np.float64)
    x, y = look.point[..., 0], look.point[..., 1]
    r2 = np.where(look.fallback, x * x + y * y, d * d)
    return np.arctan(2.0 * wheelbase * y / r2), look.fallback


def _curvature(road, station):
    s = np.asarray(station, dtype=np.float64)
    curve = getattr(road, "curve", None)
    if curve is not None:
        if curve.closed:
            s = np.mod(s, float(curve.length))
        return np.asarray(curve.curvature(s), dtype=np.float64)
    radius = getattr(road, "radius", None)
    if radius is not None:
        return np.full(s.shape, road.sense / float(radius))
    return np.zeros(s.shape)


def _lateral_std(road, q, factor, station):
    psi = road.heading_at(q[..., :2], station)
    n = np.stack((-np.sin(psi), np.cos(psi)), axis=-1)
    proj = np.einsum("...ij,...i->...j", np.asarray(factor)[..., :2, :], n)
    return np.sqrt(np.sum(proj * proj, axis=-1))


def distances(pp: PurePursuit, road, poses, speed, station=None, factor=None):
    """The look-ahead law: ``min(max(K_d v, d_min), d_max)`` or the adaptive law."""
    if not pp.adaptive:
        return pp.lookahead_distance(speed)
    q = as_poses(poses)
    if station is None:
        station = road.project(q[..., :2])
    d = np.full(q.shape[:-1], pp.lookahead_gain * float(speed))
    if pp.lateral_gain:
        d = d + pp.lateral_gain * np.abs(road.lateral_offset(q[..., :2], station))
    if pp.sigma_gain and factor is not None:
        d = d + pp.sigma_gain * _lateral_std(road, q, factor, station)
    if pp.curvature_gain:
        d = d + pp.curvature_gain * np.abs(_curvature(road, station))
    return np.clip(d, pp.min_lookahead, pp.max_lookahead)


def _around(pp, road, means, points, speed, station, factor):
    """PP angles of points ``(..., n, 3)`` around means, sharing the mean's d_l and station."""
    d = distances(pp, road, means, speed, station, factor)
    if not np.isscalar(d):
        d = np.asarray(d)[..., None]
    shared = None if station is None else np.asarray(station, dtype=np.float64)[..., None]
    return pursuit_angle(road, points, d, pp.wheelbase, shared)


@dataclass(frozen=True)
class OracleController:
    """A library controller's parameters with the NumPy steering of this module."""

    controller: object

    def steer(
        self, road, poses, speed, station=None, factor=None, *, rng=None, normals=None, applied=0.0
    ):
        c = self.controller
        q = as_poses(poses)
        if isinstance(c, RearWheelFeedback | LqrSteering):
            return _error_model(c, road, q, float(speed), station, applied)
        if isinstance(c, Stanley):
            yaw = q[..., 2]
            front = q[..., :2] + c.wheelbase * np.stack((np.cos(yaw), np.sin(yaw)), axis=-1)
            e_f = road.lateral_offset(front)
            psi_e = wrap_angle(road.heading_at(front) - yaw)
            angle = psi_e + np.arctan(c.gain * -e_f / (c.softening + float(speed)))
            lim = c.steer_limit
            return Steering(np.clip(angle, -lim, lim), np.zeros(np.shape(angle), dtype=bool))
        if isinstance(c, PurePursuit):
            d = distances(c, road, q, speed, station, factor)
            angle, fallback = pursuit_angle(road, q, d, c.wheelbase, station)
            return Steering(c.limit(angle), fallback)
        pp = c.pursuit
        s = c.covariance.factor if factor is None else np.asarray(factor, dtype=np.float64)
        if isinstance(c, UnscentedPurePursuit):
            if station is None:
                station = road.project(q[..., :2])
            points = c.sigma_points.points(q, s)
            angles, fallback = _around(pp, road, q, points, speed, station, s)
            return Steering(pp.limit(c.sigma_points.mean(angles)), np.any(fallback, axis=-1))
        if isinstance(c, MonteCarloPurePursuit):
            z = np.asarray(normals, dtype=np.float64)
            points = q[..., None, :] + z @ np.swapaxes(s, -1, -2)
            angles, fallback = _around(pp, road, q, points, speed, station, s)
            first = angles[..., :1]
            mean = first[..., 0] + np.mean(angles - first, axis=-1)
            return Steering(pp.limit(mean), np.any(fallback, axis=-1))
        if isinstance(c, ConfidencePurePursuit):
            psi = road.heading_at(q[..., :2], station)
            n = np.stack((-np.sin(psi), np.cos(psi)), axis=-1)
            proj = np.einsum("...ij,...i->...j", s[..., :2, :], n)
            h = c.quantile * np.sqrt(np.sum(proj * proj, axis=-1))
            move = h[..., None] * n
            xy, yaw = q[..., :2], q[..., 2:]
            shifted = np.stack(
                (np.concatenate((xy - move, yaw), -1), np.concatenate((xy + move, yaw), -1)),
                axis=-2,
            )
            angles, fallback = _around(pp, road, q, shifted, speed, station, s)
            mean = 0.5 * (angles[..., 0] + angles[..., 1])
            return Steering(pp.limit(mean), np.any(fallback, axis=-1))
        raise TypeError(c)


def _error_model(c, road, q, v, station, applied):
    """Rear-wheel feedback (Samson) and LQR steering on the path errors at the nearest road
    point: ``e`` (left positive), ``theta_e = wrap(yaw - psi_r)``, ``kappa``."""
    if station is None:
        station = road.project(q[..., :2])
    e = road.lateral_offset(q[..., :2], station)
    theta = wrap_angle(q[..., 2] - road.heading_at(q[..., :2], station))
    kappa = road.curvature_at(station)
    scale = 1.0 - kappa * e
    ok = scale > 0
    feed = np.where(ok, v * kappa * np.cos(theta) / np.where(ok, scale, 1.0), 0.0)
    big_l = c.wheelbase
    if isinstance(c, RearWheelFeedback):
        sinc = np.sinc(theta / np.pi)  # sin(theta) / theta, 1 at 0
        omega = feed - c.heading_gain * abs(v) * theta - c.lateral_gain * v * sinc * e
        angle = np.arctan(big_l * omega / v) if v != 0 else np.zeros_like(e)
    else:
        k = np.array(c.gains if v == c.speed else lqr_gains(v, c.dt, big_l, c.q, c.r))
        x = np.stack((e, v * np.sin(theta), theta, v * np.tan(applied) / big_l - feed), -1)
        angle = np.arctan(big_l * kappa) + wrap_angle(-(x @ k))
    lim = c.steer_limit
    return Steering(np.clip(angle, -lim, lim), ~ok)


def oracle_controller(controller: object) -> OracleController:
    """The NumPy twin of a library controller."""
    return OracleController(controller)


def is_monte_carlo(controller: object) -> bool:
    return isinstance(getattr(controller, "controller", None), MonteCarloPurePursuit)


def samples_of(controller: object) -> int:
    return controller.controller.samples  # type: ignore[attr-defined]


__all__ = ["OracleController", "distances", "oracle_controller", "pursuit_angle"]
