"""Uncertainty-aware baselines for UTPP: Monte Carlo pure pursuit, confidence-band pure
pursuit and the Stanley controller.

All three steer a batch of rear-axle poses ``(..., 3)`` and return a
:class:`~utpp.controllers.pure_pursuit.Steering`, like :class:`PurePursuit` and
:class:`~utpp.controllers.ut_pure_pursuit.UnscentedPurePursuit`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.keys import CONTROLLER_KEYS
from utpp.controllers.pure_pursuit import (
    PHYSICAL_STEER_LIMIT,
    PurePursuit,
    Steering,
    compiled_steer,
    pursuit_angle_around,
    pursuit_from_experiment,
)
from utpp.controllers.registry import ExperimentSettings, register
from utpp.errors import ConfigError, ParameterError
from utpp.frames import as_poses, wrap_angle
from utpp.kernels import codes
from utpp.roads.base import Road
from utpp.roads.keys import Key
from utpp.uncertainty.unscented import PoseCovariance

__all__ = ["ConfidencePurePursuit", "MonteCarloPurePursuit", "Stanley"]


def _factor(covariance: PoseCovariance, factor: ArrayLike | None) -> NDArray[np.float64]:
    """The controller's own covariance factor, or a per-pose one ``(3, 3)``/``(..., 3, 3)``."""
    if factor is None:
        return covariance.factor
    s = np.asarray(factor, dtype=np.float64)
    if s.ndim < 2 or s.shape[-2:] != (3, 3):
        raise ValueError(f"factor must have shape (3, 3) or (..., 3, 3), got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("factor must be finite")
    return s


def _check_types(owner: str, pursuit: object, covariance: object) -> None:
    if not isinstance(pursuit, PurePursuit):
        raise ValueError(f"{owner}.pursuit must be a PurePursuit, got {pursuit!r}")
    if not isinstance(covariance, PoseCovariance):
        raise ValueError(f"{owner}.covariance must be a PoseCovariance, got {covariance!r}")


@dataclass(frozen=True)
class MonteCarloPurePursuit:
    """Monte Carlo expectation of the pure-pursuit steering over the pose uncertainty.

    For each pose ``X`` with covariance ``Sigma = S S^T``, ``K`` samples
    ``X_k = X + S z_k``, ``z_k ~ N(0, I_3)``, are drawn, the *unlimited* pure-pursuit steering
    ``g(X_k)`` (paper eq. 23) is computed at each and the sample mean
    ``(1 / K) sum_k g(X_k)`` is limited afterwards, as UTPP limits its weighted mean. This is
    the sampling-based estimate of the same expectation ``E[g(X)]`` that UTPP approximates
    with 7 sigma points; its standard error is ``std(g) / sqrt(K)``.

    Parameters
    ----------
    pursuit : PurePursuit
        Wheelbase, look-ahead law and steering limit.
    covariance : PoseCovariance
        Pose covariance ``Sigma`` [m, m, rad] (paper eq. 3).
    samples : int
        Number of samples ``K`` per pose, >= 1.

    References
    ----------
    Paper eq. 3, 23, 38-39 (the expectation UTPP approximates).
    """

    type: ClassVar[str] = "mc-pp"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["mc-pp"]

    pursuit: PurePursuit = field(default_factory=PurePursuit)
    covariance: PoseCovariance = field(default_factory=PoseCovariance.zero)
    samples: int = 1000

    def __post_init__(self) -> None:
        _check_types(type(self).__name__, self.pursuit, self.covariance)
        k = self.samples
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"MonteCarloPurePursuit.samples must be an integer >= 1, got {k!r}")
        object.__setattr__(self, "samples", int(k))

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> MonteCarloPurePursuit:
        """MC-PP of the experiment's look-ahead law, its covariance and ``samples``."""
        pursuit = pursuit_from_experiment(settings)
        return cls(pursuit, settings.covariance, settings.controller["samples"])

    def pack(self, ctrl: NDArray[np.float64]) -> NDArray[np.float64]:
        """Write the MC-PP law, ``K`` and the look-ahead law into ``ctrl``; returns the
        covariance factor (3, 3)."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.MCPP)
        ctrl[codes.C_SAMPLES] = self.samples
        self.pursuit.pack_pursuit(ctrl)
        return self.covariance.factor

    def sample_angles(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
        *,
        rng: np.random.Generator | None = None,
        normals: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Unlimited pure-pursuit steering at ``K`` sampled poses around each pose.

        Parameters
        ----------
        road : Road
        poses : array_like, shape (..., 3)
            Mean rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        speed : float
            Vehicle speed [m/s] for the look-ahead law.
        station : array_like, optional
            Road station [m] of each mean pose: every sample's road search starts there (as
            UTPP's sigma points), and an adaptive look-ahead distance is computed from the
            mean pose and shared by its samples.
        factor : array_like, shape (3, 3) or (..., 3, 3), optional
            Lower-triangular covariance factor per pose; default the controller's own.
        rng : numpy.random.Generator, optional
            Source of the standard normal draws ``z``, shape ``(..., K, 3)``; default a
            generator seeded from the operating system (``numpy.random.default_rng()``), so
            pass one for reproducible samples.
        normals : array_like, shape (..., K, 3), optional
            The standard normal draws ``z`` themselves, instead of drawing them from ``rng``
            (the simulator draws them from a per-run stream, so that a run's samples do not
            depend on the batch size).

        Returns
        -------
        angles : ndarray, shape (..., K)
            Steering [rad] of each sample, not limited.
        fallback : ndarray of bool, shape (..., K)
            Where a sample used the look-ahead fallback.
        """
        q = as_poses(poses)
        z = self._normals(q, rng, normals)
        s = _factor(self.covariance, factor)
        points = q[..., None, :] + z @ np.swapaxes(s, -1, -2)
        return pursuit_angle_around(self.pursuit, road, q, points, speed, station, s)

    def _normals(
        self, q: NDArray[np.float64], rng: Any, normals: ArrayLike | None
    ) -> NDArray[np.float64]:
        """The standard normal draws ``(..., K, 3)`` of the poses ``q``: ``normals``, or drawn
        from ``rng`` (a fresh generator when None)."""
        shape = (*q.shape[:-1], self.samples, 3)
        if normals is not None:
            z = np.asarray(normals, dtype=np.float64)
            if z.shape != shape:
                raise ParameterError(f"normals must have shape {shape}, got {z.shape}")
            return z
        if rng is None:
            rng = np.random.default_rng()
        if not isinstance(rng, np.random.Generator):
            raise ParameterError(f"rng must be a numpy.random.Generator, got {rng!r}")
        return rng.standard_normal(shape)

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
        *,
        rng: np.random.Generator | None = None,
        normals: ArrayLike | None = None,
    ) -> Steering:
        """Sample-mean steering for each rear-axle pose.

        Parameters are those of :meth:`sample_angles`.

        Returns
        -------
        Steering
            ``angle`` the limited sample mean [rad]; ``fallback`` True where *any* sample used
            the look-ahead fallback (the rule of UTPP's sigma points; the fraction of samples
            is available from :meth:`sample_angles`).
        """
        q = as_poses(poses)
        z = self._normals(q, rng, normals)
        return compiled_steer(self, road, q, speed, station, factor, own=True, normals=z)


@dataclass(frozen=True)
class ConfidencePurePursuit:
    """Confidence-band pure pursuit (CI-PP), the method the paper attributes to Kim et al. (2023).

    The lateral position uncertainty ``sigma_lat`` defines a band of half-width
    ``h = z_{(1+c)/2} sigma_lat`` around the road, ``z`` the standard normal quantile and
    ``c`` the confidence. Pure pursuit is computed for the road shifted to each band
    boundary, ``delta_left`` for the road at lateral offset ``+h`` and ``delta_right`` for
    ``-h``, and the command is their mean ``(delta_left + delta_right) / 2``, limited
    afterwards.

    *Lateral deviation.* ``sigma_lat^2 = n^T P_xy n``, with ``P_xy`` the (2, 2) position block
    of the covariance and ``n = (-sin psi_r, cos psi_r)`` the road's left normal at the road
    point nearest to the pose (``psi_r`` the road heading there). The yaw uncertainty does not
    enter the band.

    *Shifted roads.* Pursuing the road shifted by ``+-h`` from the pose ``X`` is computed as
    pursuing the road itself from the pose moved by ``-+h n`` (same yaw), i.e. to lateral
    offset ``e -+ h``: the move ``road.with_offset`` makes for lines and circles, whose normal
    at the nearest point is the direction it moves along, and exactly the pose when ``h = 0``.
    For a straight road this is exact (the geometry is invariant under a shift along the
    normal). For a circle of radius ``R`` the moved pose keeps its lateral offset from the
    boundary and its heading relative to the road, but sees curvature ``1 / R`` instead of the
    boundary's ``1 / (R -+ h)``: a relative error ``O(h / R)`` in the curvature, small for
    bands much narrower than the radius. The Road protocol has no constructor for an offset
    road, so the pose shift is the form that works for every road.

    *Combination rule: the mean.* It is continuous in the pose and in ``sigma_lat`` (a
    min-magnitude or "toward the centre" selection switches between the two boundaries and
    chatters where they are equal, e.g. on the centre line), it reduces to pure pursuit as
    ``h -> 0``, it keeps pure pursuit's odd symmetry on a straight road (zero command on the
    centre line, aligned), and it is the symmetric two-point (``+-h``) quadrature of the
    expected steering over the lateral uncertainty, which makes it directly comparable with
    UTPP and :class:`MonteCarloPurePursuit`.

    Parameters
    ----------
    pursuit : PurePursuit
        Wheelbase, look-ahead law and steering limit.
    covariance : PoseCovariance
        Pose covariance [m, m, rad]; only its position block is used.
    confidence : float
        Confidence ``c`` of the band, in ``[0, 1)`` (0 gives the road itself: pure pursuit).

    References
    ----------
    Kim et al. (2023), as cited by the paper; paper eq. 23.
    """

    type: ClassVar[str] = "ci-pp"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["ci-pp"]

    pursuit: PurePursuit = field(default_factory=PurePursuit)
    covariance: PoseCovariance = field(default_factory=PoseCovariance.zero)
    confidence: float = 0.95

    def __post_init__(self) -> None:
        _check_types(type(self).__name__, self.pursuit, self.covariance)
        c = float(self.confidence)
        if not (math.isfinite(c) and 0.0 <= c < 1.0):
            raise ValueError(
                f"ConfidencePurePursuit.confidence must be in [0, 1), got {self.confidence!r}"
            )
        object.__setattr__(self, "confidence", c)

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> ConfidencePurePursuit:
        """CI-PP of the experiment's look-ahead law, its covariance and ``confidence``."""
        pursuit = pursuit_from_experiment(settings)
        return cls(pursuit, settings.covariance, settings.controller["confidence"])

    def pack(self, ctrl: NDArray[np.float64]) -> NDArray[np.float64]:
        """Write the CI-PP law, the quantile ``z_{(1+c)/2}`` and the look-ahead law into
        ``ctrl``; returns the covariance factor (3, 3)."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.CIPP)
        ctrl[codes.C_QUANTILE] = self.quantile
        self.pursuit.pack_pursuit(ctrl)
        return self.covariance.factor

    @property
    def quantile(self) -> float:
        """``z_{(1+c)/2}``, the two-sided standard normal quantile of the confidence."""
        from scipy.special import ndtri  # here: scipy.special is slow to import, seldom needed

        return float(ndtri(0.5 * (1.0 + self.confidence)))

    @staticmethod
    def _normal(
        road: Road, q: NDArray[np.float64], station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        psi = road.heading_at(q[..., :2], station)
        return np.stack((-np.sin(psi), np.cos(psi)), axis=-1)  # (..., 2), left normal

    def lateral_std(
        self, road: Road, poses: ArrayLike, factor: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """``sigma_lat = sqrt(n^T P_xy n)`` [m] of each pose, shape (...)."""
        q = as_poses(poses)
        return self._lateral_std(self._normal(road, q), _factor(self.covariance, factor))

    @staticmethod
    def _lateral_std(n: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
        # n^T P_xy n = |S_xy^T n|^2 with S_xy the position rows of the factor.
        proj = np.einsum("...ij,...i->...j", s[..., :2, :], n)
        return np.sqrt(np.sum(proj * proj, axis=-1))

    def half_width(
        self, road: Road, poses: ArrayLike, factor: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Band half-width ``h = z_{(1+c)/2} sigma_lat`` [m], shape (...)."""
        return self.quantile * self.lateral_std(road, poses, factor)

    def boundary_angles(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        factor: ArrayLike | None = None,
        station: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Unlimited pure-pursuit steering toward the left and right band boundaries.

        ``station`` [m] (of each pose) starts the road searches; an adaptive look-ahead
        distance is computed from the pose itself and shared by both boundaries.

        Returns
        -------
        left, right : ndarray, shape (...)
            Steering [rad] for the road shifted to ``+h`` (left) and ``-h`` (right).
        fallback : ndarray of bool, shape (...)
            Where either boundary used the look-ahead fallback.
        """
        q = as_poses(poses)
        s = _factor(self.covariance, factor)
        n = self._normal(road, q, station)
        move = (self.quantile * self._lateral_std(n, s))[..., None] * n
        xy, yaw = q[..., :2], q[..., 2:]
        shifted = np.stack(
            (np.concatenate((xy - move, yaw), axis=-1), np.concatenate((xy + move, yaw), axis=-1)),
            axis=-2,
        )  # (..., 2, 3): pursuit of the left boundary, of the right boundary
        angles, fallback = pursuit_angle_around(self.pursuit, road, q, shifted, speed, station, s)
        return angles[..., 0], angles[..., 1], np.any(fallback, axis=-1)

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        """Mean of the two boundary steerings, limited, for each rear-axle pose.

        Parameters
        ----------
        road : Road
        poses : array_like, shape (..., 3)
            Mean rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        speed : float
            Vehicle speed [m/s] for the look-ahead law.
        station : array_like, optional
            Road station [m] of each mean pose, where the road searches of both boundary
            pursuits start (computed from the poses when omitted).
        factor : array_like, shape (3, 3) or (..., 3, 3), optional
            Lower-triangular covariance factor per pose; default the controller's own.

        Returns
        -------
        Steering
            ``fallback`` is True where either boundary used the look-ahead fallback.
        """
        return compiled_steer(self, road, poses, speed, station, factor, own=True)


@dataclass(frozen=True)
class Stanley:
    """The Stanley path-tracking controller, on the rear-axle pose.

    The front axle is at ``p_f = p + L_V (cos psi, sin psi)``; ``e_f`` is its signed lateral
    offset from the road (left positive, the Road protocol's sign) and
    ``psi_e = wrap(psi_r - psi)`` the heading error, ``psi_r`` the road heading at the road
    point nearest to ``p_f``. The command is

    ``delta = psi_e + arctan(k (-e_f) / (k_s + v))``,

    clipped to the steering limit. Sign convention: ``delta`` is positive to the left, so a
    vehicle left of the road (``e_f > 0``) is steered right, and one heading right of the road
    (``psi_e > 0``) is steered left.

    With this law and the kinematic bicycle, the front axle moves at ``v / cos(delta)`` in the
    direction ``psi + delta`` (for the rear-axle speed ``v``), so on a straight road
    ``de_f/dt = -(v / cos delta) sin(arctan(k e_f / (k_s + v)))``: for small errors
    ``de_f/dt ~ -(k v / (k_s + v)) e_f``, an exponential decay at the rate
    ``k v / (k_s + v)`` [1/s]. Here ``v`` is the rear-axle speed the vehicle model uses; Stanley's
    front-wheel speed ``v / cos(delta)`` differs from it only at second order in ``delta``.

    Parameters
    ----------
    wheelbase : float
        ``L_V`` [m], > 0.
    gain : float
        Cross-track gain ``k`` [1/s], >= 0.
    softening : float
        Softening speed ``k_s`` [m/s], >= 0; ``k_s + v`` must be > 0.
    max_steer : float or None
        Steering limit [rad] in ``(0, pi/2)``; None applies only
        :data:`~utpp.controllers.pure_pursuit.PHYSICAL_STEER_LIMIT`.

    References
    ----------
    S. Thrun et al., "Stanley: The robot that won the DARPA Grand Challenge", J. Field
    Robotics 23(9), 2006; G. M. Hoffmann et al., "Autonomous automobile trajectory tracking
    for off-road driving: controller design, experimental validation and racing", ACC 2007.
    """

    type: ClassVar[str] = "stanley"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["stanley"]

    wheelbase: float = 1.0
    gain: float = 0.5
    softening: float = 1.0
    max_steer: float | None = None

    def __post_init__(self) -> None:
        checks = (("wheelbase", self.wheelbase, True), ("gain", self.gain, False))
        for name, value, strict in (*checks, ("softening", self.softening, False)):
            ok = math.isfinite(value) and (value > 0.0 if strict else value >= 0.0)
            if not ok:
                op = ">" if strict else ">="
                raise ValueError(f"Stanley.{name} must be a finite number {op} 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.max_steer is not None and not (
            math.isfinite(self.max_steer) and 0.0 < self.max_steer < math.pi / 2
        ):
            raise ValueError(f"Stanley.max_steer must be in (0, pi/2) rad, got {self.max_steer!r}")

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> Stanley:
        """Stanley of ``[vehicle] wheelbase``, ``max_steer_deg`` and the ``[controller]``
        keys ``gain`` ``k`` [1/s] and ``softening`` ``k_s`` [m/s].

        Raises
        ------
        ConfigError
            ``softening + speed`` not > 0.
        """
        c, v = settings.controller, settings.vehicle
        if c["softening"] + v["speed"] <= 0:  # pragma: no cover - speed > 0 by the schema
            raise ConfigError("[controller] softening: softening + speed must be > 0")
        return cls(v["wheelbase"], c["gain"], c["softening"], settings.steer_limit)

    def pack(self, ctrl: NDArray[np.float64]) -> None:
        """Write the Stanley law, wheelbase [m], steering limit [rad], ``k`` [1/s] and
        ``k_s`` [m/s] into ``ctrl``; Stanley has no covariance."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.STANLEY)
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_LIMIT] = self.steer_limit
        ctrl[codes.C_ST_GAIN] = self.gain
        ctrl[codes.C_ST_SOFT] = self.softening

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the returned steering angle."""
        if self.max_steer is None:
            return PHYSICAL_STEER_LIMIT
        return min(self.max_steer, PHYSICAL_STEER_LIMIT)

    def front_axle(self, poses: ArrayLike) -> NDArray[np.float64]:
        """Front-axle points ``p + L_V (cos psi, sin psi)`` [m], shape (..., 2)."""
        q = as_poses(poses)
        yaw = q[..., 2]
        return q[..., :2] + self.wheelbase * np.stack((np.cos(yaw), np.sin(yaw)), axis=-1)

    def errors(
        self, road: Road, poses: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Front-axle cross-track error ``e_f`` [m] (left positive) and heading error
        ``psi_e = wrap(psi_r - psi)`` [rad], each shape (...)."""
        q = as_poses(poses)
        front = self.front_axle(q)
        return road.lateral_offset(front), wrap_angle(road.heading_at(front) - q[..., 2])

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        """Stanley steering for each rear-axle pose ``(..., 3)`` at speed ``v`` [m/s].

        ``station`` and ``factor`` are accepted for a uniform controller interface and
        ignored: the front-axle point is projected afresh and Stanley uses no covariance.

        Returns
        -------
        Steering
            ``fallback`` is always False (Stanley has no look-ahead).
        """
        denominator = self.softening + float(speed)
        if not (math.isfinite(denominator) and denominator > 0.0):
            raise ValueError(
                f"Stanley needs softening + speed > 0 m/s, got {self.softening} + {speed}"
            )
        return compiled_steer(self, road, poses, speed, station, None)


register(MonteCarloPurePursuit)
register(ConfidencePurePursuit)
register(Stanley)
