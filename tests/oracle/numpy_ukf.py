"""Readable NumPy reference of the pose UKF (Julier and Uhlmann 1997; Wan and van der Merwe
2000), vectorized over a leading run axis.

The implementation is the compiled one in :mod:`utpp.kernels.ukf`, which
:mod:`utpp.uncertainty.ukf` calls; this is the independent transcription the tests compare it
with. Where a factorization fails it jitters the whole batch (the kernel jitters the failing
run alone); the tests compare on batches where that makes no difference.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from oracle.numpy_vehicle import exact_arc_update
from utpp.frames import wrap_angle
from utpp.uncertainty.ukf import UkfParameters, UkfState
from utpp.uncertainty.unscented import POSE_DIM, SigmaPoints


def _cholesky(matrix: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    """Lower Cholesky factors, one matrix at a time; where one fails (a variance that rounded
    to 0), the factor of that matrix plus ``(1e-12 trace + 1e-300) I``; ValueError naming
    ``what`` if that fails too."""
    flat = np.asarray(matrix, dtype=np.float64).reshape(-1, *matrix.shape[-2:])
    out = np.empty_like(flat)
    for i, m in enumerate(flat):
        try:
            out[i] = np.linalg.cholesky(m)
        except np.linalg.LinAlgError:
            try:
                out[i] = np.linalg.cholesky(m + (1e-12 * np.trace(m) + 1e-300) * np.eye(3))
            except np.linalg.LinAlgError:
                raise ValueError(
                    f"{what} is not positive definite (Cholesky failed) at flat index {i}"
                ) from None
    return out.reshape(matrix.shape)


def _symmetric(m: NDArray[np.float64]) -> NDArray[np.float64]:
    return 0.5 * (m + np.swapaxes(m, -1, -2))


def ukf_predict(
    state: UkfState,
    steer: ArrayLike,
    speed: float,
    wheelbase: float,
    dt: float,
    params: UkfParameters,
) -> UkfState:
    """Propagate the estimate over one period with the exact-arc bicycle model.

    Sigma points ``X_i`` of ``N(mean, P)`` are moved by
    :func:`~utpp.vehicles.kinematic.exact_arc_update`, the predicted mean is their weighted mean
    (yaw:
    circular, see the module docstring) and
    ``P' = sum_i Wc_i D_i D_i^T + Q`` with the deviations ``D_i`` (yaw wrapped).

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
    ValueError
        If a covariance is not positive definite.
    """
    for name, value, low in (
        ("speed", speed, None),
        ("wheelbase", wheelbase, 0.0),
        ("dt", dt, 0.0),
    ):
        if name == "speed" and np.ndim(speed) > 0:
            value = np.asarray(speed, dtype=np.float64)
            ok = bool(np.all(np.isfinite(value)))
            if not ok:
                raise ValueError(f"ukf_predict: speed must be finite, got {speed!r}")
            continue
        ok = math.isfinite(value) and (low is None or value > low)
        if not ok:
            bound = "a finite number" if low is None else "a finite number > 0"
            raise ValueError(f"ukf_predict: {name} must be {bound}, got {value!r}")
    sp = params.sigma_points
    s = _cholesky(state.cov, "UkfState.cov")
    points = sp.points(state.mean, s)  # (..., 7, 3)
    delta = np.asarray(steer, dtype=np.float64)[..., None]
    v = speed if np.ndim(speed) == 0 else np.asarray(speed, dtype=np.float64)[..., None]
    moved = exact_arc_update(points, delta, v, wheelbase, dt)
    mean = _sigma_mean(moved, sp)
    dev = _deviation(moved, mean[..., None, :])
    cov = np.einsum("k,...ki,...kj->...ij", sp.covariance_weights, dev, dev)
    return UkfState(mean, _symmetric(cov) + params.process_cov)


def ukf_update(state: UkfState, z: ArrayLike, params: UkfParameters) -> UkfState:
    """Correct the estimate with a direct pose measurement ``z = pose + N(0, R)``.

    The measurement function is the identity, a linear map, which the unscented transform
    reproduces exactly (predicted measurement = mean, ``P_zz = P + R``, ``P_xz = P``); the
    sigma-point update is therefore the linear Kalman update, computed directly:
    ``K = P (P + R)^-1``, ``mean' = mean + K nu`` with the innovation ``nu = z - mean`` (yaw
    wrapped), and the Joseph form ``P' = (I - K) P (I - K)^T + K R K^T``, symmetrized.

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
    ValueError
        If ``z`` does not match the state or ``P + R`` is not positive definite.
    """
    zz = np.asarray(z, dtype=np.float64)
    if zz.shape != state.mean.shape:
        raise ValueError(f"z must have shape {state.mean.shape} like the state, got {zz.shape}")
    if not np.all(np.isfinite(zz)):
        raise ValueError("z must be finite")
    p, r = state.cov, params.measurement_cov
    innovation_cov = _symmetric(p + r)
    c = _cholesky(innovation_cov, "P + R (innovation covariance)")
    # K = P S^-1 = (S^-1 P)^T for symmetric P and S, with S^-1 from its Cholesky factor.
    eye = np.broadcast_to(np.eye(POSE_DIM), p.shape)
    c_inv = np.linalg.solve(c, eye)
    gain = np.swapaxes(np.swapaxes(c_inv, -1, -2) @ (c_inv @ p), -1, -2)
    nu = _deviation(zz, state.mean)
    mean = state.mean + np.einsum("...ij,...j->...i", gain, nu)
    a = eye - gain
    cov = a @ p @ np.swapaxes(a, -1, -2) + gain @ r @ np.swapaxes(gain, -1, -2)
    return UkfState(mean, _symmetric(cov))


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


def _sigma_mean(points: NDArray[np.float64], sp: SigmaPoints) -> NDArray[np.float64]:
    """Weighted mean of sigma points ``(..., 7, 3)``; yaw as the centre point's yaw plus the
    weighted mean of the wrapped differences to it."""
    xy = sp.mean(np.moveaxis(points[..., :2], -1, -2))  # (..., 2)
    yaw0 = points[..., 0, 2]
    dyaw = wrap_angle(points[..., 2] - yaw0[..., None])
    yaw = yaw0 + sp.weight_others * np.sum(dyaw[..., 1:], axis=-1)
    return np.concatenate((xy, yaw[..., None]), axis=-1)
