import math

import numpy as np
import pytest

from utpp.controllers import PHYSICAL_STEER_LIMIT, PurePursuit, UnscentedPurePursuit
from utpp.roads import Circle, Line
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints

PAPER_COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))


def test_paper_start_on_straight_road_steers_minus_45_deg():
    # Start (0, 0.5), yaw 0, d_l = 1: y_e = -0.5, delta = atan(2 * -0.5 * 1 / 1) = atan(-1).
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    angle = pp.steer(Line.from_slope_intercept(0.0, 0.0), [0.0, 0.5, 0.0], 1.0).angle
    assert angle == pytest.approx(math.atan(-1.0), abs=1e-15)


@pytest.mark.parametrize("radius", [2.0, 5.0, 37.0])
@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_tangent_on_circle_steers_atan_l_over_r(radius, direction):
    circle = Circle(1.0, -2.0, radius, direction)
    rng = np.random.default_rng(0)
    ang = rng.uniform(-math.pi, math.pi, size=50)
    sense = circle.sense
    poses = np.stack(
        (1.0 + radius * np.cos(ang), -2.0 + radius * np.sin(ang), ang + sense * math.pi / 2), -1
    )
    pp = PurePursuit(wheelbase=1.3, lookahead_gain=0.8)
    got = pp.steer(circle, poses, 2.0)
    np.testing.assert_allclose(got.angle, sense * math.atan(1.3 / radius), rtol=1e-12)
    assert not got.fallback.any()


def test_on_straight_road_aligned_steers_zero():
    for heading in (0.0, 1.0, math.pi / 2, -2.5):
        line = Line(3.0, 4.0, heading)
        pose = [*line.point_at(7.0), heading]
        assert PurePursuit().steer(line, pose, 1.0).angle == pytest.approx(0.0, abs=1e-14)


def test_zero_covariance_gives_exactly_pure_pursuit():
    rng = np.random.default_rng(1)
    poses = np.stack(
        (rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200)), -1
    )
    pp = PurePursuit()
    ut = UnscentedPurePursuit(pp, PoseCovariance.zero(), SigmaPoints(1e-3))
    for road in (Line(0, 0, 0.2), Circle(0, 5, 5)):
        np.testing.assert_array_equal(
            ut.steer(road, poses, 1.0).angle, pp.steer(road, poses, 1.0).angle
        )


def test_utpp_small_alpha_is_second_order_correction():
    # With alpha -> 0 the UT mean is g(X) + 1/2 sum_j sigma_j^2 d2g/dx_j^2 (finite differences
    # with a larger step, computed independently here).
    road = Line.from_slope_intercept(0.0, 0.0)
    pp = PurePursuit()
    pose = np.array([0.0, 0.3, 0.2])
    sig = np.array([0.05, 0.1, math.radians(10)])
    g0 = pp.steer(road, pose, 1.0).angle
    corr = 0.0
    for j in range(3):
        h = 1e-4 * max(sig[j], 1.0)
        e = np.zeros(3)
        e[j] = h
        d2 = (
            pp.steer(road, pose + e, 1.0).angle - 2 * g0 + pp.steer(road, pose - e, 1.0).angle
        ) / h**2
        corr += 0.5 * sig[j] ** 2 * d2
    ut = UnscentedPurePursuit(pp, PoseCovariance.from_std(*sig), SigmaPoints(1e-3))
    assert ut.steer(road, pose, 1.0).angle == pytest.approx(g0 + corr, abs=1e-6)


def test_utpp_alpha_one_matches_explicit_seven_point_sum():
    road = Circle(0.0, 5.0, 5.0)
    pp = PurePursuit()
    pose = np.array([0.2, 0.4, 0.1])
    ut = UnscentedPurePursuit(pp, PAPER_COV, SigmaPoints(alpha=1.0))
    sig = PAPER_COV.std
    pts = [pose]
    for j in range(3):
        for s in (1, -1):
            e = np.zeros(3)
            e[j] = s * math.sqrt(3.0) * sig[j]
            pts.append(pose + e)
    deltas = [float(pp.steer(road, p, 1.0).angle) for p in pts]
    # W0 = lambda / (L + lambda) = 0 for alpha = 1, kappa = 0; Wi = 1/6.
    assert ut.steer(road, pose, 1.0).angle == pytest.approx(sum(deltas[1:]) / 6.0, abs=1e-14)


def test_steering_limit_applied_after_averaging():
    road = Line.from_slope_intercept(0.0, 0.0)
    limit = math.radians(20.0)
    pp = PurePursuit(max_steer=limit)
    ut = UnscentedPurePursuit(pp, PAPER_COV)
    unlimited = UnscentedPurePursuit(PurePursuit(), PAPER_COV)
    pose = np.array([[0.0, 0.5, 0.0], [0.0, 0.05, 0.0]])
    got = ut.steer(road, pose, 1.0).angle
    free = unlimited.steer(road, pose, 1.0).angle
    np.testing.assert_allclose(got, np.clip(free, -limit, limit))
    assert got[0] == -limit and abs(free[1]) < limit


def test_fallback_far_from_road_is_finite_and_counted():
    road = Line.from_slope_intercept(0.0, 0.0)
    ut = UnscentedPurePursuit(PurePursuit(), PAPER_COV)
    got = ut.steer(road, [[0.0, 3.0, 0.0], [0.0, 0.2, 0.0]], 1.0)
    assert got.fallback.tolist() == [True, False]
    assert np.all(np.isfinite(got.angle)) and np.all(np.abs(got.angle) <= PHYSICAL_STEER_LIMIT)
    # PP aims at the foot point (0, -3) in the vehicle frame: delta = atan(2 * -3 / 9).
    pp = PurePursuit().steer(road, [0.0, 3.0, 0.0], 1.0)
    assert pp.fallback and pp.angle == pytest.approx(math.atan(-6.0 / 9.0))


def test_per_pose_covariance_factor():
    road = Circle(0.0, 5.0, 5.0)
    ut = UnscentedPurePursuit(PurePursuit(), PAPER_COV, SigmaPoints(alpha=1.0))
    poses = np.array([[0.0, 0.3, 0.0], [0.5, 0.2, 0.1]])
    other = PoseCovariance.from_std(0.1, 0.2, 0.05)
    factors = np.stack((PAPER_COV.factor, other.factor))
    got = ut.steer(road, poses, 1.0, factor=factors).angle
    ut_other = UnscentedPurePursuit(PurePursuit(), other, SigmaPoints(alpha=1.0))
    assert got[0] == pytest.approx(float(ut.steer(road, poses[0], 1.0).angle), abs=1e-15)
    assert got[1] == pytest.approx(float(ut_other.steer(road, poses[1], 1.0).angle), abs=1e-15)


def test_lookahead_law_and_validation():
    pp = PurePursuit(lookahead_gain=0.5, min_lookahead=1.5)
    assert pp.lookahead_distance(2.0) == 1.5
    assert pp.lookahead_distance(4.0) == 2.0
    with pytest.raises(ValueError, match="look-ahead distance must be > 0"):
        PurePursuit(lookahead_gain=0.0).lookahead_distance(1.0)
    with pytest.raises(ValueError, match="wheelbase"):
        PurePursuit(wheelbase=0.0)
    with pytest.raises(ValueError, match="max_steer"):
        PurePursuit(max_steer=2.0)
    with pytest.raises(ValueError, match="poses"):
        PurePursuit().steer(Line(0, 0, 0), [0.0, float("nan"), 0.0], 1.0)
