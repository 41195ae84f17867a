"""Compiled scalar pose UKF of one run (Julier and Uhlmann 1997; Wan and van der Merwe 2000).

Transcription of :mod:`utpp.uncertainty.ukf` (:func:`~utpp.uncertainty.ukf.ukf_predict`,
:func:`~utpp.uncertainty.ukf.ukf_update`, ``_sigma_mean``, ``_deviation``, ``_cholesky``,
``_symmetric``) and of the sigma-point rule :class:`utpp.uncertainty.unscented.SigmaPoints` for one
run: the state is the rear-axle pose ``(x [m], y [m], yaw [rad])`` with its 3 x 3
covariance [m^2, m^2, rad^2].

Angles as in :mod:`utpp.uncertainty.ukf`: yaw deviations and the innovation's yaw are wrapped to
``[-pi, pi)`` with ``(a + pi) % (2 pi) - pi`` (:func:`utpp.frames.wrap_angle`), the yaw mean
of the sigma points is the centre point's yaw plus the weighted mean of the wrapped
differences to it, and the state's yaw itself is never wrapped.

Errors: compiled code cannot raise the NumPy version's messages, so a failed Cholesky
factorization (a covariance that is not positive definite) is reported as a ``False``
status; the caller raises. The inputs are assumed validated (finite, ``dt > 0``,
``wheelbase > 0``, a valid sigma-point rule), as the public functions check them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import VehicleModel
from utpp.kernels.jit import KERNEL
from utpp.kernels.vehicle import apply_chord, arc_chord, step

__all__ = [
    "SCRATCH_ROWS",
    "cholesky3",
    "cholesky_factor",
    "ukf_predict",
    "ukf_predict_factored",
    "ukf_predict_into",
    "ukf_update",
    "ukf_update_into",
    "wrap_angle",
]

_DIM = 3  # pose dimension L
_POINTS = 2 * _DIM + 1  # sigma points
SCRATCH_ROWS = 4 * _DIM
"""Rows (of 3) of the scratch array of the ``_into`` kernels: the sigma points' 7, or the
update's four 3 x 3 matrices."""


@njit(**KERNEL)
def _cholesky_lower(
    a00: float, a10: float, a11: float, a20: float, a21: float, a22: float
) -> tuple[bool, float, float, float, float, float, float]:
    """Unblocked lower Cholesky of a 3 x 3 matrix from its lower triangle.

    The column algorithm of OpenBLAS's ``potf2`` (which NumPy's bundled OpenBLAS runs for a
    3 x 3): ``l_jj = sqrt(a_jj - sum_k l_jk^2)``, failing when the pivot is not ``> 0``, and
    ``l_ij = (a_ij - sum_k l_ik l_jk) * (1 / l_jj)``. A NaN pivot also fails here (as in
    reference LAPACK's ``potrf2``; OpenBLAS would return NaNs without an error).
    Returns ``(ok, l00, l10, l11, l20, l21, l22)``.
    """
    nan = math.nan
    d = a00
    if not d > 0.0:
        return False, nan, nan, nan, nan, nan, nan
    l00 = math.sqrt(d)
    r = 1.0 / l00
    l10 = a10 * r
    l20 = a20 * r
    d = a11 - l10 * l10
    if not d > 0.0:
        return False, nan, nan, nan, nan, nan, nan
    l11 = math.sqrt(d)
    l21 = (a21 - l20 * l10) * (1.0 / l11)
    d = a22 - (l20 * l20 + l21 * l21)
    if not d > 0.0:
        return False, nan, nan, nan, nan, nan, nan
    l22 = math.sqrt(d)
    return True, l00, l10, l11, l20, l21, l22


@njit(**KERNEL)
def _store_lower(
    out: np.ndarray,
    ok: bool,
    l00: float,
    l10: float,
    l11: float,
    l20: float,
    l21: float,
    l22: float,
) -> None:
    """Write a lower-triangular 3 x 3 factor into ``out`` (upper triangle zero); all NaN if
    the factorization failed (``ok`` false)."""
    if not ok:
        out[:, :] = math.nan
        return
    out[0, 0], out[0, 1], out[0, 2] = l00, 0.0, 0.0
    out[1, 0], out[1, 1], out[1, 2] = l10, l11, 0.0
    out[2, 0], out[2, 1], out[2, 2] = l20, l21, l22


@njit(**KERNEL)
def cholesky3(a: np.ndarray, out: np.ndarray) -> bool:
    """Lower Cholesky factor ``L`` (``a = L L^T``) of a 3 x 3 matrix, as
    ``estimation._cholesky``.

    Only the lower triangle of ``a`` is read (as LAPACK's ``potrf``); ``out`` may be ``a``
    (in place). There is no jitter: a matrix that is not positive definite, including a
    singular one such as a covariance with a zero variance, fails, where
    ``estimation._cholesky`` raises ``ValueError``.

    Parameters
    ----------
    a : ndarray, shape (3, 3)
        Symmetric matrix (a covariance [m^2, m^2, rad^2]).
    out : ndarray, shape (3, 3)
        Receives ``L`` with a zero upper triangle, or NaNs on failure.

    Returns
    -------
    bool
        ``True`` on success, ``False`` if a pivot is not ``> 0`` (not positive definite, or
        NaN input); the caller raises.
    """
    ok, l00, l10, l11, l20, l21, l22 = _cholesky_lower(
        a[0, 0], a[1, 0], a[1, 1], a[2, 0], a[2, 1], a[2, 2]
    )
    _store_lower(out, ok, l00, l10, l11, l20, l21, l22)
    return ok


@njit(**KERNEL)
def _jittered_cholesky(a00, a10, a11, a20, a21, a22):
    """The lower Cholesky factor, or where that fails (a variance that rounded to 0, as the
    x variance of a filter measuring with the paper's sigma_x = 0), the factor of the matrix
    plus ``(1e-12 trace + 1e-300) I`` (the rule of :func:`utpp.uncertainty.ukf.ukf_predict`)."""
    ok, l00, l10, l11, l20, l21, l22 = _cholesky_lower(a00, a10, a11, a20, a21, a22)
    if not ok:
        jitter = 1e-12 * (a00 + a11 + a22) + 1e-300
        ok, l00, l10, l11, l20, l21, l22 = _cholesky_lower(
            a00 + jitter, a10, a11 + jitter, a20, a21, a22 + jitter
        )
    return ok, l00, l10, l11, l20, l21, l22


@njit(**KERNEL)
def cholesky_factor(cov: np.ndarray, out: np.ndarray) -> bool:
    """Covariance factor handed to the controllers, as ``simulate._cholesky`` for one run.

    The lower Cholesky factor of ``cov``; if that fails (e.g. a singular covariance with a
    zero variance), the factor of ``cov + (1e-12 trace(cov) + 1e-300) I``. ``out`` may be
    ``cov``.

    ``simulate._cholesky`` factors the whole batch at once, so one failing run makes it
    jitter *every* run of the batch; this per-run kernel jitters only the runs that fail
    (a difference of ~1e-12 relative in the other runs' factors).

    Parameters
    ----------
    cov : ndarray, shape (3, 3)
        Covariance [m^2, m^2, rad^2], symmetric positive semidefinite; lower triangle read.
    out : ndarray, shape (3, 3)
        Receives the factor (NaNs on failure).

    Returns
    -------
    bool
        ``False`` if even the jittered matrix is not positive definite (where
        ``simulate._cholesky`` raises ``numpy.linalg.LinAlgError``).
    """
    a00, a10, a11 = cov[0, 0], cov[1, 0], cov[1, 1]
    a20, a21, a22 = cov[2, 0], cov[2, 1], cov[2, 2]
    ok, l00, l10, l11, l20, l21, l22 = _cholesky_lower(a00, a10, a11, a20, a21, a22)
    if not ok:
        jitter = 1e-12 * (a00 + a11 + a22) + 1e-300
        ok, l00, l10, l11, l20, l21, l22 = _cholesky_lower(
            a00 + jitter, a10, a11 + jitter, a20, a21, a22 + jitter
        )
    _store_lower(out, ok, l00, l10, l11, l20, l21, l22)
    return ok


@njit(**KERNEL)
def ukf_predict_into(
    mean: np.ndarray,
    cov: np.ndarray,
    steer: float,
    speed: float,
    wheelbase: float,
    dt: float,
    model: int,
    process_cov: np.ndarray,
    alpha: float,
    beta: float,
    kappa: float,
    out_mean: np.ndarray,
    out_cov: np.ndarray,
    scratch: np.ndarray,
) -> bool:
    """Propagate one run's pose estimate over one period (``estimation.ukf_predict``).

    Sigma points (:meth:`utpp.uncertainty.unscented.SigmaPoints.points`): ``X_0 = m`` and
    ``m +- sqrt(L + lambda) S_j`` for the columns of the lower Cholesky factor ``S`` of ``P``
    (:func:`cholesky3`), ordered ``+S_0, -S_0, +S_1, ...``, with
    ``L + lambda = alpha^2 (L + kappa)``. Each is moved by :func:`utpp.kernels.vehicle.step`
    (``model``; :mod:`utpp.uncertainty.ukf` always uses the exact arc, code 1). The predicted mean
    is ``Y_0 + W sum_i (Y_i - Y_0)`` with ``W = 1 / (2 (L + lambda))``, the yaw differences
    wrapped; ``P' = sym(sum_i Wc_i D_i D_i^T) + Q`` with the deviations ``D_i = Y_i - m'``
    (yaw wrapped), ``Wc_0 = 1 - L / (L + lambda) + (1 - alpha^2 + beta)``, ``Wc_i = W``.

    Parameters
    ----------
    mean : ndarray, shape (3,)
        Estimated pose ``(x, y, yaw)`` at ``t`` [m, m, rad].
    cov : ndarray, shape (3, 3)
        Its covariance [m^2, m^2, rad^2] (lower triangle read by the factorization).
    steer : float
        Steering ``delta`` held over the period [rad].
    speed, wheelbase, dt : float
        ``v`` [m/s], ``L_V`` [m] (> 0), ``T`` [s] (> 0).
    model : int
        Vehicle model code (:class:`utpp.kernels.codes.VehicleModel`).
    process_cov : ndarray, shape (3, 3)
        ``Q`` [m^2, m^2, rad^2].
    alpha, beta, kappa : float
        Sigma-point rule (:class:`utpp.uncertainty.unscented.SigmaPoints`).
    out_mean : ndarray, shape (3,)
        Receives the mean at ``t + T``; may be ``mean``.
    out_cov : ndarray, shape (3, 3)
        Receives the covariance at ``t + T``; may be ``cov``.
    scratch : ndarray, shape (>= SCRATCH_ROWS, 3)
        Work space (the moved sigma points), so that the step loop allocates nothing.

    Returns
    -------
    bool
        ``False`` if ``cov`` is not positive definite (``estimation.ukf_predict`` raises
        ``ValueError``); the outputs are then left unchanged.

    References
    ----------
    Paper eq. 4, 5, 38, 39; E. A. Wan and R. van der Merwe, "The unscented Kalman filter for
    nonlinear estimation", 2000.
    """
    ok, l00, l10, l11, l20, l21, l22 = _jittered_cholesky(
        cov[0, 0], cov[1, 0], cov[1, 1], cov[2, 0], cov[2, 1], cov[2, 2]
    )
    if not ok:
        return False
    _predict(
        mean, l00, l10, l11, l20, l21, l22, steer, speed, wheelbase, dt, model, process_cov,
        alpha, beta, kappa, out_mean, out_cov, scratch,
    )  # fmt: skip
    return True


@njit(**KERNEL)
def ukf_predict_factored(
    mean: np.ndarray,
    factor: np.ndarray,
    steer: float,
    speed: float,
    wheelbase: float,
    dt: float,
    model: int,
    process_cov: np.ndarray,
    alpha: float,
    beta: float,
    kappa: float,
    out_mean: np.ndarray,
    out_cov: np.ndarray,
    scratch: np.ndarray,
) -> bool:
    """:func:`ukf_predict_into` from the covariance's factor made by
    :func:`cholesky_factor` (the same factor, bit for bit, as ``ukf_predict_into`` makes
    itself): a loop that factors the corrected covariance for its controller factors it
    once. ``factor`` (3, 3) is lower-triangular, NaN where :func:`cholesky_factor` failed:
    then ``False`` and the outputs unchanged, as ``ukf_predict_into``."""
    l00, l10, l11 = factor[0, 0], factor[1, 0], factor[1, 1]
    l20, l21, l22 = factor[2, 0], factor[2, 1], factor[2, 2]
    if math.isnan(l00):
        return False
    _predict(
        mean, l00, l10, l11, l20, l21, l22, steer, speed, wheelbase, dt, model, process_cov,
        alpha, beta, kappa, out_mean, out_cov, scratch,
    )  # fmt: skip
    return True


@njit(**KERNEL, inline="always")
def _predict(
    mean, l00, l10, l11, l20, l21, l22, steer, speed, wheelbase, dt, model, process_cov,
    alpha, beta, kappa, out_mean, out_cov, scratch,
):  # fmt: skip
    """The body of :func:`ukf_predict_into` after the factorization ``S = (l_ij)``."""
    a2 = alpha * alpha
    scale = a2 * (_DIM + kappa)  # L + lambda
    root = math.sqrt(scale)
    w = 1.0 / (2.0 * scale)
    wc0 = (1.0 - _DIM / scale) + (1.0 - a2 + beta)
    m0, m1, m2 = mean[0], mean[1], mean[2]
    # Columns of sqrt(L + lambda) S: column j is (S[0, j], S[1, j], S[2, j]).
    c00, c10, c20 = root * l00, root * l10, root * l20
    c11, c21 = root * l11, root * l21
    c22 = root * l22
    moved = scratch[:_POINTS]
    # the exact arc's chord depends on the steering only: once for all points
    forward, left, beta = arc_chord(steer, speed, wheelbase, dt)
    for i in range(_POINTS):
        if i == 0:
            dx, dy, dyaw = 0.0, 0.0, 0.0
        else:
            j = (i - 1) // 2
            if j == 0:
                dx, dy, dyaw = c00, c10, c20
            elif j == 1:
                dx, dy, dyaw = 0.0, c11, c21
            else:
                dx, dy, dyaw = 0.0, 0.0, c22
            if i % 2 == 0:
                dx, dy, dyaw = -dx, -dy, -dyaw
        if model == VehicleModel.EXACT:
            x, y, yaw = apply_chord(m0 + dx, m1 + dy, m2 + dyaw, forward, left, beta)
        else:
            x, y, yaw = step(model, m0 + dx, m1 + dy, m2 + dyaw, steer, speed, wheelbase, dt)
        moved[i, 0], moved[i, 1], moved[i, 2] = x, y, yaw
    # Weighted mean (estimation._sigma_mean): centre plus W times the summed differences.
    sx, sy, syaw = 0.0, 0.0, 0.0
    for i in range(1, _POINTS):
        sx += moved[i, 0] - moved[0, 0]
        sy += moved[i, 1] - moved[0, 1]
        syaw += wrap_angle(moved[i, 2] - moved[0, 2])
    n0 = moved[0, 0] + w * sx
    n1 = moved[0, 1] + w * sy
    n2 = moved[0, 2] + w * syaw
    # Covariance of the deviations (estimation._deviation), exactly symmetric as summed here.
    p00, p01, p02, p11, p12, p22 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(_POINTS):
        d0 = moved[i, 0] - n0
        d1 = moved[i, 1] - n1
        d2 = wrap_angle(moved[i, 2] - n2)
        wi = wc0 if i == 0 else w
        p00 += wi * (d0 * d0)
        p01 += wi * (d0 * d1)
        p02 += wi * (d0 * d2)
        p11 += wi * (d1 * d1)
        p12 += wi * (d1 * d2)
        p22 += wi * (d2 * d2)
    q = process_cov
    out_mean[0], out_mean[1], out_mean[2] = n0, n1, n2
    out_cov[0, 0], out_cov[0, 1], out_cov[0, 2] = p00 + q[0, 0], p01 + q[0, 1], p02 + q[0, 2]
    out_cov[1, 0], out_cov[1, 1], out_cov[1, 2] = p01 + q[1, 0], p11 + q[1, 1], p12 + q[1, 2]
    out_cov[2, 0], out_cov[2, 1], out_cov[2, 2] = p02 + q[2, 0], p12 + q[2, 1], p22 + q[2, 2]


@njit(**KERNEL)
def ukf_update_into(
    mean: np.ndarray,
    cov: np.ndarray,
    z: np.ndarray,
    meas_cov: np.ndarray,
    alpha: float,
    beta: float,
    kappa: float,
    out_mean: np.ndarray,
    out_cov: np.ndarray,
    scratch: np.ndarray,
) -> bool:
    """Correct one run's estimate with a direct pose measurement (``estimation.ukf_update``).

    The measurement function is the identity, which the unscented transform reproduces
    exactly, so the update is the linear Kalman update (as in :mod:`utpp.uncertainty.ukf`; the
    sigma-point rule ``alpha, beta, kappa`` does not enter, and is accepted for a uniform
    interface): ``S = sym(P + R)`` with lower Cholesky factor ``C`` (:func:`cholesky3`),
    ``K = (C^-T (C^-1 P))^T = P S^-1``, innovation ``nu = z - m`` (yaw wrapped),
    ``m' = m + K nu`` and the Joseph form ``P' = sym((I - K) P (I - K)^T + K R K^T)``.

    Parameters
    ----------
    mean : ndarray, shape (3,)
        Predicted pose ``(x, y, yaw)`` [m, m, rad].
    cov : ndarray, shape (3, 3)
        Its covariance ``P`` [m^2, m^2, rad^2].
    z : ndarray, shape (3,)
        Measured pose [m, m, rad]; the yaw may be wrapped or not.
    meas_cov : ndarray, shape (3, 3)
        ``R`` [m^2, m^2, rad^2].
    alpha, beta, kappa : float
        Sigma-point rule (unused, see above).
    out_mean : ndarray, shape (3,)
        Receives the corrected mean; may be ``mean``.
    out_cov : ndarray, shape (3, 3)
        Receives the corrected covariance; may be ``cov``.

    Returns
    -------
    bool
        ``False`` if ``P + R`` is not positive definite (``estimation.ukf_update`` raises
        ``ValueError``); the outputs are then left unchanged.
    """
    p, r = cov, meas_cov
    # S = sym(P + R), lower triangle (the only part the factorization reads).
    s00 = 0.5 * ((p[0, 0] + r[0, 0]) + (p[0, 0] + r[0, 0]))
    s10 = 0.5 * ((p[1, 0] + r[1, 0]) + (p[0, 1] + r[0, 1]))
    s11 = 0.5 * ((p[1, 1] + r[1, 1]) + (p[1, 1] + r[1, 1]))
    s20 = 0.5 * ((p[2, 0] + r[2, 0]) + (p[0, 2] + r[0, 2]))
    s21 = 0.5 * ((p[2, 1] + r[2, 1]) + (p[1, 2] + r[1, 2]))
    s22 = 0.5 * ((p[2, 2] + r[2, 2]) + (p[2, 2] + r[2, 2]))
    ok, c00, c10, c11, c20, c21, c22 = _jittered_cholesky(s00, s10, s11, s20, s21, s22)
    if not ok:
        return False
    # C^-1 (lower triangular) by forward substitution.
    ci = scratch[0:3]
    ci[0, 0] = 1.0 / c00
    ci[1, 1] = 1.0 / c11
    ci[2, 2] = 1.0 / c22
    ci[1, 0] = -(c10 * ci[0, 0]) / c11
    ci[2, 1] = -(c21 * ci[1, 1]) / c22
    ci[2, 0] = -(c20 * ci[0, 0] + c21 * ci[1, 0]) / c22
    ci[0, 1], ci[0, 2], ci[1, 2] = 0.0, 0.0, 0.0
    # W = C^-1 P, then K^T = C^-T W (C^-1 is lower, C^-T upper).
    wp = scratch[3:6]
    for i in range(_DIM):
        for j in range(_DIM):
            acc = 0.0
            for k in range(i + 1):
                acc += ci[i, k] * p[k, j]
            wp[i, j] = acc
    gain = scratch[6:9]  # gain[i, j] = K[i, j] = (C^-T W)[j, i]
    for j in range(_DIM):
        for i in range(_DIM):
            acc = 0.0
            for k in range(j, _DIM):
                acc += ci[k, j] * wp[k, i]
            gain[i, j] = acc
    nu0 = z[0] - mean[0]
    nu1 = z[1] - mean[1]
    nu2 = wrap_angle(z[2] - mean[2])
    n0 = mean[0] + (gain[0, 0] * nu0 + gain[0, 1] * nu1 + gain[0, 2] * nu2)
    n1 = mean[1] + (gain[1, 0] * nu0 + gain[1, 1] * nu1 + gain[1, 2] * nu2)
    n2 = mean[2] + (gain[2, 0] * nu0 + gain[2, 1] * nu1 + gain[2, 2] * nu2)
    # Joseph form: (I - K) P (I - K)^T + K R K^T; rows of (I - K) P and K R first.
    ap = scratch[3:6]  # W is no longer needed
    kr = scratch[9:12]
    for i in range(_DIM):
        for j in range(_DIM):
            acc_ap = 0.0
            acc_kr = 0.0
            for k in range(_DIM):
                a_ik = (1.0 if i == k else 0.0) - gain[i, k]
                acc_ap += a_ik * p[k, j]
                acc_kr += gain[i, k] * r[k, j]
            ap[i, j] = acc_ap
            kr[i, j] = acc_kr
    new = scratch[0:3]  # C^-1 is no longer needed
    for i in range(_DIM):
        for j in range(_DIM):
            acc_apa = 0.0
            acc_krk = 0.0
            for k in range(_DIM):
                a_jk = (1.0 if j == k else 0.0) - gain[j, k]
                acc_apa += ap[i, k] * a_jk
                acc_krk += kr[i, k] * gain[j, k]
            new[i, j] = acc_apa + acc_krk
    out_mean[0], out_mean[1], out_mean[2] = n0, n1, n2
    for i in range(_DIM):
        for j in range(i, _DIM):
            v = 0.5 * (new[i, j] + new[j, i])
            out_cov[i, j] = v
            out_cov[j, i] = v
    return True


@njit(cache=True)
def ukf_predict(
    mean, cov, steer, speed, wheelbase, dt, model, process_cov, alpha, beta, kappa,
    out_mean, out_cov,
):  # fmt: skip
    """:func:`ukf_predict_into` with its own scratch array."""
    scratch = np.empty((SCRATCH_ROWS, _DIM))
    return ukf_predict_into(
        mean, cov, steer, speed, wheelbase, dt, model, process_cov, alpha, beta, kappa,
        out_mean, out_cov, scratch,
    )  # fmt: skip


@njit(cache=True)
def ukf_update(mean, cov, z, meas_cov, alpha, beta, kappa, out_mean, out_cov):
    """:func:`ukf_update_into` with its own scratch array."""
    scratch = np.empty((SCRATCH_ROWS, _DIM))
    return ukf_update_into(mean, cov, z, meas_cov, alpha, beta, kappa, out_mean, out_cov, scratch)


@njit(cache=True)
def ukf_predict_many(
    mean, cov, steer, speed, wheelbase, dt, model, process_cov, alpha, beta, kappa,
    out_mean, out_cov,
):  # fmt: skip
    """:func:`ukf_predict_into` for every run of a batch: ``mean`` (n, 3), ``cov`` (n, 3, 3),
    ``steer`` and ``speed`` (n,), into ``out_mean`` and ``out_cov``. Each run is factored on
    its own (a failing covariance is jittered or refused for that run alone). Returns the
    index of the first run whose covariance is not positive definite, or -1."""
    scratch = np.empty((SCRATCH_ROWS, _DIM))
    for i in range(mean.shape[0]):
        ok = ukf_predict_into(
            mean[i], cov[i], steer[i], speed[i], wheelbase, dt, model, process_cov, alpha,
            beta, kappa, out_mean[i], out_cov[i], scratch,
        )  # fmt: skip
        if not ok:
            return i
    return -1


@njit(cache=True)
def ukf_update_many(mean, cov, z, meas_cov, alpha, beta, kappa, out_mean, out_cov):
    """:func:`ukf_update_into` for every run of a batch (shapes as :func:`ukf_predict_many`,
    ``z`` (n, 3)). Returns the index of the first run whose ``P + R`` is not positive
    definite, or -1."""
    scratch = np.empty((SCRATCH_ROWS, _DIM))
    for i in range(mean.shape[0]):
        ok = ukf_update_into(
            mean[i], cov[i], z[i], meas_cov, alpha, beta, kappa, out_mean[i], out_cov[i], scratch
        )
        if not ok:
            return i
    return -1
