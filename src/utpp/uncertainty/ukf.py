"""Unscented Kalman filter for the rear-axle pose (Julier and Uhlmann 1997; Wan and van der
Merwe 2000).

The state is the rear-axle pose ``(x [m], y [m], yaw [rad])`` of a batch of runs. The process
model is the exact arc of the kinematic bicycle (:func:`utpp.vehicles.kinematic.exact_arc_update`)
under the commanded speed and steering, plus additive noise ``N(0, Q)``; the measurement is the pose
itself plus ``N(0, R)`` (GNSS-like: position and yaw).

Angles are handled on the circle: yaw deviations and innovations are wrapped to
``[-pi, pi)``, and the yaw mean of the sigma points is the centre point's yaw plus the
weighted mean of the wrapped differences to it. The state's yaw is not wrapped, so it stays
continuous along a trajectory (like :attr:`utpp.sim.simulate.SimulationResult.poses`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.frames import wrap_angle
from utpp.kernels import ukf as kukf
from utpp.kernels.codes import VehicleModel
from utpp.uncertainty.unscented import POSE_DIM, SigmaPoints, symmetric_matrix

__all__ = ["UkfParameters", "UkfState", "nees", "ukf_predict", "ukf_update"]


def _covariance(owner: str, name: str, value: ArrayLike) -> NDArray[np.float64]:
    m = symmetric_matrix(value, f"{owner}.{name}")
    low = float(np.linalg.eigvalsh(m).min())
    if low < -1e-12 * max(1.0, float(np.abs(m).max())):
        raise ParameterError(
            f"{owner}.{name} must be positive semidefinite, got smallest eigenvalue {low}"
        )
    m.setflags(write=False)
    return m


def _default_sigma_points() -> SigmaPoints:
    return SigmaPoints(alpha=1.0, kappa=0.0, beta=2.0)


@dataclass(frozen=True)
class UkfParameters:
    """Noise covariances and sigma-point rule of the pose UKF.

    Parameters
    ----------
    process_cov : array_like, shape (3, 3)
        ``Q``, covariance of the additive process noise per period [m^2, m^2, rad^2];
        symmetric positive semidefinite (zero is allowed).
    measurement_cov : array_like, shape (3, 3)
        ``R``, covariance of the pose measurement noise [m^2, m^2, rad^2]; symmetric
        positive semidefinite (``P + R`` must be positive definite at each update).
    sigma_points : SigmaPoints
        Default ``alpha = 1, kappa = 0, beta = 2``: ``L + lambda = 3`` places the points at
        ``+-sqrt(3)`` standard deviations, which matches the Gaussian's fourth moment along
        each axis (Julier's ``L + kappa = 3`` rule), and all mean and covariance weights are
        non-negative (``W_0 = 0``, ``Wc_0 = 2``), so the predicted covariance is positive
        semidefinite by construction. The paper's ``alpha = 1e-3`` gives ``W_0 ~ -3e6``, which
        is harmless for a mean of a smooth function but makes the covariance a difference of
        huge terms.
    measurement_every : int
        In the closed loop (:func:`utpp.sim.simulate.simulate`): the filter is corrected with
        the measurement of every ``measurement_every``-th period only (rows ``0, m, 2m,
        ...``); in between it only predicts, so its covariance grows, and the controller
        sees the predicted mean and covariance. Default 1: every period.
    """

    process_cov: NDArray[np.float64]
    measurement_cov: NDArray[np.float64]
    sigma_points: SigmaPoints = field(default_factory=_default_sigma_points)
    measurement_every: int = 1

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(self, "process_cov", _covariance(owner, "process_cov", self.process_cov))
        object.__setattr__(
            self, "measurement_cov", _covariance(owner, "measurement_cov", self.measurement_cov)
        )
        if not isinstance(self.sigma_points, SigmaPoints):
            raise ParameterError(
                f"{owner}.sigma_points must be a SigmaPoints, got {self.sigma_points!r}"
            )
        every = self.measurement_every
        if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
            raise ParameterError(
                f"{owner}.measurement_every must be an integer >= 1, got {every!r}"
            )
        object.__setattr__(self, "measurement_every", int(every))


@dataclass(frozen=True)
class UkfState:
    """Gaussian pose estimates of a batch of runs.

    Attributes
    ----------
    mean : ndarray, shape (runs, 3)
        Estimated rear-axle poses ``(x, y, yaw)`` [m, m, rad]; any leading batch shape works.
    cov : ndarray, shape (runs, 3, 3)
        Their covariances [m^2, m^2, rad^2], symmetric.
    """

    mean: NDArray[np.float64]
    cov: NDArray[np.float64]

    def __post_init__(self) -> None:
        mean = np.array(self.mean, dtype=np.float64)
        cov = np.array(self.cov, dtype=np.float64)
        if mean.ndim < 1 or mean.shape[-1] != POSE_DIM:
            raise ParameterError(f"UkfState.mean must have shape (..., 3), got {mean.shape}")
        if cov.shape != (*mean.shape, POSE_DIM):
            raise ParameterError(
                f"UkfState.cov must have shape {(*mean.shape, POSE_DIM)} to match mean, "
                f"got {cov.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
            raise ParameterError("UkfState.mean and UkfState.cov must be finite")
        if not np.allclose(cov, np.swapaxes(cov, -1, -2), rtol=1e-9, atol=0.0):
            raise ParameterError("UkfState.cov must be symmetric")
        mean.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    @classmethod
    def from_prior(cls, mean: ArrayLike, cov: ArrayLike, runs: int | None = None) -> UkfState:
        """A state from a mean ``(3,)`` or ``(runs, 3)`` and a covariance ``(3, 3)`` or
        ``(runs, 3, 3)``, broadcast to ``runs`` runs when given."""
        m = np.asarray(mean, dtype=np.float64)
        c = np.asarray(cov, dtype=np.float64)
        shape = np.broadcast_shapes(m.shape[:-1], c.shape[:-2])
        if runs is not None:
            shape = np.broadcast_shapes(shape, (int(runs),))
        return cls(np.broadcast_to(m, (*shape, 3)), np.broadcast_to(c, (*shape, 3, 3)))


def _cholesky(matrix: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    """Lower Cholesky factors; where one fails (a variance that rounded to 0, as the x
    variance of a filter measuring with the paper's sigma_x = 0), the factor of that matrix
    plus ``(1e-12 trace + 1e-300) I``, the others unchanged (a run's result does not depend
    on its neighbours in the batch); ValueError naming ``what`` if that fails too."""
    try:
        return np.asarray(np.linalg.cholesky(matrix), dtype=np.float64)
    except np.linalg.LinAlgError:
        pass
    flat = np.asarray(matrix, dtype=np.float64).reshape(-1, *matrix.shape[-2:])
    out = np.empty_like(flat)
    bad = []
    for i, m in enumerate(flat):
        try:
            out[i] = np.linalg.cholesky(m)
            continue
        except np.linalg.LinAlgError:
            pass
        jitter = 1e-12 * np.trace(m) + 1e-300
        try:
            out[i] = np.linalg.cholesky(m + jitter * np.eye(m.shape[-1]))
        except np.linalg.LinAlgError:
            bad.append(i)
    if bad:
        eig = float(np.linalg.eigvalsh(flat[bad[0]]).min())
        raise ParameterError(
            f"{what} is not positive definite (Cholesky failed) for {len(bad)} of "
            f"{len(flat)} runs, first flat index [{bad[0]}] with smallest eigenvalue [{eig!r}]"
        )
    return out.reshape(matrix.shape)


def _batch(state: UkfState) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, ...]]:
    shape = state.mean.shape[:-1]
    mean = np.ascontiguousarray(state.mean.reshape(-1, POSE_DIM))
    cov = np.ascontiguousarray(np.broadcast_to(state.cov, (*shape, 3, 3)).reshape(-1, 3, 3))
    return mean, cov, shape


def _per_run(value: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    try:
        return np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1))
    except ValueError:
        raise ParameterError(
            f"ukf_predict: {name} of shape {a.shape} does not broadcast to the runs {shape}"
        ) from None


def ukf_predict(
    state: UkfState,
    steer: ArrayLike,
    speed: ArrayLike,
    wheelbase: float,
    dt: float,
    params: UkfParameters,
) -> UkfState:
    """Propagate the estimate over one period with the exact-arc bicycle model.

    Sigma points ``X_i`` of ``N(mean, P)`` are moved by the exact arc
    (:func:`~utpp.vehicles.kinematic.exact_arc_update`), the predicted mean is their weighted
    mean (yaw: circular, see the module docstring) and ``P' = sum_i Wc_i D_i D_i^T + Q`` with
    the deviations ``D_i`` (yaw wrapped). Computed run by run by the compiled
    :func:`utpp.kernels.ukf.ukf_predict_into`, the filter the closed loop runs; a covariance
    whose factorization fails (a variance that rounded to 0) is factored with a jitter of
    ``1e-12 trace + 1e-300`` on its diagonal, that run alone.

    Parameters
    ----------
    state : UkfState
        Estimate at ``t``.
    steer : array_like, shape (runs,) or scalar
        Commanded steering ``delta`` [rad] held over the period.
    speed : float or array_like, shape (runs,)
        ``v`` [m/s] (one per run for a regulated speed).
    wheelbase, dt : float
        ``L_V`` [m], ``T`` [s].
    params : UkfParameters

    Returns
    -------
    UkfState
        Estimate at ``t + T``.

    Raises
    ------
    ParameterError
        If an argument is out of range or a covariance is not positive definite.
    """
    for name, value, low in (("wheelbase", wheelbase, 0.0), ("dt", dt, 0.0)):
        if not (math.isfinite(value) and value > low):
            raise ParameterError(f"ukf_predict: {name} must be a finite number > 0, got {value!r}")
    mean, cov, shape = _batch(state)
    v = _per_run(speed, shape, "speed")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"ukf_predict: speed must be finite, got {speed!r}")
    delta = _per_run(steer, shape, "steer")
    sp = params.sigma_points
    out_mean, out_cov = np.empty_like(mean), np.empty_like(cov)
    bad = kukf.ukf_predict_many(
        mean, cov, delta, v, float(wheelbase), float(dt), VehicleModel.EXACT.value,
        np.ascontiguousarray(params.process_cov), sp.alpha, sp.beta, sp.kappa, out_mean, out_cov,
    )  # fmt: skip
    if bad >= 0:
        raise ParameterError(
            f"UkfState.cov is not positive definite (Cholesky failed) for run {bad}, smallest "
            f"eigenvalue {float(np.linalg.eigvalsh(cov[bad]).min())!r}"
        )
    return UkfState(out_mean.reshape(*shape, 3), out_cov.reshape(*shape, 3, 3))


def ukf_update(state: UkfState, z: ArrayLike, params: UkfParameters) -> UkfState:
    """Correct the estimate with a direct pose measurement ``z = pose + N(0, R)``.

    The measurement function is the identity, a linear map, which the unscented transform
    reproduces exactly (predicted measurement = mean, ``P_zz = P + R``, ``P_xz = P``); the
    sigma-point update is therefore the linear Kalman update, computed directly:
    ``K = P (P + R)^-1``, ``mean' = mean + K nu`` with the innovation ``nu = z - mean`` (yaw
    wrapped), and the Joseph form ``P' = (I - K) P (I - K)^T + K R K^T``, symmetrized. Computed
    run by run by the compiled :func:`utpp.kernels.ukf.ukf_update_into`.

    Parameters
    ----------
    state : UkfState
        Predicted estimate.
    z : array_like, shape (runs, 3)
        Measured poses ``(x, y, yaw)`` [m, m, rad]; the yaw may be wrapped or not.
    params : UkfParameters

    Returns
    -------
    UkfState

    Raises
    ------
    ParameterError
        If ``z`` does not match the state or ``P + R`` is not positive definite.
    """
    zz = np.asarray(z, dtype=np.float64)
    if zz.shape != state.mean.shape:
        raise ParameterError(f"z must have shape {state.mean.shape} like the state, got {zz.shape}")
    if not np.all(np.isfinite(zz)):
        raise ParameterError("z must be finite")
    mean, cov, shape = _batch(state)
    sp = params.sigma_points
    out_mean, out_cov = np.empty_like(mean), np.empty_like(cov)
    bad = kukf.ukf_update_many(
        mean, cov, np.ascontiguousarray(zz.reshape(-1, 3)),
        np.ascontiguousarray(params.measurement_cov), sp.alpha, sp.beta, sp.kappa, out_mean,
        out_cov,
    )  # fmt: skip
    if bad >= 0:
        s = cov[bad] + params.measurement_cov
        raise ParameterError(
            f"P + R (innovation covariance) is not positive definite (Cholesky failed) for run "
            f"{bad}, smallest eigenvalue {float(np.linalg.eigvalsh(s).min())!r}"
        )
    return UkfState(out_mean.reshape(*shape, 3), out_cov.reshape(*shape, 3, 3))


def nees(state: UkfState, truth: ArrayLike) -> NDArray[np.float64]:
    """Normalized estimation error squared ``e^T P^-1 e`` of each run, shape (runs,).

    ``e = truth - mean`` with the yaw wrapped. For a consistent filter it is chi-square
    distributed with 3 degrees of freedom.
    """
    e = _deviation(np.asarray(truth, dtype=np.float64), state.mean)
    c = _cholesky(state.cov, "UkfState.cov")
    w = np.linalg.solve(c, e[..., None])[..., 0]
    return np.sum(w * w, axis=-1)


def _deviation(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a - b`` with the yaw difference wrapped to ``[-pi, pi)``."""
    d = a - b
    return np.concatenate((d[..., :2], wrap_angle(d[..., 2:])), axis=-1)
