import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from utpp.roads import Circle, Line
from utpp.uncertainty.noise import PaperNoise
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles.kinematic import Vehicle, exact_arc_update, paper_update


def test_paper_update_equations():
    # beta = v T tan(delta) / L; move v T along the new heading psi + beta (eq. 30-33).
    pose = np.array([1.0, 2.0, 0.3])
    out = paper_update(pose, 0.2, 2.0, 1.5, 0.1)
    beta = 0.2 * math.tan(0.2) / 1.5
    np.testing.assert_allclose(
        out, [1.0 + 0.2 * math.cos(0.3 + beta), 2.0 + 0.2 * math.sin(0.3 + beta), 0.3 + beta]
    )


@pytest.mark.parametrize("delta", [0.0, 1e-9, 0.3, -0.7])
def test_exact_arc_equals_ode_integration(delta):
    v, wb, dt = 1.7, 1.2, 0.4
    pose = np.array([0.5, -1.0, 2.0])

    def rhs(_, s):
        return [v * math.cos(s[2]), v * math.sin(s[2]), v * math.tan(delta) / wb]

    sol = solve_ivp(rhs, (0, dt), pose, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(exact_arc_update(pose, delta, v, wb, dt), sol.y[:, -1], atol=1e-10)


def test_paper_update_converges_to_exact_arc_as_dt_shrinks():
    # Over a fixed 2 s horizon with constant steering, the paper's update differs from the
    # exact arc by O(dt): halving dt halves the end-point error.
    errors = []
    for n in (20, 40, 80, 160):
        dt = 2.0 / n
        a = b = np.array([0.0, 0.0, 0.0])
        for _ in range(n):
            a = paper_update(a, 0.4, 1.0, 1.0, dt)
            b = exact_arc_update(b, 0.4, 1.0, 1.0, dt)
        errors.append(np.hypot(*(a - b)[:2]))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.05)
    assert errors[-1] < 0.01


def test_vehicle_validation():
    with pytest.raises(ValueError, match="speed"):
        Vehicle(speed=0.0)
    with pytest.raises(ValueError, match="model"):
        Vehicle(model="dynamic")


@pytest.mark.parametrize("road", [Line(0.0, 0.0, 0.4), Circle(0.0, 5.0, 5.0, "cw")])
def test_noise_respects_lateral_bound(road):
    rng = np.random.default_rng(0)
    cov = PoseCovariance.from_std(0.3, 0.3, 0.2)
    noise = PaperNoise(cov, lateral_limit=0.5)
    near = road.with_offset(
        rng.uniform(-3, 3, (5000, 2)) + np.array([0, 5.0]), rng.uniform(-0.4, 0.4, 5000)
    )
    poses = np.column_stack((near, rng.uniform(-1, 1, 5000)))
    out = noise.apply(road, poses, rng.standard_normal((5000, 3)))
    assert np.abs(road.lateral_offset(out[:, :2])).max() <= 0.5 + 1e-12
    # a pose already outside the band is not pulled in; the noise cannot push it further out
    far = np.column_stack((road.with_offset(near[:200], 0.9), np.zeros(200)))
    out_far = noise.apply(road, far, rng.standard_normal((200, 3)))
    assert np.abs(road.lateral_offset(out_far[:, :2])).max() <= 0.9 + 1e-12
    # yaw noise is never clamped
    assert np.std(out[:, 2] - poses[:, 2]) == pytest.approx(0.2, rel=0.05)


def test_noise_has_the_covariance_when_unbounded():
    rng = np.random.default_rng(1)
    cov = PoseCovariance.from_matrix([[0.04, 0.01, 0.0], [0.01, 0.09, 0.02], [0.0, 0.02, 0.05]])
    noise = PaperNoise(cov, lateral_limit=1e6)
    mean = np.array([1.0, 2.0, 0.5])
    draws = noise.apply(Line(0, 0, 0), np.tile(mean, (200000, 1)), rng.standard_normal((200000, 3)))
    np.testing.assert_allclose(np.cov(draws.T), cov.matrix, atol=2e-3)
    np.testing.assert_allclose(draws.mean(axis=0), mean, atol=3e-3)
