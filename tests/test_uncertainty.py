import math

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints

from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints, sqrt_covariance


def test_paper_weights():
    sp = SigmaPoints(alpha=1e-3, kappa=0.0)
    assert sp.scale == pytest.approx(3e-6, rel=1e-15)
    assert sp.weight_centre == pytest.approx(-999999.0, rel=1e-9)
    assert sp.weight_others == pytest.approx(1e6 / 6.0, rel=1e-9)  # 166666.67
    assert sp.weight_others == pytest.approx(166666.67, abs=0.005)
    assert sp.mean_weights.sum() == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(
    "alpha,kappa", [(1e-3, 0.0), (0.5, 0.0), (1.0, 0.0), (1.0, 2.0), (0.1, -1)]
)
def test_weights_sum_to_one(alpha, kappa):
    sp = SigmaPoints(alpha=alpha, kappa=kappa)
    assert math.fsum(sp.mean_weights) == pytest.approx(1.0, abs=1e-12 / alpha**2)


def random_covariance(rng):
    a = rng.normal(size=(3, 3)) * rng.uniform(0.01, 1.0, size=3)
    return a @ a.T + 1e-6 * np.eye(3)


@pytest.mark.parametrize("alpha,beta,kappa", [(1e-3, 2.0, 0.0), (1.0, 2.0, 0.0), (0.3, 0.0, 1.0)])
def test_agrees_with_filterpy(alpha, beta, kappa):
    rng = np.random.default_rng(42)
    ref = MerweScaledSigmaPoints(n=3, alpha=alpha, beta=beta, kappa=kappa)
    sp = SigmaPoints(alpha=alpha, kappa=kappa, beta=beta)
    for _ in range(50):
        x = rng.normal(size=3)
        cov = random_covariance(rng)
        ours = sp.points(x, sqrt_covariance(cov))
        theirs = ref.sigma_points(x, cov)
        # filterpy orders X0, X0 + U_0..2, X0 - U_0..2; we order X0, +-U_0, +-U_1, +-U_2.
        order = [0, 1, 4, 2, 5, 3, 6]
        np.testing.assert_allclose(ours, theirs[order], rtol=1e-12, atol=1e-12)
        # filterpy forms n + lambda as n + (alpha^2 (n + kappa) - n), which loses ~1e-11
        # relative for alpha = 1e-3; we compute alpha^2 (n + kappa) directly.
        np.testing.assert_allclose(sp.mean_weights, ref.Wm[order], rtol=1e-10)
        np.testing.assert_allclose(sp.covariance_weights, ref.Wc[order], rtol=1e-10)


def test_paper_sigma_points_are_axis_aligned():
    sp = SigmaPoints()
    cov = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
    pts = sp.points([1.0, 2.0, 0.3], cov.factor)
    h = math.sqrt(3e-6)
    expected_offsets = np.array(
        [
            [0, 0, 0],
            [0, 0, 0],
            [0, 0, 0],
            [0, 0.1 * h, 0],
            [0, -0.1 * h, 0],
            [0, 0, math.radians(10) * h],
            [0, 0, -math.radians(10) * h],
        ]
    )
    np.testing.assert_allclose(pts - [1.0, 2.0, 0.3], expected_offsets, atol=1e-18)


def test_ut_is_exact_for_quadratic_of_gaussian():
    # E[x^T A x + b^T x] = m^T A m + tr(A P) + b^T m for any alpha (UT exact to 2nd order).
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 3))
    b = rng.normal(size=3)
    m = rng.normal(size=3)
    p = random_covariance(rng)
    exact = m @ a @ m + np.trace(a @ p) + b @ m
    for alpha in (1e-3, 0.2, 1.0):
        sp = SigmaPoints(alpha=alpha)
        pts = sp.points(m, sqrt_covariance(p))
        vals = np.einsum("ki,ij,kj->k", pts, a, pts) + pts @ b
        assert sp.mean(vals) == pytest.approx(exact, rel=1e-6 if alpha < 0.01 else 1e-12)


def test_mean_of_equal_values_is_exact():
    sp = SigmaPoints()
    v = np.full(7, 0.123456789)
    assert sp.mean(v) == 0.123456789


def test_covariance_sum_and_factor():
    v = PoseCovariance.from_std(0.0, 0.1, 0.2)
    r = PoseCovariance.from_std(0.3, 0.0, 0.1)
    total = v + r
    np.testing.assert_allclose(total.matrix, np.diag([0.09, 0.01, 0.05]), atol=1e-15)
    full = PoseCovariance.from_matrix([[0.04, 0.01, 0], [0.01, 0.09, 0.0], [0, 0, 0.01]])
    np.testing.assert_allclose((full + v).matrix, full.matrix + v.matrix, atol=1e-15)
    np.testing.assert_allclose(full.factor @ full.factor.T, full.matrix)


@pytest.mark.parametrize(
    "matrix,match",
    [
        (np.eye(2), "shape"),
        ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], "symmetric"),
        ([[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "non-negative"),
        ([[0, 0.1, 0], [0.1, 1, 0], [0, 0, 1]], "zero-variance"),
        ([[1, 2, 0], [2, 1, 0], [0, 0, 1]], "positive definite"),
    ],
)
def test_bad_covariances(matrix, match):
    with pytest.raises(ValueError, match=match):
        PoseCovariance.from_matrix(matrix)


def test_bad_parameters():
    with pytest.raises(ValueError, match="alpha"):
        SigmaPoints(alpha=0.0)
    with pytest.raises(ValueError, match="kappa"):
        SigmaPoints(kappa=-3.0)
    with pytest.raises(ValueError, match="sigma_y"):
        PoseCovariance.from_std(0.0, -0.1, 0.0)
