"""Unscented-transform pure pursuit, UTPP (paper, sections A-D)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.keys import CONTROLLER_KEYS, UT_KEYS, UT_METHODS
from utpp.controllers.pure_pursuit import (
    PurePursuit,
    Steering,
    compiled_steer,
    pursuit_from_experiment,
)
from utpp.controllers.registry import ExperimentSettings, register
from utpp.kernels import codes
from utpp.roads.base import Road
from utpp.roads.keys import Key
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints

__all__ = ["UT_KEYS", "UT_METHODS", "UnscentedPurePursuit"]


@dataclass(frozen=True)
class UnscentedPurePursuit:
    """UTPP: the unscented-transform mean of the pure-pursuit steering over the pose.

    For each pose, 7 sigma points are drawn from ``N(pose, Sigma)`` (eq. 4-5), the unlimited
    pure-pursuit steering ``delta_i = g(X_i)`` is computed at each (eq. 23), and the weighted
    steering ``delta = W_0 delta_0 + W_i sum delta_i`` (eq. 38-39) is limited afterwards, never
    per sigma point (a clipped sigma point would bias the mean by ~1e6 times its clip).

    With an adaptive look-ahead law (:attr:`PurePursuit.adaptive`), the look-ahead distance
    is computed once per pose from the *mean* pose (its lateral offset, its lateral standard
    deviation from the covariance used, the curvature at its station) and shared by all
    7 sigma points. A distance evaluated per sigma point would differ between them (their
    lateral offsets differ by ``+-sqrt(L + lambda)`` sigma), and the weights ``W_i ~ 1e5..1e6``
    of the paper's ``alpha = 1e-3`` would amplify that variation into the mean steering.

    Parameters
    ----------
    pursuit : PurePursuit
        Wheelbase, look-ahead law and steering limit.
    covariance : PoseCovariance
        ``Sigma = Sigma_V + Sigma_R`` (eq. 3).
    sigma_points : SigmaPoints
        The scaled UT rule (alpha, kappa, beta).
    method : {"sigma_points", "second_order"}
        ``"sigma_points"``: the paper's 7-point UT mean. ``"second_order"``: its limit for
        ``alpha -> 0``, ``delta(X) + 1/2 tr(Sigma H)`` with ``H`` the exact Hessian of the
        pursuit angle in the pose (implicit differentiation of the look-ahead intersection, or
        of the foot point on the fallback branch, on the same local road model as the sigma
        points; :func:`utpp.kernels.control.second_order_angle`). ``sigma_points`` is then
        unused.

    References
    ----------
    Paper eq. 3-5, 23, 38-39.
    """

    type: ClassVar[str] = "utpp"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["utpp"]

    pursuit: PurePursuit = field(default_factory=PurePursuit)
    covariance: PoseCovariance = field(default_factory=PoseCovariance.zero)
    sigma_points: SigmaPoints = field(default_factory=SigmaPoints)
    method: str = "sigma_points"

    def __post_init__(self) -> None:
        if self.method not in UT_METHODS:
            raise ValueError(
                f"UnscentedPurePursuit.method must be one of {', '.join(UT_METHODS)}, "
                f"got {self.method!r}"
            )
        if not isinstance(self.pursuit, PurePursuit):
            raise ValueError(
                f"UnscentedPurePursuit.pursuit must be a PurePursuit, got {self.pursuit!r}"
            )
        if not isinstance(self.covariance, PoseCovariance):
            raise ValueError(
                f"UnscentedPurePursuit.covariance must be a PoseCovariance, got {self.covariance!r}"
            )
        if not isinstance(self.sigma_points, SigmaPoints):
            raise ValueError(
                "UnscentedPurePursuit.sigma_points must be a SigmaPoints, "
                f"got {self.sigma_points!r}"
            )

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> UnscentedPurePursuit:
        """UTPP of the experiment's look-ahead law (:func:`pursuit_from_experiment`), its
        covariance ``Sigma_V + Sigma_R`` and the ``[ut]`` keys."""
        ut = settings.ut
        sigma = SigmaPoints(ut["alpha"], ut["kappa"], ut["beta"])
        return cls(pursuit_from_experiment(settings), settings.covariance, sigma, ut["method"])

    def pack(self, ctrl: NDArray[np.float64]) -> NDArray[np.float64]:
        """Write the UTPP law (or its second-order limit), ``L + lambda`` and the look-ahead
        law into ``ctrl``; returns the covariance factor (3, 3)."""
        law = codes.ControlLaw.UTPP
        if self.method == "second_order":
            law = codes.ControlLaw.UTPP_SECOND_ORDER
        ctrl[codes.C_TYPE] = float(law)
        ctrl[codes.C_UT_SCALE] = self.sigma_points.scale
        self.pursuit.pack_pursuit(ctrl)
        return self.covariance.factor

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        """Weighted steering for each rear-axle pose.

        Parameters
        ----------
        road : Road
        poses : array_like, shape (..., 3)
            Mean rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        speed : float
            Vehicle speed [m/s] for the look-ahead law.
        station : array_like, optional
            Road station [m] of each mean pose. Every sigma point's road search starts there,
            and a road that reduces itself to a local model (the osculating circle) builds
            that model once per mean pose, as in the paper's workflow. Computed from the mean
            poses (:meth:`utpp.roads.Road.project`) when omitted.
        factor : array_like, shape (3, 3) or (..., 3, 3), optional
            Lower-triangular covariance factor per pose (for instance from a filter); default
            the controller's own :attr:`covariance`.

        Returns
        -------
        Steering
            ``fallback`` is True where any sigma point used the look-ahead fallback.
        """
        return compiled_steer(self, road, poses, speed, station, factor, own=True)


register(UnscentedPurePursuit)
