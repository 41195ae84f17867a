import math

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from scipy.stats import chi2

from oracle.numpy_ukf import _sigma_mean
from utpp.frames import wrap_angle
from utpp.kernels.ukf import cholesky_factor, ukf_predict_factored, ukf_predict_into
from utpp.uncertainty.ukf import (
    UkfParameters,
    UkfState,
    nees,
    ukf_predict,
    ukf_update,
)
from utpp.uncertainty.unscented import SigmaPoints
from utpp.vehicles.kinematic import exact_arc_update

WHEELBASE, SPEED, DT = 2.5, 5.0, 0.1
Q = np.diag([0.05**2, 0.05**2, 0.02**2])
R = np.diag([0.5**2, 0.5**2, 0.2**2])
P0 = np.diag([1.0, 1.0, 0.2**2])


def test_nees_is_consistent_over_500_runs():
    """Average NEES per step within the two-sided 95 % chi-square bounds of 3 * runs dof.

    500 runs x 100 steps; the true pose follows the exact arc plus N(0, Q), the filter sees
    z = pose + N(0, R) with the yaw wrapped to [-pi, pi), and the steering turns the vehicle
    through about 5.5 rad, so the measured yaw jumps at the +-pi seam. With the average over
    runs at each step distributed as chi2(3 runs) / runs for a consistent filter, 5 % of steps
    fall outside by chance; the NEES of neighbouring steps is correlated (the estimation errors
    are), so the count fluctuates more than a binomial one and we allow 10 %. The time average
    of the per-step averages has a variance no larger than a single step's (an average of
    equally distributed, correlated variables), so the per-step bounds also hold for it,
    conservatively. Measured: mean 2.9997, 0 of 100 steps outside [2.789, 3.218].
    """
    runs, steps = 500, 100
    rng = np.random.default_rng(2024)
    params = UkfParameters(Q, R)
    truth = np.tile([0.0, 0.0, 0.3], (runs, 1))
    state = UkfState.from_prior(truth + rng.multivariate_normal(np.zeros(3), P0, runs), P0)
    low, high = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    averages = []
    for k in range(steps):
        delta = 0.25 + 0.1 * math.sin(0.1 * k)
        noise = rng.multivariate_normal(np.zeros(3), Q, runs)
        truth = exact_arc_update(truth, delta, SPEED, WHEELBASE, DT) + noise
        state = ukf_predict(state, np.full(runs, delta), SPEED, WHEELBASE, DT, params)
        z = truth + rng.multivariate_normal(np.zeros(3), R, runs)
        z[:, 2] = wrap_angle(z[:, 2])
        state = ukf_update(state, z, params)
        averages.append(float(np.mean(nees(state, truth))))
    averages = np.array(averages)
    assert np.all(truth[:, 2] > math.pi + 1.0)  # every run crossed the yaw = pi seam
    outside = np.mean((averages < low) | (averages > high))
    assert outside <= 0.10
    assert low < np.mean(averages) < high
    # The filter is not trivially conservative: NEES of an over-wide covariance would sit low.
    assert np.mean(averages) > 2.9


def test_zero_process_noise_and_tiny_measurement_noise_tracks_truth():
    rng = np.random.default_rng(5)
    runs = 20
    r = np.diag([1e-6**2, 1e-6**2, 1e-7**2])
    params = UkfParameters(np.zeros((3, 3)), r)
    truth = np.tile([3.0, -1.0, 2.0], (runs, 1))
    state = UkfState.from_prior(truth + rng.normal(0.0, [1.0, 1.0, 0.3], (runs, 3)), P0)
    errors = []
    for k in range(50):
        delta = 0.3 * math.cos(0.2 * k)
        truth = exact_arc_update(truth, delta, SPEED, WHEELBASE, DT)
        state = ukf_predict(state, np.full(runs, delta), SPEED, WHEELBASE, DT, params)
        state = ukf_update(state, truth + rng.normal(0.0, [1e-6, 1e-6, 1e-7], (runs, 3)), params)
        errors.append(np.abs(state.mean - truth))  # neither yaw is wrapped
    errors = np.array(errors)  # (steps, runs, 3)
    assert errors[0].max() < 1e-5  # one update with R << P pulls the estimate to z
    assert errors[5:, :, :2].max() < 5e-6
    assert errors[5:, :, 2].max() < 5e-7
    assert np.all(np.sqrt(np.diagonal(state.cov, axis1=-2, axis2=-1)) < [2e-6, 2e-6, 2e-7])


def test_zero_speed_is_the_linear_kalman_filter():
    # v = 0: the process is x' = x + w (F = I), the measurement z = x + v (H = I): the UKF
    # must be the linear Kalman filter, written out here by hand.
    rng = np.random.default_rng(9)
    runs = 4
    params = UkfParameters(Q, R)
    mean = rng.normal(0.0, 1.0, (runs, 3))
    cov = np.stack([np.diag([0.3, 0.2, 0.05]) + 0.01 * np.ones((3, 3))] * runs)
    state = UkfState(mean, cov)
    for _ in range(10):
        steer = rng.uniform(-0.5, 0.5, runs)
        state = ukf_predict(state, steer, 0.0, WHEELBASE, DT, params)
        cov = cov + Q
        np.testing.assert_allclose(state.mean, mean, rtol=0, atol=1e-14)
        np.testing.assert_allclose(state.cov, cov, rtol=1e-12, atol=1e-15)
        z = mean + rng.normal(0.0, 0.3, (runs, 3))
        state = ukf_update(state, z, params)
        gain = cov @ np.linalg.inv(cov + R)
        mean = mean + np.einsum("rij,rj->ri", gain, z - mean)
        cov = cov - gain @ (cov + R) @ np.swapaxes(gain, 1, 2)
        np.testing.assert_allclose(state.mean, mean, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(state.cov, cov, rtol=1e-10, atol=1e-15)


def test_predict_straight_motion_mean_by_hand():
    # delta = 0, diagonal P: the points along x and y keep the yaw (weight 4/6 with W_0 = 0),
    # the two yaw points are at psi +- sqrt(3) s (weight 1/6 each). So the predicted
    # x = x0 + v T cos(psi) (4/6 + 2/6 cos(sqrt(3) s)), and likewise y with sin.
    s = 0.3
    psi = 0.4
    state = UkfState(np.array([[1.0, 2.0, psi]]), np.diag([0.1, 0.2, s * s])[None])
    out = ukf_predict(state, 0.0, SPEED, WHEELBASE, DT, UkfParameters(Q, R))
    shrink = 4.0 / 6.0 + 2.0 / 6.0 * math.cos(math.sqrt(3.0) * s)
    step = SPEED * DT
    want = [1.0 + step * math.cos(psi) * shrink, 2.0 + step * math.sin(psi) * shrink, psi]
    np.testing.assert_allclose(out.mean[0], want, rtol=0, atol=1e-14)
    assert shrink < 0.96  # a visible second-order effect, not the linearization


def test_predict_agrees_with_filterpy():
    mean = np.array([1.0, -2.0, 0.7])
    a = np.array([[0.4, 0.1, 0.02], [0.0, 0.3, -0.05], [0.0, 0.0, 0.2]])
    cov = a @ a.T
    delta, params = 0.35, UkfParameters(Q, R)
    out = ukf_predict(UkfState(mean[None], cov[None]), delta, SPEED, WHEELBASE, DT, params)

    def fx(x, dt):
        return exact_arc_update(x, delta, SPEED, WHEELBASE, dt)

    def residual(x, y):
        d = np.subtract(x, y)
        d[..., 2] = wrap_angle(d[..., 2])
        return d

    points = MerweScaledSigmaPoints(3, alpha=1.0, beta=2.0, kappa=0.0, subtract=residual)
    ukf = UnscentedKalmanFilter(3, 3, DT, lambda x: x, fx, points, residual_x=residual)
    ukf.x, ukf.P, ukf.Q = mean.copy(), cov.copy(), Q.copy()
    ukf.predict()
    np.testing.assert_allclose(out.mean[0], ukf.x, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(out.cov[0], ukf.P, rtol=1e-10, atol=1e-14)
    assert np.max(np.abs(out.mean[0] - fx(mean, DT))) > 1e-3  # not just f(mean)


def test_yaw_is_handled_on_the_circle():
    params = UkfParameters(Q, R)
    cov = np.diag([0.1, 0.1, 0.3**2])[None]
    near_pi = UkfState(np.array([[0.0, 0.0, math.pi - 0.05]]), cov)
    shifted = UkfState(np.array([[0.0, 0.0, -math.pi - 0.05]]), cov)  # same pose, -2 pi
    a = ukf_predict(near_pi, 0.2, SPEED, WHEELBASE, DT, params)
    b = ukf_predict(shifted, 0.2, SPEED, WHEELBASE, DT, params)
    np.testing.assert_allclose(a.mean[0, :2], b.mean[0, :2], atol=1e-12)
    assert float(wrap_angle(a.mean[0, 2] - b.mean[0, 2])) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(a.cov, b.cov, rtol=1e-10, atol=1e-14)
    # Sigma points wrapped by the caller (a process that wraps) still average correctly.
    sp = SigmaPoints(alpha=1.0)
    pts = sp.points(near_pi.mean, np.linalg.cholesky(cov))
    wrapped = pts.copy()
    wrapped[..., 2] = wrap_angle(wrapped[..., 2])
    assert np.any(wrapped[..., 2] < 0.0)  # some points crossed the seam
    assert float(wrap_angle(_sigma_mean(wrapped, sp)[0, 2] - (math.pi - 0.05))) == pytest.approx(
        0.0, abs=1e-12
    )
    # Update across the seam: mean yaw pi - 0.05, measured -pi + 0.05 (0.1 rad to the left).
    prior = UkfState(np.array([[0.0, 0.0, math.pi - 0.05]]), np.diag([1.0, 1.0, R[2, 2]])[None])
    post = ukf_update(prior, np.array([[0.0, 0.0, -math.pi + 0.05]]), params)
    assert post.mean[0, 2] == pytest.approx(math.pi - 0.05 + 0.5 * 0.1, abs=1e-12)


def test_nees_by_hand():
    state = UkfState(np.array([[0.0, 0.0, 3.1]]), np.diag([4.0, 1.0, 0.01])[None])
    truth = np.array([[2.0, -1.0, -3.1]])  # yaw error 2 pi - 6.2 = 0.0832 rad
    e_yaw = 2.0 * math.pi - 6.2
    assert float(nees(state, truth)[0]) == pytest.approx(1.0 + 1.0 + e_yaw**2 / 0.01, rel=1e-12)


def test_validation():
    with pytest.raises(ValueError, match="process_cov"):
        UkfParameters(np.eye(2), R)
    with pytest.raises(ValueError, match=r"measurement_cov.*symmetric"):
        UkfParameters(Q, np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]))
    with pytest.raises(ValueError, match="positive semidefinite"):
        UkfParameters(-Q, R)
    with pytest.raises(ValueError, match="sigma_points"):
        UkfParameters(Q, R, sigma_points=1.0)
    with pytest.raises(ValueError, match="cov must have shape"):
        UkfState(np.zeros((2, 3)), np.zeros((3, 3, 3)))
    bad = UkfState(np.zeros((2, 3)), np.stack([np.eye(3), np.diag([1.0, -1.0, 1.0])]))
    with pytest.raises(ValueError, match=r"Cholesky failed\) for run 1"):
        ukf_predict(bad, 0.0, SPEED, WHEELBASE, DT, UkfParameters(Q, R))
    good = UkfState.from_prior(np.zeros(3), np.eye(3), runs=2)
    assert good.mean.shape == (2, 3) and good.cov.shape == (2, 3, 3)
    with pytest.raises(ValueError, match="z must have shape"):
        ukf_update(good, np.zeros(3), UkfParameters(Q, R))
    with pytest.raises(ValueError, match="dt"):
        ukf_predict(good, 0.0, SPEED, WHEELBASE, 0.0, UkfParameters(Q, R))


def test_a_singular_covariance_does_not_change_its_neighbours_nees():
    """The jitter of a factor that fails is that matrix's alone: a healthy run's NEES is the
    same bytes alone and beside a run whose covariance is singular."""
    healthy = np.array([[4.0, 0.5, 0.01], [0.5, 1.0, 0.0], [0.01, 0.0, 0.01]])
    singular = np.diag([0.0, 1.0, 0.01])  # an x variance that rounded to 0
    truth = np.array([[0.3, -0.2, 0.05], [0.0, 0.1, 0.0]])
    alone = nees(UkfState(np.zeros((1, 3)), healthy[None]), truth[:1])
    both = nees(UkfState(np.zeros((2, 3)), np.stack([healthy, singular])), truth)
    assert both[0] == alone[0] and np.isfinite(both[1])


def test_predict_from_the_controllers_factor_is_the_predict_bit_for_bit():
    # the closed loop predicts from the factor cholesky_factor made for its controller
    rng = np.random.default_rng(3)
    q = np.diag([1e-4, 2e-4, 1e-5])
    for trial in range(200):
        a = rng.normal(size=(3, 3))
        cov = a @ a.T * rng.uniform(1e-6, 1.0)
        if trial % 5 == 0:  # singular: a zero variance (the jittered factor)
            cov[0, :] = cov[:, 0] = 0.0
        mean = rng.normal(size=3) * 10.0
        args = (rng.normal(0.0, 0.3), rng.uniform(0.5, 8.0), 2.7, 0.1, 1, q, 1e-3, 2.0, 0.0)
        want_mean, want_cov = np.empty(3), np.empty((3, 3))
        got_mean, got_cov = np.empty(3), np.empty((3, 3))
        factor = np.empty((3, 3))
        ok_f = cholesky_factor(cov, factor)
        ok_w = ukf_predict_into(mean, cov, *args, want_mean, want_cov, np.empty((12, 3)))
        ok_g = ukf_predict_factored(mean, factor, *args, got_mean, got_cov, np.empty((12, 3)))
        assert ok_f == ok_w == ok_g
        np.testing.assert_array_equal(got_mean, want_mean)
        np.testing.assert_array_equal(got_cov, want_cov)
    factor[:, :] = np.nan  # a failed factor fails the prediction, outputs unchanged
    got_mean[:] = 7.0
    assert not ukf_predict_factored(mean, factor, *args, got_mean, got_cov, np.empty((12, 3)))
    assert np.all(got_mean == 7.0)
