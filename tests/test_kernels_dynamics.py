"""The compiled vehicle, actuator and UKF kernels against their readable NumPy references
(tests/oracle/numpy_vehicle.py, numpy_ukf.py), and the public functions that call them.

Tolerances: ``close(a, b, tol)`` asserts ``|a - b| <= tol * max(1, max|b|)`` element-wise, i.e.
absolute for quantities of order 1 or less (yaw, steering, speeds) and relative to the largest
entry for larger ones (positions up to ~100 m). Covariances and their factors are compared with
``|a - b| <= tol * max|b|``, relative to their largest entry, since their entries can be far
below 1 m^2. Single steps use ``tol = 1e-12``, the 200-step filter sequence ``1e-9``. Where the
kernel does pure arithmetic without transcendental functions (wrapping, the actuator) the
results are bitwise equal and asserted so.
"""

import math
from unittest import mock

import numpy as np
import pytest
from numba import njit

from oracle import numpy_ukf as estimation
from oracle.numpy_simulate import _cholesky as simulate_cholesky
from oracle.numpy_vehicle import actuator_steering, exact_arc_update, paper_update, regulated_speed
from utpp.frames import wrap_angle
from utpp.kernels import ukf as kukf
from utpp.kernels import vehicle as kveh
from utpp.kernels.codes import VehicleModel
from utpp.uncertainty.ukf import UkfParameters, UkfState
from utpp.uncertainty.unscented import SigmaPoints
from utpp.vehicles.kinematic import Actuator

SINGLE = 1e-12
SEQUENCE = 1e-9


def close(actual, reference, tol):
    actual, reference = np.asarray(actual), np.asarray(reference)
    scale = max(1.0, float(np.max(np.abs(reference))))
    np.testing.assert_allclose(actual, reference, rtol=0.0, atol=tol * scale)


def close_matrix(actual, reference, tol):
    actual, reference = np.asarray(actual), np.asarray(reference)
    scale = float(np.max(np.abs(reference)))
    np.testing.assert_allclose(actual, reference, rtol=0.0, atol=tol * scale)


def random_poses(rng, n):
    return np.column_stack(
        (rng.uniform(-100, 100, n), rng.uniform(-100, 100, n), rng.uniform(-10, 10, n))
    )


def random_spd(rng, scales=(1.0, 1.0, 0.2), floor=1e-6):
    """A random symmetric positive definite covariance, condition number ~<= 1e6."""
    a = rng.normal(size=(3, 3)) * np.asarray(scales)[:, None]
    m = a @ a.T + floor * np.diag(np.square(scales))
    return 0.5 * (m + m.T)


# --- vehicle -------------------------------------------------------------------------------


def test_wrap_angle_is_bitwise_frames_wrap_angle():
    rng = np.random.default_rng(1)
    a = np.concatenate(
        (
            rng.uniform(-50.0, 50.0, 2000),
            [0.0, -0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, -math.pi - 1e-17],
            [math.nextafter(math.pi, 0.0), math.nextafter(-math.pi, 0.0), 1e-300, -1e-300],
        )
    )
    got = np.array([kukf.wrap_angle(x) for x in a])
    np.testing.assert_array_equal(got, wrap_angle(a))


def test_sinc_matches_numpy():
    rng = np.random.default_rng(2)
    x = np.concatenate((rng.uniform(-3.0, 3.0, 500), [0.0, -0.0, 1e-12, -1e-300, 5e-324, 1.0]))
    got = np.array([kveh.sinc(v) for v in x])
    close(got, np.sinc(x), SINGLE)
    assert kveh.sinc(0.0) == 1.0
    assert math.isnan(kveh.sinc(math.nan))


@pytest.mark.parametrize(
    ("kernel", "reference"),
    [(kveh.paper_update, paper_update), (kveh.exact_arc_update, exact_arc_update)],
)
def test_pose_updates_match_numpy_on_random_inputs(kernel, reference):
    rng = np.random.default_rng(3)
    n = 500
    poses = random_poses(rng, n)
    steer = rng.uniform(-1.5, 1.5, n)
    speed = rng.uniform(0.0, 30.0, n)
    wheelbase = rng.uniform(0.3, 6.0, n)
    dt = rng.uniform(1e-3, 0.5, n)
    for i in range(n):
        got = kernel(*poses[i], steer[i], speed[i], wheelbase[i], dt[i])
        want = reference(poses[i], steer[i], speed[i], wheelbase[i], dt[i])
        close(got, want, SINGLE)


@pytest.mark.parametrize(
    ("kernel", "reference"),
    [(kveh.paper_update, paper_update), (kveh.exact_arc_update, exact_arc_update)],
)
@pytest.mark.parametrize("steer", [0.0, -0.0, 1e-12, -1e-12, 1e-300])
def test_pose_updates_at_zero_and_tiny_steering(kernel, reference, steer):
    rng = np.random.default_rng(4)
    for pose in random_poses(rng, 50):
        got = np.array(kernel(*pose, steer, 7.0, 2.5, 0.1))
        close(got, reference(pose, steer, 7.0, 2.5, 0.1), SINGLE)
        # Straight driving to ~1e-13 m (the chord bends by v T beta / 2, beta <= 3e-13 rad).
        close(got[:2], pose[:2] + 0.7 * np.array([math.cos(pose[2]), math.sin(pose[2])]), SINGLE)
    if steer == 0.0:
        # steer = 0 exactly: the exact arc's chord is exactly (v T, 0) (sinc(0) = 1).
        assert kveh.exact_arc_update(0.0, 0.0, 0.0, steer, 7.0, 2.5, 0.1) == (
            7.0 * 0.1,
            0.0,
            0.0,
        )


@pytest.mark.parametrize("kernel", [kveh.paper_update, kveh.exact_arc_update])
def test_pose_updates_at_zero_speed_keep_the_pose(kernel):
    rng = np.random.default_rng(5)
    for pose in random_poses(rng, 50):
        steer = float(rng.uniform(-1.5, 1.5))
        assert kernel(*pose, steer, 0.0, 2.5, 0.1) == tuple(pose)


def test_step_dispatches_on_the_model_code():
    assert (VehicleModel.PAPER, VehicleModel.EXACT) == (0, 1)
    args = (1.0, -2.0, 0.4, 0.3, 5.0, 2.5, 0.1)
    assert kveh.step(VehicleModel.PAPER, *args) == kveh.paper_update(*args)
    assert kveh.step(VehicleModel.EXACT, *args) == kveh.exact_arc_update(*args)
    assert all(math.isnan(v) for v in kveh.step(7, *args))


@pytest.mark.parametrize("max_steer", [None, 0.2, 0.6])
@pytest.mark.parametrize("max_rate", [None, 0.5, 3.0])
def test_actuator_steering_is_bitwise_actuator(max_steer, max_rate):
    rng = np.random.default_rng(6)
    n = 400
    command = rng.uniform(-1.2, 1.2, n)
    previous = rng.uniform(-0.6, 0.6, n)
    previous[:20] = 0.0  # the first step, limited relative to straight wheels
    dt = rng.uniform(1e-3, 0.3, n)
    actuator = Actuator(max_steer=max_steer, max_steer_rate=max_rate)
    ms = math.inf if max_steer is None else max_steer
    mr = math.inf if max_rate is None else max_rate
    for i in range(n):
        want = float(actuator_steering(command[i], previous[i], dt[i], max_steer, max_rate))
        assert kveh.actuator_steering(command[i], previous[i], dt[i], ms, mr) == want
    # the public Actuator runs the kernel on the whole batch at once (one dt per call)
    got = actuator.steering(command, previous, 0.1)
    want = actuator_steering(command, previous, 0.1, max_steer, max_rate)
    assert np.array_equal(got, want)


def test_actuator_steering_without_rate_limit_returns_the_command_exactly():
    # previous + (command - previous) != command in floating point: None must skip the step.
    command, previous = 0.1, 0.7
    assert previous + (command - previous) != command
    assert float(Actuator().steering(command, previous, 0.1)) == command
    assert kveh.actuator_steering(command, previous, 0.1, math.inf, math.inf) == command


def test_regulated_speed_matches_actuator():
    rng = np.random.default_rng(7)
    n = 400
    steer = np.concatenate(
        (rng.uniform(-1.4, 1.4, n), [0.0, -0.0, 1e-12, -1e-12, 1e-320, math.nan])
    )
    for radius, v_min in [(0.0, 0.5), (4.0, 0.5), (20.0, 2.0), (1e-10, 0.5)]:
        actuator = Actuator(regulated_min_radius=radius, regulated_min_speed=v_min)
        for speed in (0.3, 8.0):
            with np.errstate(over="ignore"):  # wheelbase / (R_min tan 1e-320) overflows to inf
                want = regulated_speed(steer, speed, 2.5, radius, v_min)
            assert np.array_equal(
                actuator.speed(steer, speed, 2.5),
                np.asarray([kveh.regulated_speed(d, speed, 2.5, radius, v_min) for d in steer]),
            )
            got = np.array([kveh.regulated_speed(d, speed, 2.5, radius, v_min) for d in steer])
            close(got, want, SINGLE)
            # tan is the only transcendental function; the clipping itself is exact.
            assert np.array_equal(got[n:], want[n:])


def test_regulated_speed_edge_cases():
    # steer = 0: infinite radius, the full speed (or v_min if that is higher).
    assert kveh.regulated_speed(0.0, 8.0, 2.5, 4.0, 0.5) == 8.0
    assert kveh.regulated_speed(0.0, 0.3, 2.5, 4.0, 0.5) == 0.5
    # R_min t underflows to 0: NumPy's division gives inf, the compiled one must not raise.
    assert kveh.regulated_speed(1e-320, 8.0, 2.5, 1e-10, 0.5) == 8.0
    # A NaN steering is "straight" for np.where(t > 0, ...), so the full speed.
    assert kveh.regulated_speed(math.nan, 8.0, 2.5, 4.0, 0.5) == 8.0
    # Off (R_min = 0): the speed as is, even below v_min.
    assert kveh.regulated_speed(1.0, 0.3, 2.5, 0.0, 0.5) == 0.3
    # Tight turn: v L / (R_min tan delta) = 8 * 2.5 / (4 tan 1).
    close(kveh.regulated_speed(1.0, 8.0, 2.5, 4.0, 0.5), 20.0 / (4.0 * math.tan(1.0)), SINGLE)


# --- Cholesky ------------------------------------------------------------------------------


def test_cholesky3_matches_numpy_and_works_in_place():
    rng = np.random.default_rng(8)
    for _ in range(500):
        m = random_spd(rng)
        out = np.full((3, 3), 7.0)
        assert kukf.cholesky3(m, out)
        want = np.linalg.cholesky(m)
        close_matrix(out, want, SINGLE)
        assert np.all(np.triu(out, 1) == 0.0)
        same = m.copy()
        assert kukf.cholesky3(same, same)
        np.testing.assert_array_equal(same, out)


@pytest.mark.parametrize(
    "matrix",
    [
        np.diag([0.0, 0.25, 0.04]),  # the paper's sigma_x = 0: singular
        np.diag([0.25, 0.25, 0.0]),
        np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),  # rank 2
        np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),  # indefinite
        -np.eye(3),
        np.zeros((3, 3)),
        np.full((3, 3), math.nan),
    ],
)
def test_cholesky3_fails_where_estimation_jitters_or_raises(matrix):
    out = np.zeros((3, 3))
    assert not kukf.cholesky3(matrix, out)
    assert np.all(np.isnan(out))
    if not np.all(np.isfinite(matrix)):
        return
    ok, *_ = kukf._jittered_cholesky(*matrix[np.tril_indices(3)][[0, 1, 2, 3, 4, 5]])
    if np.linalg.eigvalsh(matrix).min() >= 0.0:  # semidefinite: both jitter and succeed
        assert ok
        factor = estimation._cholesky(matrix, "m")
        np.testing.assert_allclose(factor @ factor.T, matrix, atol=1e-11)
    else:
        assert not ok
        with pytest.raises(ValueError, match="not positive definite"):
            estimation._cholesky(matrix, "m")


def test_cholesky_factor_matches_simulate_without_and_with_jitter():
    rng = np.random.default_rng(9)
    out = np.empty((3, 3))
    for _ in range(300):
        m = random_spd(rng)
        assert kukf.cholesky_factor(m, out)
        close_matrix(out, simulate_cholesky(m), SINGLE)
    for _ in range(300):
        # A zero variance with zero covariances (the paper's sigma_x = 0): jittered.
        m = random_spd(rng)
        k = int(rng.integers(3))
        m[k, :] = m[:, k] = 0.0
        want = simulate_cholesky(m)
        assert kukf.cholesky_factor(m, out)
        close_matrix(out, want, SINGLE)
        assert out[k, k] > 0.0
        same = m.copy()
        assert kukf.cholesky_factor(same, same)
        np.testing.assert_array_equal(same, out)
    zero = np.zeros((3, 3))
    assert kukf.cholesky_factor(zero, out)  # 1e-300 jitter: factor ~1e-150 I
    close_matrix(out, simulate_cholesky(zero), SINGLE)


def test_cholesky_factor_fails_on_an_indefinite_matrix():
    m = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    out = np.zeros((3, 3))
    assert not kukf.cholesky_factor(m, out)
    assert np.all(np.isnan(out))
    with pytest.raises(np.linalg.LinAlgError):
        simulate_cholesky(m)


# --- UKF -----------------------------------------------------------------------------------


def _rule(rng):
    alpha = float(rng.uniform(0.2, 1.5))
    kappa = float(rng.uniform(-2.0, 3.0))
    beta = float(rng.uniform(0.0, 3.0))
    return SigmaPoints(alpha=alpha, kappa=kappa, beta=beta)


def _params(rng, rule):
    q = random_spd(rng, scales=(0.05, 0.05, 0.02), floor=0.1)
    r = random_spd(rng, scales=(0.5, 0.5, 0.2), floor=0.1)
    return UkfParameters(q, r, rule)


@pytest.mark.parametrize("model", [VehicleModel.EXACT, VehicleModel.PAPER])
def test_ukf_predict_matches_estimation_on_random_inputs(model):
    rng = np.random.default_rng(10 + model)
    runs = 25
    reference = exact_arc_update if model == VehicleModel.EXACT else paper_update
    out_mean, out_cov = np.empty(3), np.empty((3, 3))
    for trial in range(20):  # 20 rules x 25 runs = 500 predictions
        rule = SigmaPoints(alpha=1.0, kappa=0.0, beta=2.0) if trial == 0 else _rule(rng)
        params = _params(rng, rule)
        wheelbase, dt = float(rng.uniform(0.5, 5.0)), float(rng.uniform(0.01, 0.3))
        mean = random_poses(rng, runs)
        cov = np.stack([random_spd(rng, scales=(1.0, 1.0, 0.3)) for _ in range(runs)])
        steer = rng.uniform(-1.2, 1.2, runs)
        steer[:3] = [0.0, 1e-12, -1e-12]
        speed = rng.uniform(0.0, 20.0, runs)
        speed[3] = 0.0
        # estimation.ukf_predict always uses the exact arc; patch it for the paper model.
        with mock.patch.object(estimation, "exact_arc_update", reference):
            want = estimation.ukf_predict(UkfState(mean, cov), steer, speed, wheelbase, dt, params)
        for i in range(runs):
            ok = kukf.ukf_predict(
                mean[i], cov[i], steer[i], speed[i], wheelbase, dt, model,
                params.process_cov, rule.alpha, rule.beta, rule.kappa, out_mean, out_cov,
            )  # fmt: skip
            assert ok
            close(out_mean, want.mean[i], SINGLE)
            close_matrix(out_cov, want.cov[i], SINGLE)
            np.testing.assert_array_equal(out_cov, out_cov.T)


def test_ukf_predict_with_the_papers_small_alpha():
    """alpha = 1e-3: W_0 ~ -3e6, the covariance is a difference of huge terms in both
    implementations, which lose digits differently: measured agreement ~2e-12 relative to the
    largest entry (vs ~6e-16 for alpha = 1), so the bound is 1e-10."""
    rng = np.random.default_rng(12)
    rule = SigmaPoints(alpha=1e-3, kappa=0.0, beta=2.0)
    params = _params(rng, rule)
    out_mean, out_cov = np.empty(3), np.empty((3, 3))
    for _ in range(100):
        mean = random_poses(rng, 1)
        cov = random_spd(rng)[None]
        steer = rng.uniform(-1.0, 1.0, 1)
        want = estimation.ukf_predict(UkfState(mean, cov), steer, 5.0, 2.5, 0.1, params)
        assert kukf.ukf_predict(
            mean[0], cov[0], steer[0], 5.0, 2.5, 0.1, VehicleModel.EXACT,
            params.process_cov, 1e-3, 2.0, 0.0, out_mean, out_cov,
        )  # fmt: skip
        close(out_mean, want.mean[0], SINGLE)
        close_matrix(out_cov, want.cov[0], 1e-10)


def test_ukf_predict_in_place_and_across_the_yaw_seam():
    rng = np.random.default_rng(13)
    params = _params(rng, SigmaPoints(1.0, 0.0, 2.0))
    sp = params.sigma_points
    for yaw in (math.pi - 1e-3, -math.pi, 7.0, -20.0):
        mean = np.array([3.0, -1.0, yaw])
        cov = np.diag([0.5, 0.5, 0.3])  # sigma points straddle the +-pi seam
        want = estimation.ukf_predict(UkfState(mean[None], cov[None]), 0.4, 5.0, 2.5, 0.1, params)
        m, c = mean.copy(), cov.copy()
        assert kukf.ukf_predict(
            m, c, 0.4, 5.0, 2.5, 0.1, VehicleModel.EXACT, params.process_cov, sp.alpha, sp.beta,
            sp.kappa, m, c,
        )  # fmt: skip
        close(m, want.mean[0], SINGLE)
        close_matrix(c, want.cov[0], SINGLE)
        assert abs(m[2] - yaw) < 1.0  # the yaw is not wrapped


def test_ukf_with_a_zero_variance_jitters_like_estimation():
    # the paper's sigma_x = 0 can round a posterior variance to exactly 0: both
    # implementations then factor P + (1e-12 trace + 1e-300) I and go on
    params = UkfParameters(np.diag([0.0, 0.01, 0.001]), np.diag([0.0, 0.25, 0.04]))
    mean, cov = np.array([0.0, 0.0, 0.3]), np.diag([0.0, 0.25, 0.04])
    want = estimation.ukf_predict(UkfState(mean[None], cov[None]), 0.1, 5.0, 2.5, 0.1, params)
    out_mean, out_cov = np.empty(3), np.empty((3, 3))
    assert kukf.ukf_predict(
        mean, cov, 0.1, 5.0, 2.5, 0.1, VehicleModel.EXACT, params.process_cov, 1.0, 2.0, 0.0,
        out_mean, out_cov,
    )  # fmt: skip
    np.testing.assert_allclose(out_mean, want.mean[0], atol=1e-12)
    np.testing.assert_allclose(out_cov, want.cov[0], atol=1e-12)
    z = np.array([0.1, 0.2, 0.3])
    want = estimation.ukf_update(UkfState(mean[None], cov[None]), z[None], params)
    assert kukf.ukf_update(mean, cov, z, params.measurement_cov, 1.0, 2.0, 0.0, out_mean, out_cov)
    np.testing.assert_allclose(out_mean, want.mean[0], atol=1e-9)


@pytest.mark.parametrize(
    "cov",
    [np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), -np.eye(3)],
)
def test_ukf_predict_reports_a_covariance_that_is_not_positive_definite(cov):
    params = UkfParameters(np.diag([0.01, 0.01, 0.001]), np.diag([0.25, 0.25, 0.04]))
    mean = np.array([0.0, 0.0, 0.3])
    with pytest.raises(ValueError, match="not positive definite"):
        estimation.ukf_predict(UkfState(mean[None], cov[None]), 0.1, 5.0, 2.5, 0.1, params)
    out_mean, out_cov = np.full(3, 5.0), np.full((3, 3), 5.0)
    assert not kukf.ukf_predict(
        mean, cov, 0.1, 5.0, 2.5, 0.1, VehicleModel.EXACT, params.process_cov, 1.0, 2.0, 0.0,
        out_mean, out_cov,
    )  # fmt: skip
    assert np.all(out_mean == 5.0)
    assert np.all(out_cov == 5.0)  # outputs untouched on failure


def test_ukf_update_matches_estimation_on_random_inputs():
    rng = np.random.default_rng(14)
    runs = 25
    out_mean, out_cov = np.empty(3), np.empty((3, 3))
    for trial in range(20):
        params = _params(rng, _rule(rng))
        r = params.measurement_cov
        mean = random_poses(rng, runs)
        cov = np.stack([random_spd(rng, scales=(1.0, 1.0, 0.3)) for _ in range(runs)])
        if trial % 2:
            # Singular P (a zero variance): P + R is still positive definite.
            k = int(rng.integers(3))
            cov[:, k, :] = cov[:, :, k] = 0.0
        z = mean + rng.normal(size=(runs, 3)) * [1.0, 1.0, 0.5]
        z[:, 2] = wrap_angle(z[:, 2])  # measured yaw wrapped, the state's not
        want = estimation.ukf_update(UkfState(mean, cov), z, params)
        for i in range(runs):
            sp = params.sigma_points
            assert kukf.ukf_update(
                mean[i], cov[i], z[i], r, sp.alpha, sp.beta, sp.kappa, out_mean, out_cov
            )
            close(out_mean, want.mean[i], SINGLE)
            close_matrix(out_cov, want.cov[i], SINGLE)
            np.testing.assert_array_equal(out_cov, out_cov.T)
            m, c = mean[i].copy(), cov[i].copy()
            assert kukf.ukf_update(m, c, z[i], r, sp.alpha, sp.beta, sp.kappa, m, c)
            np.testing.assert_array_equal(m, out_mean)  # in place: the same result
            np.testing.assert_array_equal(c, out_cov)


def test_ukf_update_reports_an_innovation_covariance_that_is_not_positive_definite():
    p = np.diag([-1.0, 0.25, 0.04])
    r = np.diag([0.0, 0.25, 0.04])  # P + R is indefinite
    mean, z = np.zeros(3), np.array([0.1, 0.2, 0.3])
    params = UkfParameters(np.eye(3) * 0.01, r)
    with pytest.raises(ValueError, match="not positive definite"):
        estimation.ukf_update(UkfState(mean[None], p[None]), z[None], params)
    out_mean, out_cov = np.full(3, 5.0), np.full((3, 3), 5.0)
    assert not kukf.ukf_update(mean, p, z, r, 1.0, 2.0, 0.0, out_mean, out_cov)
    assert np.all(out_mean == 5.0)
    assert np.all(out_cov == 5.0)


@njit(cache=False)
def _filter_sequence(
    mean0, cov0, steer, speed, wheelbase, dt, model, q, r, alpha, beta, kappa, z
):  # pragma: no cover - compiled
    """The kernels in a compiled loop: predict then update, in place, for each step."""
    steps = steer.shape[0]
    means = np.empty((steps, 3))
    covs = np.empty((steps, 3, 3))
    mean = mean0.copy()
    cov = cov0.copy()
    ok = True
    for k in range(steps):
        ok &= kukf.ukf_predict(
            mean, cov, steer[k], speed, wheelbase, dt, model, q, alpha, beta, kappa, mean, cov
        )
        ok &= kukf.ukf_update(mean, cov, z[k], r, alpha, beta, kappa, mean, cov)
        means[k] = mean
        covs[k] = cov
    return ok, means, covs


def test_ukf_sequence_of_200_steps_matches_estimation():
    rng = np.random.default_rng(15)
    runs, steps = 8, 200
    wheelbase, speed, dt = 2.5, 6.0, 0.1
    q = np.diag([0.05**2, 0.05**2, 0.02**2])
    r = np.array([[0.25, 0.05, 0.0], [0.05, 0.25, 0.01], [0.0, 0.01, 0.04]])
    sp = SigmaPoints(alpha=1.0, kappa=0.0, beta=2.0)
    params = UkfParameters(q, r, sp)
    p0 = np.diag([1.0, 1.0, 0.2**2])
    truth = np.tile([0.0, 0.0, 3.0], (runs, 1))
    steer = np.clip(np.cumsum(rng.normal(0.0, 0.05, (steps, runs)), axis=0) + 0.2, -0.6, 0.6)
    start = truth + rng.normal(size=(runs, 3)) * 0.3
    zs = np.empty((steps, runs, 3))
    for k in range(steps):
        noise = rng.multivariate_normal(np.zeros(3), q, runs)
        truth = exact_arc_update(truth, steer[k], speed, wheelbase, dt) + noise
        zs[k] = truth + rng.multivariate_normal(np.zeros(3), r, runs)
        zs[k, :, 2] = wrap_angle(zs[k, :, 2])
    state = UkfState.from_prior(start, p0, runs)
    want_means, want_covs = np.empty((steps, runs, 3)), np.empty((steps, runs, 3, 3))
    for k in range(steps):
        state = estimation.ukf_predict(state, steer[k], speed, wheelbase, dt, params)
        state = estimation.ukf_update(state, zs[k], params)
        want_means[k], want_covs[k] = state.mean, state.cov
    assert np.ptp(np.unwrap(zs[:, 0, 2])) > 2 * math.pi  # the yaw went round: seams crossed
    for i in range(runs):
        ok, means, covs = _filter_sequence(
            start[i], p0, steer[:, i], speed, wheelbase, dt, VehicleModel.EXACT, q, r,
            sp.alpha, sp.beta, sp.kappa, np.ascontiguousarray(zs[:, i]),
        )  # fmt: skip
        assert ok
        for k in range(steps):
            close(means[k], want_means[k, i], SEQUENCE)
            close_matrix(covs[k], want_covs[k, i], SEQUENCE)
