"""Pure pursuit on the kinematic bicycle model (paper, section C, eq. 18-23)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.compiled import controller_vector, lookahead_batch, steer_batch
from utpp.controllers.keys import CONTROLLER_KEYS, PURSUIT_KEYS
from utpp.controllers.registry import ExperimentSettings, register
from utpp.errors import ConfigError
from utpp.frames import as_poses
from utpp.kernels import codes
from utpp.roads.base import Road
from utpp.roads.keys import Key
from utpp.roads.table import build_table

__all__ = [
    "PHYSICAL_STEER_LIMIT",
    "PURSUIT_KEYS",
    "PurePursuit",
    "Steering",
    "compiled_steer",
    "pursuit_angle",
    "pursuit_from_experiment",
]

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


def pursuit_angle_around(
    pursuit: PurePursuit,
    road: Road,
    means: NDArray[np.float64],
    points: NDArray[np.float64],
    speed: float,
    station: ArrayLike | None,
    factor: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Unlimited pure-pursuit steering of points ``(..., n, 3)`` spread around mean poses
    ``(..., 3)`` (sigma points, Monte Carlo samples, band edges).

    The look-ahead distance (:meth:`PurePursuit.lookahead_distances`) and the road station are
    those of the mean pose, shared by its ``n`` points: a look-ahead distance that varied
    between sigma points would be amplified by UTPP's weights of about 1e6.
    """
    d = pursuit.lookahead_distances(road, means, speed, station, factor)
    if not np.isscalar(d):
        d = np.asarray(d)[..., None]
    shared = None if station is None else np.asarray(station, dtype=np.float64)[..., None]
    return pursuit_angle(road, points, d, pursuit.wheelbase, shared)


@dataclass(frozen=True)
class PurePursuit:
    """Pure-pursuit controller with look-ahead distance ``d_l = max(K_d v, d_min)`` (eq. 22).

    *Adaptive look-ahead (beyond the paper).* With any of the gains ``k_e``, ``k_sigma``,
    ``k_kappa`` non-zero, the look-ahead distance of each pose is

    ``d_l = clip(K_d v + k_e |e| + k_sigma sigma_lat + k_kappa |kappa|, d_min, d_max)``

    with ``e`` [m] the lateral offset of the pose from the road, ``sigma_lat`` [m] its lateral
    standard deviation (the pose covariance projected on the road normal,
    ``sqrt(n^T P_xy n)`` with ``n`` the road's left normal; 0 when no covariance is given) and
    ``kappa`` [1/m] the road curvature at the road point *nearest to the pose* (the station
    the simulator tracks), so that ``k_kappa [m^2] |kappa| [1/m]`` is a length. With the
    default gains (all 0) the law is the paper's ``max(K_d v, d_min)`` (``d_max`` only caps
    it), computed exactly as before.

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
    lateral_gain : float
        ``k_e`` [-], >= 0.
    sigma_gain : float
        ``k_sigma`` [-], >= 0.
    curvature_gain : float
        ``k_kappa`` [m^2], >= 0.
    max_lookahead : float
        ``d_max`` [m], >= ``d_min`` (default no cap).
    """

    type: ClassVar[str] = "pp"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["pp"]

    wheelbase: float = 1.0
    lookahead_gain: float = 1.0
    min_lookahead: float = 0.0
    max_steer: float | None = None
    lateral_gain: float = 0.0
    sigma_gain: float = 0.0
    curvature_gain: float = 0.0
    max_lookahead: float = math.inf

    def __post_init__(self) -> None:
        owner = type(self).__name__
        _check(owner, "wheelbase", self.wheelbase, lower=0.0, strict=True)
        _check(owner, "lookahead_gain", self.lookahead_gain, lower=0.0)
        _check(owner, "min_lookahead", self.min_lookahead, lower=0.0)
        for name in ("lateral_gain", "sigma_gain", "curvature_gain"):
            _check(owner, name, getattr(self, name), lower=0.0)
        if not (self.max_lookahead > 0.0 and self.max_lookahead >= self.min_lookahead):
            raise ValueError(
                f"{owner}.max_lookahead must be > 0 and >= min_lookahead "
                f"({self.min_lookahead}), got {self.max_lookahead!r}"
            )
        if self.max_steer is not None:
            _check(owner, "max_steer", self.max_steer, lower=0.0, strict=True)
            if self.max_steer >= math.pi / 2:
                raise ValueError(f"{owner}.max_steer must be < pi/2 rad, got {self.max_steer}")

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> PurePursuit:
        """Plain pure pursuit from the ``[controller]`` keys of :data:`PURSUIT_KEYS`
        (:func:`pursuit_from_experiment`); ``sigma_gain`` > 0 needs a filter's covariance.

        Raises
        ------
        ConfigError
            As :func:`pursuit_from_experiment`, or ``sigma_gain`` > 0 without
            ``settings.filtered``.
        """
        pursuit = pursuit_from_experiment(settings)
        sigma_gain = settings.controller["sigma_gain"]
        if sigma_gain > 0 and not settings.filtered:
            raise ConfigError(
                f"[controller] sigma_gain = {sigma_gain!r}: plain pp has no covariance; use "
                "[estimator] type = 'ukf' or a controller with a covariance (utpp, mc-pp, ci-pp)"
            )
        return pursuit

    def pack(self, ctrl: NDArray[np.float64]) -> None:
        """Write the PP law and :meth:`pack_pursuit`'s slots into the controller vector
        ``ctrl`` (:mod:`utpp.kernels.codes`); PP has no covariance of its own."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.PP)
        self.pack_pursuit(ctrl)

    def pack_pursuit(self, ctrl: NDArray[np.float64]) -> None:
        """Write the wheelbase [m], the look-ahead law (``K_d`` [s], ``d_min``, ``d_max``
        [m], ``k_e``, ``k_sigma`` [-], ``k_kappa`` [m^2], adaptive flag) and the steering
        limit [rad] into their slots of ``ctrl``, for every controller built on this law."""
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_GAIN] = self.lookahead_gain
        ctrl[codes.C_DMIN] = self.min_lookahead
        ctrl[codes.C_DMAX] = self.max_lookahead
        ctrl[codes.C_KE] = self.lateral_gain
        ctrl[codes.C_KSIGMA] = self.sigma_gain
        ctrl[codes.C_KKAPPA] = self.curvature_gain
        ctrl[codes.C_ADAPTIVE] = 1.0 if self.adaptive else 0.0
        ctrl[codes.C_LIMIT] = self.steer_limit

    @property
    def adaptive(self) -> bool:
        """Whether the look-ahead distance depends on the pose (any adaptive gain > 0)."""
        return bool(self.lateral_gain or self.sigma_gain or self.curvature_gain)

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the returned steering angle."""
        if self.max_steer is None:
            return PHYSICAL_STEER_LIMIT
        return min(self.max_steer, PHYSICAL_STEER_LIMIT)

    def lookahead_distance(self, speed: float) -> float:
        """``d_l = min(max(K_d v, d_min), d_max)`` [m] for the speed ``v`` [m/s] (the
        non-adaptive part of the law)."""
        d = min(max(self.lookahead_gain * float(speed), self.min_lookahead), self.max_lookahead)
        if not d > 0.0:
            raise ValueError(
                f"look-ahead distance must be > 0 m, got {d} (lookahead_gain * speed = "
                f"{self.lookahead_gain} * {speed}, min_lookahead = {self.min_lookahead})"
            )
        return d

    def lookahead_distances(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> float | NDArray[np.float64]:
        """The look-ahead distance [m] of each pose ``(..., 3)``, shape (...).

        The scalar :meth:`lookahead_distance` when the law is not :attr:`adaptive` (the
        paper's law, bit for bit); otherwise the adaptive law of the class docstring, with
        ``sigma_lat`` from the covariance factor ``factor`` ((3, 3) or (..., 3, 3); 0 when
        None).
        """
        if not self.adaptive:
            return self.lookahead_distance(speed)
        self.lookahead_distance(speed)  # the same validation of the base law

        q = as_poses(poses)
        ctrl, _ = controller_vector(self)
        f = np.zeros((3, 3)) if factor is None else np.asarray(factor, dtype=np.float64)
        st = None if station is None else np.asarray(station, dtype=np.float64)
        return lookahead_batch(build_table(road), ctrl, q, float(speed), st, f, factor is not None)

    def limit(self, angle: ArrayLike) -> NDArray[np.float64]:
        """Clip steering angles [rad] to :attr:`steer_limit`."""
        lim = self.steer_limit
        return np.clip(np.asarray(angle, dtype=np.float64), -lim, lim)

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        """Steering for each rear-axle pose ``(..., 3)`` at speed ``v`` [m/s].

        ``station`` [m] optionally gives the road stations of the poses (from
        :meth:`utpp.roads.Road.project`), where the road starts its searches. ``factor``
        (a covariance factor per pose, e.g. from a filter) only feeds the ``k_sigma`` term of
        the adaptive look-ahead; plain pure pursuit otherwise ignores the uncertainty.
        """
        return compiled_steer(self, road, poses, speed, station, factor)


class _LookaheadLaw(Protocol):
    def lookahead_distance(self, speed: float) -> float: ...


def compiled_steer(
    controller: object,
    road: Road,
    poses: ArrayLike,
    speed: float,
    station: ArrayLike | None,
    factor: ArrayLike | None,
    own: bool = False,
    normals: ArrayLike | None = None,
) -> Steering:
    """Steer a batch of poses with the compiled law of ``controller``
    (:func:`utpp.kernels.control.steer`).

    ``factor`` (3, 3) or (..., 3, 3) is the pose covariance factor; None: the controller's
    own covariance when ``own`` (UTPP, MC-PP, CI-PP), else none (PP's ``k_sigma`` term then
    sees no covariance).
    """

    q = as_poses(poses)
    if not (isinstance(speed, int | float | np.floating) and math.isfinite(speed)):
        raise ValueError(f"speed must be a finite number [m/s], got {speed!r}")
    ctrl, own_factor = controller_vector(controller)
    if factor is None:
        f, has = own_factor, own
    else:
        f = np.asarray(factor, dtype=np.float64)
        if f.shape[-2:] != (3, 3) or not np.all(np.isfinite(f)):
            raise ValueError(
                f"factor must be finite with shape (3, 3) or (..., 3, 3), got {f.shape}"
            )
        has = True
    if int(ctrl[codes.C_TYPE]) not in codes.NO_LOOKAHEAD:
        # a pursuit law's controller is a PurePursuit or holds one as ``pursuit``
        law = cast(_LookaheadLaw, getattr(controller, "pursuit", controller))
        law.lookahead_distance(speed)  # d_l > 0
    st = None if station is None else np.asarray(station, dtype=np.float64)
    angle, fallback = steer_batch(build_table(road), ctrl, q, float(speed), st, f, has, normals)
    return Steering(angle, fallback)


def _check(owner: str, name: str, value: float, *, lower: float, strict: bool = False) -> None:
    ok = math.isfinite(value) and (value > lower if strict else value >= lower)
    if not ok:
        op = ">" if strict else ">="
        raise ValueError(f"{owner}.{name} must be a finite number {op} {lower}, got {value!r}")


def pursuit_from_experiment(settings: ExperimentSettings) -> PurePursuit:
    """The look-ahead law of an experiment: ``[vehicle] wheelbase`` and ``max_steer_deg``
    with the ``[controller]`` keys of :data:`PURSUIT_KEYS`.

    Raises
    ------
    ConfigError
        ``lookahead_gain * speed`` and ``min_lookahead`` both 0 (no look-ahead distance).
    """
    c, v = settings.controller, settings.vehicle
    pursuit = PurePursuit(
        wheelbase=v["wheelbase"],
        lookahead_gain=c["lookahead_gain"],
        min_lookahead=c["min_lookahead"],
        max_steer=settings.steer_limit,
        lateral_gain=c["lateral_gain"],
        sigma_gain=c["sigma_gain"],
        curvature_gain=c["curvature_gain"],
        max_lookahead=c["max_lookahead"],
    )
    if pursuit.lookahead_gain * v["speed"] <= 0 and pursuit.min_lookahead <= 0:
        raise ConfigError(
            "[controller] lookahead_gain * [vehicle] speed and min_lookahead are both 0: "
            "the look-ahead distance must be > 0"
        )
    return pursuit


register(PurePursuit)
