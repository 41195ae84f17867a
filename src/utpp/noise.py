"""The paper's pose noise (eq. 46): the pose is redrawn around its update every step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.roads.base import Road
from utpp.uncertainty import PoseCovariance

__all__ = ["PaperNoise"]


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
            raise ValueError(
                f"PaperNoise.covariance must be a PoseCovariance, got {self.covariance!r}"
            )
        if not (math.isfinite(self.lateral_limit) and self.lateral_limit > 0.0):
            raise ValueError(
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
