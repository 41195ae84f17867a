"""Noise models: the paper's pose redraw (eq. 46) and a measurement model (beyond the paper).

:class:`PaperNoise` redraws the pose itself every step, the controller seeing the truth.
:class:`MeasurementNoise` keeps a true pose driven by process noise and gives the controller
only a noisy measurement of it, relative to a road detected with a slowly varying error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.roads.base import Road
from utpp.uncertainty.unscented import PoseCovariance

__all__ = ["MeasurementNoise", "PaperNoise"]


@dataclass(frozen=True)
class PaperNoise:
    """Redraw the pose from ``N(pose', Sigma)`` after each update, laterally bounded.

    The paper "constrains the lateral distance from the reference path to model the
    filtering capabilities, such as those of Kalman filter families" but gives no number.
    Here the noise may not carry the rear axle farther from the road than
    ``max(lateral_limit, |e'|)``, where ``e'`` is the lateral offset of the noise-free
    update: a redrawn pose outside that band is moved along the road normal to its edge
    (its station along the road and its yaw are kept). A vehicle already outside the band
    is not pulled in by the bound; only the noise is bounded.

    Parameters
    ----------
    covariance : PoseCovariance
        ``Sigma_V* = Sigma_V + Sigma_R`` (eq. 3).
    lateral_limit : float
        Bound [m] on the lateral offset that noise can produce, > 0 (default 0.5 m, our
        choice: the paper does not give one).

    References
    ----------
    Paper eq. 46 and section 3.1.
    """

    covariance: PoseCovariance
    lateral_limit: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.covariance, PoseCovariance):
            raise ParameterError(
                f"PaperNoise.covariance must be a PoseCovariance, got {self.covariance!r}"
            )
        if not (math.isfinite(self.lateral_limit) and self.lateral_limit > 0.0):
            raise ParameterError(
                "PaperNoise.lateral_limit must be a finite number > 0 m, "
                f"got {self.lateral_limit!r}"
            )

    def apply(
        self,
        road: Road,
        poses: ArrayLike,
        normal: ArrayLike,
        station: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Redraw poses given standard normal draws.

        Parameters
        ----------
        road : Road
            The road that defines the lateral offset.
        poses : array_like, shape (..., 3)
            Noise-free updated rear-axle poses ``(x', y', psi')`` [m, m, rad].
        normal : array_like, shape (..., 3)
            Independent standard normal draws; the noise is ``S z`` for the covariance factor
            ``S``. Drawing ``z`` outside keeps the random numbers independent of the
            controller (common random numbers across controllers).
        station : array_like, optional
            Road stations [m] near the poses, where the road's searches start.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        mean = np.asarray(poses, dtype=np.float64)
        z = np.asarray(normal, dtype=np.float64)
        drawn = mean + z @ self.covariance.factor.T
        s_mean = road.project(mean[..., :2], hint=station)
        s_drawn = road.project(drawn[..., :2], hint=s_mean)
        e_mean = road.lateral_offset(mean[..., :2], s_mean)
        e_drawn = road.lateral_offset(drawn[..., :2], s_drawn)
        bound = np.maximum(self.lateral_limit, np.abs(e_mean))
        outside = np.abs(e_drawn) > bound
        if np.any(outside):
            moved = road.with_offset(drawn[..., :2], np.clip(e_drawn, -bound, bound), s_drawn)
            drawn[..., :2] = np.where(outside[..., None], moved, drawn[..., :2])
        return drawn


@dataclass(frozen=True)
class MeasurementNoise:
    """True pose with process noise, measured pose, road detected with a held error.

    Each period the *true* pose moves by the bicycle model and then by process noise
    ``N(0, Q)``; the controller never sees it. It gets

    * a pose measurement ``z_k = x_k + S_V m_k``, ``m_k ~ N(0, I)`` (``Sigma_V = S_V S_V^T``,
      localization);
    * relative to a road *detected* with an error ``r_j = S_R n_j = (a, b, phi)`` (along-road
      shift [m], lateral shift [m], heading error [rad]; ``Sigma_R = S_R S_R^T``), held piecewise
      constant over blocks of ``hold = max(1, ceil(T_c / dt))`` steps and redrawn at the start
      of each block (steps ``0, hold, 2 hold, ...``).

    *Equivalence.* Tracking the detected road (the true road shifted by ``a t + b n`` and
    rotated by ``phi`` about the road point ``P`` nearest to the vehicle; ``t``, ``n`` the
    road's tangent and left normal at ``P``) from the measured pose is the same as tracking the
    true road from the measured pose moved by the inverse transformation,
    ``p' = P + R(-phi) (z - P - a t - b n)``, ``psi' = psi_z - phi``: the vehicle sees itself
    at lateral offset ``e - b`` (to first order) and heading ``-phi`` relative to the road.
    This is exact for a straight road; on a curve, the rotation is about the current nearest
    point (which moves with the vehicle) and the shifted road's curvature is not changed to
    ``1 / (R -+ b)``, so it holds to first order in ``b / R`` and ``phi``
    (:func:`utpp.kernels.loop.perceived_pose`).

    Parameters
    ----------
    process : PoseCovariance
        ``Q`` per step [m, m, rad] (true-state process noise).
    vehicle : PoseCovariance
        ``Sigma_V``, the pose measurement noise.
    road : PoseCovariance
        ``Sigma_R``, the road detection error ``(a, b, phi)``.
    correlation_time : float
        ``T_c`` [s], >= 0: how long a road detection error is held.
    """

    process: PoseCovariance
    vehicle: PoseCovariance
    road: PoseCovariance
    correlation_time: float = 2.0

    def __post_init__(self) -> None:
        for name in ("process", "vehicle", "road"):
            if not isinstance(getattr(self, name), PoseCovariance):
                raise ParameterError(f"MeasurementNoise.{name} must be a PoseCovariance")
        if not (math.isfinite(self.correlation_time) and self.correlation_time >= 0.0):
            raise ParameterError(
                "MeasurementNoise.correlation_time must be a finite number >= 0 s, "
                f"got {self.correlation_time!r}"
            )

    def hold_steps(self, dt: float) -> int:
        """Steps a road error is held: ``max(1, ceil(T_c / dt))``."""
        return max(1, math.ceil(self.correlation_time / dt - 1e-12))
