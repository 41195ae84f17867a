import math

import numpy as np
import pytest

from utpp.controllers import PurePursuit, UnscentedPurePursuit, pursuit_angle
from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
from utpp.frames import wrap_angle
from utpp.roads import Circle, Line
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import exact_arc_update

# Moderate, correlated pose covariance: 0.1 m / 0.15 m position, 0.05 rad yaw.
MODERATE = PoseCovariance.from_matrix(
    [[0.1**2, 0.3 * 0.1 * 0.15, 0.0], [0.3 * 0.1 * 0.15, 0.15**2, 0.0], [0.0, 0.0, 0.05**2]]
)
# Smooth cases: poses near the road, look-ahead 3 m, no sample near the fallback switch.
SMOOTH_CASES = [
    (Line(0.0, 0.0, 0.3), [-1.0, -0.1, 0.5]),
    (Line(0.0, 0.0, 0.0), [0.0, 0.3, 0.1]),
    (Circle(0.0, 10.0, 10.0), [0.5, 0.2, 0.05]),
    (Circle(0.0, -10.0, 10.0, "cw"), [1.0, -0.3, -0.1]),
]
UT_BIAS_BOUND = 1e-5  # rad, see test_monte_carlo_agrees_with_ut_alpha_1


def gauss_hermite_mean(road, pose, factor, distance, wheelbase, nodes=24):
    """E[g(X)], X ~ N(pose, S S^T), by tensor Gauss-Hermite quadrature (nodes^3 points)."""
    t, w = np.polynomial.hermite.hermgauss(nodes)
    z = math.sqrt(2.0) * np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    weights = np.einsum("i,j,k->ijk", w, w, w).ravel() / math.pi**1.5
    angles, fallback = pursuit_angle(road, np.asarray(pose) + z @ factor.T, distance, wheelbase)
    assert not fallback.any()
    return float(weights @ angles)


# --------------------------------------------------------------------------- Monte Carlo PP


@pytest.mark.parametrize(("road", "pose"), SMOOTH_CASES)
def test_monte_carlo_agrees_with_ut_alpha_1(road, pose):
    """MC mean vs UTPP(alpha = 1): |mc - ut| < 4 SE + b_UT, b_UT = 1e-5 rad.

    SE is the sample standard error of the MC mean (K = 1e6: SE ~ 5e-5 rad). b_UT bounds the
    UT's own error: with alpha = 1, kappa = 0 (L + lambda = 3) the UT reproduces the Gaussian
    moments of orders 1-3 and the pure 4th moments 3 sigma_j^4, so for a smooth g its mean error
    is the 4th-order cross terms (1/4) sum_{i<j} d^4g/dx_i^2 dx_j^2 sigma_i^2 sigma_j^2 plus
    6th order. Measured against the exact expectation (tensor Gauss-Hermite quadrature, 24^3
    nodes, converged to 1e-16 against 32^3) it is <= 2.6e-6 rad on these cases, about 1 % of
    the UT's second-order correction ut - pp (2.7e-4 .. 6.6e-4 rad); b_UT = 1e-5 gives a
    4x margin and is asserted here too. Two more checks keep the test honest: the MC mean is
    unbiased for the quadrature value (|mc - gh| < 4 SE), and the tolerance is smaller than
    the UT correction, so plain PP would fail the comparison.
    """
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    speed = 3.0
    mc = MonteCarloPurePursuit(pp, MODERATE, samples=1_000_000)
    ut = UnscentedPurePursuit(pp, MODERATE, SigmaPoints(alpha=1.0))
    angles, fallback = mc.sample_angles(road, pose, speed, rng=np.random.default_rng(11))
    assert not fallback.any()
    se = float(np.std(angles, ddof=1)) / math.sqrt(angles.size)
    got = float(mc.steer(road, pose, speed, rng=np.random.default_rng(11)).angle)
    # compiled compensated mean vs numpy's pairwise mean of 1e6 angles: rounding only
    assert got == pytest.approx(float(np.mean(angles)), abs=1e-13)
    ut_mean = float(ut.steer(road, pose, speed).angle)
    pp_angle = float(pp.steer(road, pose, speed).angle)
    exact = gauss_hermite_mean(road, pose, MODERATE.factor, 3.0, 1.0)

    assert abs(ut_mean - exact) < UT_BIAS_BOUND
    assert abs(got - exact) < 4.0 * se
    assert abs(got - ut_mean) < 4.0 * se + UT_BIAS_BOUND
    assert abs(ut_mean - pp_angle) > 4.0 * se + UT_BIAS_BOUND


def test_monte_carlo_zero_covariance_is_exactly_pure_pursuit():
    rng = np.random.default_rng(3)
    poses = np.stack(
        (rng.uniform(-2, 2, 300), rng.uniform(-2, 2, 300), rng.uniform(-1, 1, 300)), -1
    )
    pp = PurePursuit(wheelbase=1.2, lookahead_gain=0.5)
    mc = MonteCarloPurePursuit(pp, PoseCovariance.zero(), samples=37)
    for road in (Line(0.0, 0.0, 0.2), Circle(0.0, 5.0, 5.0)):
        want = pp.steer(road, poses, 2.0)
        got = mc.steer(road, poses, 2.0, rng=np.random.default_rng(0))
        np.testing.assert_array_equal(got.angle, want.angle)
        np.testing.assert_array_equal(got.fallback, want.fallback)
        assert want.fallback.any() and not want.fallback.all()


def test_monte_carlo_same_seed_same_output_and_other_seed_differs():
    mc = MonteCarloPurePursuit(PurePursuit(), MODERATE, samples=200)
    road = Circle(0.0, 5.0, 5.0)
    poses = np.array([[0.0, 0.1, 0.0], [1.0, 0.2, 0.3], [-0.5, -0.2, -0.1]])
    a = mc.steer(road, poses, 1.0, rng=np.random.default_rng(42)).angle
    b = mc.steer(road, poses, 1.0, rng=np.random.default_rng(42)).angle
    c = mc.steer(road, poses, 1.0, rng=np.random.default_rng(43)).angle
    np.testing.assert_array_equal(a, b)
    assert np.all(a != c)
    # A generator carries on: a second call on the same generator draws new samples.
    rng = np.random.default_rng(42)
    first = mc.steer(road, poses, 1.0, rng=rng).angle
    np.testing.assert_array_equal(first, a)
    assert np.all(mc.steer(road, poses, 1.0, rng=rng).angle != a)


def test_monte_carlo_per_pose_factor_broadcasts_like_the_shared_one():
    mc = MonteCarloPurePursuit(PurePursuit(), MODERATE, samples=50)
    road = Line(0.0, 0.0, 0.0)
    poses = np.array([[0.0, 0.1, 0.0], [1.0, 0.2, 0.3]])
    shared = mc.steer(road, poses, 1.0, rng=np.random.default_rng(5)).angle
    per_pose = np.broadcast_to(MODERATE.factor, (2, 3, 3))
    got = mc.steer(road, poses, 1.0, rng=np.random.default_rng(5), factor=per_pose).angle
    np.testing.assert_array_equal(got, shared)
    # A different factor for the second pose only changes the second command.
    other = per_pose.copy()
    other[1] *= 3.0
    changed = mc.steer(road, poses, 1.0, rng=np.random.default_rng(5), factor=other).angle
    assert changed[0] == shared[0]
    assert changed[1] != shared[1]


def test_monte_carlo_limits_after_averaging():
    # Mean steering ~ -0.2 rad, limit 0.1 rad, yaw sd 0.3 rad: many samples steer above
    # -0.1 rad. Clipping each sample would give a mean strictly above -0.1; clipping the mean
    # gives exactly -0.1.
    pp = PurePursuit(max_steer=0.1)
    mc = MonteCarloPurePursuit(pp, PoseCovariance.from_std(0.0, 0.0, 0.3), samples=2000)
    road = Line(0.0, 0.0, 0.0)
    angles, _ = mc.sample_angles(road, [0.0, 0.3, 0.1], 1.0, rng=np.random.default_rng(1))
    assert np.mean(angles) < -0.15
    assert np.mean(np.clip(angles, -0.1, 0.1)) > -0.1 + 1e-3
    assert mc.steer(road, [0.0, 0.3, 0.1], 1.0, rng=np.random.default_rng(1)).angle == -0.1


def test_monte_carlo_validation():
    with pytest.raises(ValueError, match="samples"):
        MonteCarloPurePursuit(PurePursuit(), MODERATE, samples=0)
    with pytest.raises(ValueError, match="covariance"):
        MonteCarloPurePursuit(PurePursuit(), np.eye(3))
    mc = MonteCarloPurePursuit(PurePursuit(), MODERATE, samples=3)
    with pytest.raises(ValueError, match="Generator"):
        mc.steer(Line(0, 0, 0), [0.0, 0.0, 0.0], 1.0, rng=0)
    with pytest.raises(ValueError, match="factor"):
        mc.steer(Line(0, 0, 0), [0.0, 0.0, 0.0], 1.0, factor=np.eye(2), rng=np.random.default_rng())


def test_every_controller_steers_by_the_controller_protocol() -> None:
    """``steer(road, poses, speed, station, factor)`` by position, as the Controller protocol
    says, for every built-in controller (MC-PP without ``rng`` draws from a fresh generator),
    and the reversing manoeuvre's steering, which calls it that way, works with each."""
    import inspect

    from utpp import ConfidencePurePursuit, Stanley, UnscentedPurePursuit
    from utpp.controllers import LqrSteering, RearWheelFeedback
    from utpp.sim.maneuver import reversing_steer

    road, pose = Line(0, 0, 0), np.array([[1.0, 0.3, 0.1]])
    pursuers = [
        PurePursuit(),
        UnscentedPurePursuit(PurePursuit(), MODERATE),
        MonteCarloPurePursuit(PurePursuit(), MODERATE, samples=8),
        ConfidencePurePursuit(PurePursuit(), MODERATE),
    ]
    for controller in [*pursuers, Stanley(), RearWheelFeedback(), LqrSteering()]:
        names = list(inspect.signature(type(controller).steer).parameters)[:6]
        assert names == ["self", "road", "poses", "speed", "station", "factor"], controller
        out = controller.steer(road, pose, 1.0, np.array([1.0]), None)
        assert np.all(np.isfinite(out.angle)), controller
    for controller in pursuers:
        back = reversing_steer(controller, road, pose, 1.0, -1)
        assert np.all(np.isfinite(back.angle)), controller


# --------------------------------------------------------------------------- confidence PP

Z95 = 1.959963984540054


def test_confidence_zero_covariance_equals_pure_pursuit():
    rng = np.random.default_rng(8)
    poses = np.stack(
        (rng.uniform(-2, 2, 200), rng.uniform(-2, 2, 200), rng.uniform(-1, 1, 200)), -1
    )
    pp = PurePursuit(wheelbase=1.5, lookahead_gain=1.0)
    zero = ConfidencePurePursuit(pp, PoseCovariance.zero(), confidence=0.95)
    no_band = ConfidencePurePursuit(pp, MODERATE, confidence=0.0)
    for road in (Line(1.0, 0.0, -0.4), Circle(0.0, 4.0, 4.0, "cw")):
        want = pp.steer(road, poses, 1.5)
        for ci in (zero, no_band):
            got = ci.steer(road, poses, 1.5)
            np.testing.assert_array_equal(got.angle, want.angle)
            np.testing.assert_array_equal(got.fallback, want.fallback)


def test_confidence_quantile_and_lateral_std_by_hand():
    ci = ConfidencePurePursuit(PurePursuit(), MODERATE, confidence=0.95)
    assert ci.quantile == pytest.approx(Z95, rel=1e-12)
    assert ConfidencePurePursuit(confidence=0.6827).quantile == pytest.approx(1.0, abs=1e-4)
    # Road heading 0.6: n = (-sin 0.6, cos 0.6); n^T P n = a s^2 - 2 c s k + b k^2.
    a, b, c = 0.1**2, 0.15**2, 0.3 * 0.1 * 0.15
    s, k = math.sin(0.6), math.cos(0.6)
    want = math.sqrt(a * s * s - 2.0 * c * s * k + b * k * k)
    line = Line(2.0, -1.0, 0.6)
    assert float(ci.lateral_std(line, [5.0, 3.0, 0.0])) == pytest.approx(want, rel=1e-12)
    # Circle centred at the origin, pose on the +y axis: the normal is radial, (0, +-1).
    circle = Circle(0.0, 0.0, 10.0)
    assert float(ci.lateral_std(circle, [0.0, 9.0, 3.0])) == pytest.approx(0.15, rel=1e-12)
    assert float(ci.half_width(circle, [0.0, 9.0, 3.0])) == pytest.approx(Z95 * 0.15, rel=1e-12)


def test_confidence_boundary_steerings_symmetric_on_straight_road():
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    ci = ConfidencePurePursuit(pp, MODERATE, confidence=0.9)
    heading = 0.7
    line = Line(1.0, 2.0, heading)
    # On the centre line and aligned: the two boundaries mirror each other, mean 0.
    on = [*line.point_at(3.0), heading]
    left, right, _ = ci.boundary_angles(line, on, 2.0)
    assert left > 0.05
    assert right == pytest.approx(-left, abs=1e-14)
    assert float(ci.steer(line, on, 2.0).angle) == pytest.approx(0.0, abs=1e-14)
    # Mirror poses at +-e (yaw mirrored about the road): boundaries swap with a sign change.
    for e, dyaw in ((0.3, 0.1), (0.05, -0.2)):
        plus = [*line.point_at(3.0, e), heading + dyaw]
        minus = [*line.point_at(3.0, -e), heading - dyaw]
        lp, rp, _ = ci.boundary_angles(line, plus, 2.0)
        lm, rm, _ = ci.boundary_angles(line, minus, 2.0)
        assert lp == pytest.approx(-rm, abs=1e-13)
        assert rp == pytest.approx(-lm, abs=1e-13)
        assert float(ci.steer(line, plus, 2.0).angle) == pytest.approx(
            -float(ci.steer(line, minus, 2.0).angle), abs=1e-13
        )


@pytest.mark.parametrize("e", [0.3, -0.1, 0.0])
def test_confidence_combination_is_the_mean_by_hand(e):
    # Road y = 0 towards +x, vehicle at (0, e) aligned, L = 1, d = 2, sigma_y = 0.1 (sigma_x
    # plays no part for this road): h = 1.96 * 0.1. The left boundary y = h lies h - e to the
    # vehicle's left, the right one -h - e, so with y_e = that offset (aligned vehicle),
    # delta = atan(2 L y_e / d^2).
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    ci = ConfidencePurePursuit(pp, PoseCovariance.from_std(0.2, 0.1, 0.05), confidence=0.95)
    h = Z95 * 0.1
    left = math.atan(2.0 * (h - e) / 4.0)
    right = math.atan(2.0 * (-h - e) / 4.0)
    got_left, got_right, fallback = ci.boundary_angles(Line(0, 0, 0), [0.0, e, 0.0], 2.0)
    assert float(got_left) == pytest.approx(left, abs=1e-14)
    assert float(got_right) == pytest.approx(right, abs=1e-14)
    assert not fallback
    got = ci.steer(Line(0, 0, 0), [0.0, e, 0.0], 2.0).angle
    assert float(got) == pytest.approx(0.5 * (left + right), abs=1e-14)
    # The mean of the two boundaries is weaker than pure pursuit toward the centre line
    # (atan is concave on each side), and equal to it at e = 0.
    pure = float(pp.steer(Line(0, 0, 0), [0.0, e, 0.0], 2.0).angle)
    assert abs(float(got)) <= abs(pure) + 1e-15
    if e != 0.0:
        assert abs(float(got)) < abs(pure) - 1e-4


def test_confidence_circle_boundaries_match_with_offset():
    # For a circle the pose is moved radially, exactly what road.with_offset does.
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    ci = ConfidencePurePursuit(pp, MODERATE, confidence=0.95)
    road = Circle(0.0, 8.0, 8.0)
    pose = np.array([1.0, 0.3, 0.2])
    h = float(ci.half_width(road, pose))
    e = float(road.lateral_offset(pose[:2]))
    want = [
        float(pp.steer(road, [*road.with_offset(pose[:2], e - s * h), 0.2], 2.0).angle)
        for s in (1.0, -1.0)
    ]
    left, right, _ = ci.boundary_angles(road, pose, 2.0)
    assert float(left) == pytest.approx(want[0], abs=1e-13)
    assert float(right) == pytest.approx(want[1], abs=1e-13)
    assert want[0] != pytest.approx(want[1], abs=1e-3)


def test_confidence_validation():
    with pytest.raises(ValueError, match="confidence"):
        ConfidencePurePursuit(PurePursuit(), MODERATE, confidence=1.0)
    with pytest.raises(ValueError, match="pursuit"):
        ConfidencePurePursuit(None, MODERATE)


# --------------------------------------------------------------------------- Stanley


def test_stanley_command_by_hand():
    st = Stanley(wheelbase=1.0, gain=0.5, softening=1.0)
    # Rear axle (0, 0.2), yaw 0.1 on the road y = 0: front axle at (cos 0.1, 0.2 + sin 0.1),
    # e_f = 0.2 + sin 0.1 > 0 (left), psi_e = -0.1; both terms steer right.
    e_f = 0.2 + math.sin(0.1)
    want = -0.1 + math.atan(0.5 * -e_f / (1.0 + 2.0))
    got = st.steer(Line(0, 0, 0), [0.0, 0.2, 0.1], 2.0)
    assert float(got.angle) == pytest.approx(want, abs=1e-15)
    assert not got.fallback
    # Mirror image: right of the road, heading right: steer left by the same amount.
    assert float(st.steer(Line(0, 0, 0), [0.0, -0.2, -0.1], 2.0).angle) == pytest.approx(-want)
    # Limit.
    limited = Stanley(1.0, gain=5.0, max_steer=0.2).steer(Line(0, 0, 0), [0, 3.0, 0.5], 1.0)
    assert float(limited.angle) == -0.2


def test_stanley_closed_loop_converges():
    st = Stanley(wheelbase=2.0, gain=1.0, softening=1.0, max_steer=0.6)
    road = Line(1.0, -2.0, 0.4)
    pose = np.array([*road.point_at(0.0, 0.8), 0.4 + 0.3])
    for _ in range(3000):  # 30 s at 0.01 s
        pose = exact_arc_update(pose, st.steer(road, pose, 3.0).angle, 3.0, 2.0, 0.01)
    e_f, psi_e = st.errors(road, pose)
    assert abs(float(e_f)) < 1e-4
    assert abs(float(psi_e)) < 1e-4
    assert abs(float(road.lateral_offset(pose[:2]))) < 1e-4


def test_stanley_small_error_decay_rate_matches_theory():
    """Front-axle error decays at k v / (k_s + v).

    The front axle of the rear-referenced bicycle moves at v / cos(delta) along psi + delta,
    so on a straight road de_f/dt = (v / cos delta) sin(psi + delta - psi_r) and the Stanley
    law makes psi + delta - psi_r = -atan(k e_f / (k_s + v)) at every instant; for small
    errors de_f/dt = -k v e_f / (k_s + v) (1 + O(delta^2, e_f^2)). With k = 1, k_s = 1,
    v = 2 (rate 2/3 1/s) and e_f(0) = 0.05 m the argument of atan is < 0.017 and |delta| <
    0.02 rad, so the nonlinearity is < 1e-4 relative; the zero-order hold of dt = 5 ms adds
    O(dt). The slope of log|e_f| over 2e-2 > |e_f| > 1e-5 m matches the rate to 0.1 %
    (measured 0.66613 vs 0.66667 1/s); we assert 1 %.
    """
    k, ks, v, wheelbase, dt = 1.0, 1.0, 2.0, 1.0, 0.005
    st = Stanley(wheelbase, gain=k, softening=ks)
    road = Line(0.0, 0.0, 0.0)
    pose = np.array([0.0, 0.05, 0.0])  # front axle also at 0.05 m (yaw 0)
    errors = []
    for _ in range(3000):
        errors.append(float(st.errors(road, pose)[0]))
        pose = exact_arc_update(pose, st.steer(road, pose, v).angle, v, wheelbase, dt)
    e = np.abs(np.array(errors))
    t = np.arange(e.size) * dt
    middle = (e < 2e-2) & (e > 1e-5)
    assert middle.sum() > 1000
    slope = np.polyfit(t[middle], np.log(e[middle]), 1)[0]
    rate = k * v / (ks + v)
    assert -slope == pytest.approx(rate, rel=0.01)
    # Without overshoot: the error keeps its sign all the way.
    assert np.all(np.array(errors) > 0.0)


def test_stanley_heading_error_is_wrapped():
    st = Stanley(1.0, gain=0.0)
    road = Line(0.0, 0.0, math.pi - 0.1)
    got = float(st.steer(road, [0.0, 0.0, -math.pi + 0.1], 1.0).angle)
    assert got == pytest.approx(float(wrap_angle(-0.2)), abs=1e-12)


def test_stanley_validation():
    with pytest.raises(ValueError, match="wheelbase"):
        Stanley(wheelbase=0.0)
    with pytest.raises(ValueError, match="gain"):
        Stanley(gain=-1.0)
    with pytest.raises(ValueError, match="max_steer"):
        Stanley(max_steer=2.0)
    with pytest.raises(ValueError, match="softening"):
        Stanley(softening=0.0).steer(Line(0, 0, 0), [0.0, 0.0, 0.0], 0.0)
