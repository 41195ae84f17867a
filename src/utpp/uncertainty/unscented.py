"""Pose uncertainty and the scaled unscented transform (paper, section A and D).

The pose covariance is ``Sigma_V* = Sigma_V + Sigma_R`` (localization plus road detection,
eq. 1-3). Sigma points follow the scaled unscented transform of Wan and van der Merwe (2000)
with ``L + lambda = alpha^2 (L + kappa)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError

__all__ = [
    "POSE_DIM",
    "PoseCovariance",
    "SigmaPoints",
    "sqrt_covariance",
    "symmetric_matrix",
]

POSE_DIM = 3
"""Dimension ``L_UT`` of the pose ``(x, y, yaw)``."""


def symmetric_matrix(matrix: ArrayLike, name: str) -> NDArray[np.float64]:
    """``matrix`` as a finite, symmetric (3, 3) float64 array; ValueError naming ``name``."""
    m = np.array(matrix, dtype=np.float64)
    if m.shape != (POSE_DIM, POSE_DIM):
        raise ParameterError(f"{name} must have shape (3, 3), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ParameterError(f"{name} must be finite, got {m.tolist()}")
    if not np.allclose(m, m.T, rtol=1e-12, atol=0.0):
        raise ParameterError(f"{name} must be symmetric, got {m.tolist()}")
    return m


def sqrt_covariance(matrix: ArrayLike, name: str = "covariance") -> NDArray[np.float64]:
    """Lower-triangular factor ``S`` with ``S S^T = matrix`` for a (3, 3) covariance.

    Positive definite matrices use the Cholesky factorization. A coordinate with zero variance
    (the paper's ``sigma_x = 0``) must have a zero row and column; it is left out of the
    factorization and gets a zero row and column in ``S``.

    Raises
    ------
    ValueError
        If the matrix is not (3, 3), not finite, not symmetric, or not positive semidefinite in
        the sense above. Pass the Cholesky factor directly for other singular covariances.
    """
    m = symmetric_matrix(matrix, name)
    diag = np.diag(m)
    if np.any(diag < 0.0):
        raise ParameterError(f"{name} must have non-negative variances, got {diag.tolist()}")
    keep = diag > 0.0
    if np.any(m[~keep, :] != 0.0):
        raise ParameterError(f"{name}: a zero-variance coordinate must have zero covariances")
    s = np.zeros_like(m)
    if np.any(keep):
        sub = m[np.ix_(keep, keep)]
        try:
            s[np.ix_(keep, keep)] = np.linalg.cholesky(sub)
        except np.linalg.LinAlgError:
            raise ParameterError(
                f"{name} must be positive definite on its non-zero variances, got {m.tolist()}"
            ) from None
    return s


def _is_diagonal(m: NDArray[np.float64]) -> bool:
    return bool(np.all(m == np.diag(np.diag(m))))


@dataclass(frozen=True)
class PoseCovariance:
    """Covariance of a rear-axle pose ``(x [m], y [m], yaw [rad])``, held by its factor.

    Use :meth:`from_std` for the paper's diagonal form, :meth:`from_matrix` for a full
    covariance or :meth:`from_cholesky` for a lower-triangular factor ``S`` with
    ``Sigma = S S^T``. Covariances add with ``+`` (``Sigma_V + Sigma_R``, eq. 3).

    Attributes
    ----------
    factor : ndarray, shape (3, 3)
        Lower-triangular ``S`` with ``Sigma = S S^T`` [m, m, rad].
    """

    factor: NDArray[np.float64] = field(repr=False)

    def __post_init__(self) -> None:
        s = np.asarray(self.factor, dtype=np.float64)
        if s.shape != (POSE_DIM, POSE_DIM):
            raise ParameterError(f"PoseCovariance.factor must have shape (3, 3), got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ParameterError("PoseCovariance.factor must be finite")
        if np.any(np.triu(s, 1) != 0.0):
            raise ParameterError("PoseCovariance.factor must be lower triangular")
        s = s.copy()
        s.setflags(write=False)
        object.__setattr__(self, "factor", s)

    @classmethod
    def from_std(cls, sigma_x: float, sigma_y: float, sigma_yaw: float) -> PoseCovariance:
        """``diag(sigma_x^2, sigma_y^2, sigma_yaw^2)`` from standard deviations [m, m, rad]."""
        values = {"sigma_x": sigma_x, "sigma_y": sigma_y, "sigma_yaw": sigma_yaw}
        for name, value in values.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(
                    f"{name} must be a finite standard deviation >= 0, got {value}"
                )
        return cls(np.diag([float(sigma_x), float(sigma_y), float(sigma_yaw)]))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> PoseCovariance:
        """A full (3, 3) covariance matrix."""
        return cls(sqrt_covariance(matrix))

    @classmethod
    def from_cholesky(cls, factor: ArrayLike) -> PoseCovariance:
        """A lower-triangular factor ``S`` of the covariance, ``Sigma = S S^T``."""
        return cls(np.asarray(factor, dtype=np.float64))

    @classmethod
    def zero(cls) -> PoseCovariance:
        """No uncertainty."""
        return cls(np.zeros((POSE_DIM, POSE_DIM)))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The covariance ``S S^T``, shape (3, 3)."""
        return self.factor @ self.factor.T

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard deviations of x, y, yaw [m, m, rad]."""
        return np.sqrt(np.diag(self.matrix))

    def __add__(self, other: PoseCovariance) -> PoseCovariance:
        if not isinstance(other, PoseCovariance):
            return NotImplemented
        a, b = self.factor, other.factor
        if _is_diagonal(a) and _is_diagonal(b):
            return PoseCovariance(np.diag(np.hypot(np.diag(a), np.diag(b))))
        return PoseCovariance.from_matrix(self.matrix + other.matrix)


@dataclass(frozen=True)
class SigmaPoints:
    """Scaled sigma-point rule of Wan and van der Merwe (2000) for the 3-D pose.

    ``2 L + 1 = 7`` points: ``X_0 = X`` (eq. 4) and ``X_0 +- sqrt(L + lambda) S_j`` for the
    columns ``S_j`` of the covariance factor (eq. 5; the paper's ``+- sigma_j e_j`` for a
    diagonal covariance), ordered ``+S_0, -S_0, +S_1, -S_1, +S_2, -S_2`` as in the paper.
    ``L + lambda`` is computed as ``alpha^2 (L + kappa)``, never as ``L + lambda`` with
    ``lambda = alpha^2 (L + kappa) - L``, which loses digits for small ``alpha``.

    Parameters
    ----------
    alpha : float
        Spread of the points, > 0 (the paper: 0.001).
    kappa : float
        Secondary scaling, with ``L + kappa > 0`` (the paper: 0).
    beta : float
        Prior-distribution parameter; enters the covariance weight ``Wc_0`` only, which the
        steering mean does not use (2 is optimal for Gaussians).

    References
    ----------
    Paper eq. 4, 5, 38; E. A. Wan and R. van der Merwe, "The unscented Kalman filter for
    nonlinear estimation", 2000.
    """

    alpha: float = 1e-3
    kappa: float = 0.0
    beta: float = 2.0

    def __post_init__(self) -> None:
        for name in ("alpha", "kappa", "beta"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ParameterError(f"SigmaPoints.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.alpha <= 0.0:
            raise ParameterError(f"SigmaPoints.alpha must be > 0, got {self.alpha!r}")
        if POSE_DIM + self.kappa <= 0.0:
            raise ParameterError(
                f"SigmaPoints.kappa must be > -3 (L + kappa > 0), got {self.kappa!r}"
            )

    @property
    def scale(self) -> float:
        """``L + lambda = alpha^2 (L + kappa)``."""
        return self.alpha**2 * (POSE_DIM + self.kappa)

    @property
    def lam(self) -> float:
        """``lambda = alpha^2 (L + kappa) - L``."""
        return self.scale - POSE_DIM

    @property
    def weight_others(self) -> float:
        """``W_1..6 = 1 / (2 (L + lambda))`` (eq. 38)."""
        return 1.0 / (2.0 * self.scale)

    @property
    def weight_centre(self) -> float:
        """``W_0 = lambda / (L + lambda)`` (eq. 38), computed as ``1 - L / (L + lambda)``."""
        return 1.0 - POSE_DIM / self.scale

    @property
    def mean_weights(self) -> NDArray[np.float64]:
        """The 7 mean weights ``W_m``, in the order of :meth:`points`."""
        w = np.full(2 * POSE_DIM + 1, self.weight_others)
        w[0] = self.weight_centre
        return w

    @property
    def covariance_weights(self) -> NDArray[np.float64]:
        """The 7 covariance weights ``W_c``: ``Wc_0 = W_0 + 1 - alpha^2 + beta``."""
        w = self.mean_weights
        w[0] += 1.0 - self.alpha**2 + self.beta
        return w

    def points(self, poses: ArrayLike, factor: ArrayLike) -> NDArray[np.float64]:
        """Sigma points of each pose.

        Parameters
        ----------
        poses : array_like, shape (..., 3)
            Mean rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        factor : array_like, shape (3, 3) or (..., 3, 3)
            Covariance factor ``S`` (``Sigma = S S^T``), shared or one per pose.

        Returns
        -------
        ndarray, shape (..., 7, 3)
        """
        x = np.asarray(poses, dtype=np.float64)
        s = np.asarray(factor, dtype=np.float64)
        cols = math.sqrt(self.scale) * np.swapaxes(s, -1, -2)  # (..., 3 columns, 3)
        offsets = np.stack((cols, -cols), axis=-2).reshape(*cols.shape[:-2], 2 * POSE_DIM, 3)
        zero = np.zeros((*offsets.shape[:-2], 1, 3))
        return x[..., None, :] + np.concatenate((zero, offsets), axis=-2)

    def mean(self, values: ArrayLike) -> NDArray[np.float64]:
        """Weighted mean over the last axis (7 sigma-point values), eq. 39.

        Written as ``v_0 + W_i sum_i (v_i - v_0)``, equal to ``W_0 v_0 + W_i sum_i v_i`` since
        the weights sum to 1, but without the cancellation of terms of size ``1e6 v`` when
        ``alpha`` is small, and exactly ``v_0`` when all values are equal.
        """
        v = np.asarray(values, dtype=np.float64)
        v0 = v[..., 0]
        return v0 + self.weight_others * np.sum(v[..., 1:] - v0[..., None], axis=-1)
