"""Look-ahead points of lines and circles against brute-force numeric intersection."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from utpp.frames import to_vehicle
from utpp.roads import Circle, Line


def brute_force_line(line, pose, d):
    """Intersections of |p0 + s u - t| = d by bracketing and brentq; the largest s, or the
    road point whose distance is closest to d when there is none."""
    u = line.direction
    p0 = np.array([line.x0, line.y0])
    t = pose[:2]
    s_foot = float(u @ (t - p0))

    def f(s):
        return float(np.hypot(*(p0 + s * u - t)) - d)

    if f(s_foot) > 0:
        return to_vehicle(p0 + s_foot * u, pose), True
    s = brentq(f, s_foot, s_foot + d + 1.0, xtol=1e-14, rtol=1e-15)
    return to_vehicle(p0 + s * u, pose), False


def brute_force_circle(circle, pose, d):
    """Intersections on a fine angular grid refined with brentq; the one ahead of the
    vehicle's projection in the direction of travel (angle in (0, pi) in the travel sense)."""
    c = np.array([circle.xc, circle.yc])
    t = pose[:2]
    phi0 = math.atan2(t[1] - c[1], t[0] - c[0])
    sense = circle.sense

    def points(a):  # a = angle travelled from the projection, in the travel sense
        ang = phi0 + sense * np.asarray(a)
        return c + circle.radius * np.stack((np.cos(ang), np.sin(ang)), -1)

    def f(a):
        return np.hypot(*(points(a) - t).T) - d

    grid = np.linspace(0.0, math.pi, 4001)
    vals = f(grid)
    sign = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if len(sign) == 0:
        # no intersection: the road point whose distance is closest to d, on a grid over
        # the whole circle refined by a bounded scalar minimization around its best node
        full = np.linspace(-math.pi, math.pi, 4001)
        k = int(np.argmin(np.abs(f(full))))
        step = full[1] - full[0]
        best = minimize_scalar(
            lambda x: abs(float(f(x))),
            bounds=(full[k] - step, full[k] + step),
            method="bounded",
            options={"xatol": 1e-12},
        ).x
        return to_vehicle(points(best), pose), True
    k = sign[0]
    a = brentq(lambda x: float(f(x)), grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15)
    return to_vehicle(points(a), pose), False


def random_line_cases(rng, n):
    for _ in range(n):
        heading = rng.uniform(-math.pi, math.pi)
        line = Line(rng.uniform(-5, 5), rng.uniform(-5, 5), heading)
        d = rng.uniform(0.3, 4.0)
        foot = line.point_at(rng.uniform(-10, 10), rng.uniform(-1.3, 1.3) * d)
        yaw = heading + rng.uniform(-2.5, 2.5)
        yield line, np.array([*foot, yaw]), d


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, -math.pi / 2, math.pi, 2.0])
def test_line_every_heading_including_vertical(heading):
    rng = np.random.default_rng(7)
    line = Line(1.0, -2.0, heading)
    for _ in range(200):
        foot = line.point_at(rng.uniform(-10, 10), rng.uniform(-1.5, 1.5))
        pose = np.array([*foot, heading + rng.uniform(-1.5, 1.5)])
        got = line.lookahead(pose, 1.0)
        want, fb = brute_force_line(line, pose, 1.0)
        assert bool(got.fallback) == fb
        np.testing.assert_allclose(got.point, want, atol=1e-9)


def test_line_random_poses_batched():
    rng = np.random.default_rng(0)
    cases = list(random_line_cases(rng, 2000))
    for line, pose, d in cases[:20]:
        got = line.lookahead(pose, d)
        want, fb = brute_force_line(line, pose, d)
        assert bool(got.fallback) == fb
        np.testing.assert_allclose(got.point, want, atol=1e-9)
    # batched call equals the single calls (same line, many poses)
    line = cases[0][0]
    poses = np.array([p for _, p, _ in cases])
    d = np.array([dd for _, _, dd in cases])
    batch = line.lookahead(poses, d)
    for i in range(0, 2000, 97):
        want, fb = brute_force_line(line, poses[i], d[i])
        assert bool(batch.fallback[i]) == fb
        np.testing.assert_allclose(batch.point[i], want, atol=1e-9)
    assert np.all(np.isfinite(batch.point))


def paper_line_ye(m_g, c1, pose, d):
    """Literal eq. 10, 11, 17, 25, 26 of the paper for y = m x + c1."""
    x_t, y_t, psi = pose
    psi_m = math.atan(m_g)
    m_v = math.tan(psi_m - psi)
    c2 = (x_t * math.sin(psi_m) + (c1 - y_t) * math.cos(psi_m)) / math.cos(psi_m - psi)
    if m_v == 0:
        return c2
    return (c2 + m_v * math.sqrt((1 + m_v**2) * d**2 - c2**2)) / (1 + m_v**2)


def test_line_matches_paper_equations():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(3000):
        m, c1 = rng.uniform(-3, 3), rng.uniform(-3, 3)
        line = Line.from_slope_intercept(m, c1)
        x = rng.uniform(-5, 5)
        pose = np.array(
            [x, m * x + c1 + rng.uniform(-0.8, 0.8), line.heading + rng.uniform(-1.4, 1.4)]
        )
        look = line.lookahead(pose, 1.0)
        if look.fallback:
            continue
        np.testing.assert_allclose(look.point[1], paper_line_ye(m, c1, pose, 1.0), atol=1e-9)
        checked += 1
    assert checked > 2000


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_circle_random_poses(direction):
    rng = np.random.default_rng(11 if direction == "ccw" else 12)
    n_fb = 0
    for _ in range(1500):
        r = rng.uniform(1.0, 20.0)
        circle = Circle(rng.uniform(-5, 5), rng.uniform(-5, 5), r, direction)
        d = rng.uniform(0.3, min(4.0, 1.9 * r))
        ang = rng.uniform(-math.pi, math.pi)
        rho = r + rng.uniform(-1.3, 1.3) * d
        rho = max(rho, 0.05)
        pos = np.array([circle.xc + rho * math.cos(ang), circle.yc + rho * math.sin(ang)])
        tangent = ang + circle.sense * math.pi / 2
        pose = np.array([*pos, tangent + rng.uniform(-1.5, 1.5)])
        got = circle.lookahead(pose, d)
        want, fb = brute_force_circle(circle, pose, d)
        assert bool(got.fallback) == fb
        n_fb += fb
        tol = 1e-6 if fb else 1e-9  # the fallback reference is a grid search
        np.testing.assert_allclose(got.point, want, atol=tol * max(1.0, r))
    assert 0 < n_fb < 1500  # both branches exercised


def paper_circle_ye(circle, pose, d):
    """Literal eq. 40-42 with the quadrant-correct alpha_2 = atan2(y_C, x_C)."""
    cv = to_vehicle([circle.xc, circle.yc], pose)
    norm = math.hypot(*cv)
    a1 = math.acos((norm**2 + d**2 - circle.radius**2) / (2 * d * norm))
    a2 = math.atan2(cv[1], cv[0])
    cands = [a2 + a1, a2 - a1]
    cands = [math.atan2(math.sin(a), math.cos(a)) for a in cands]
    a_min = min(cands, key=abs)
    return d * math.sin(a_min)


def test_circle_matches_paper_equations_along_the_road():
    rng = np.random.default_rng(5)
    circle = Circle(0.0, 5.0, 5.0, "ccw")
    for _ in range(2000):
        ang = rng.uniform(-math.pi, math.pi)
        rho = 5.0 + rng.uniform(-0.6, 0.6)
        pos = [circle.xc + rho * math.cos(ang), circle.yc + rho * math.sin(ang)]
        pose = np.array([*pos, ang + math.pi / 2 + rng.uniform(-0.5, 0.5)])
        got = circle.lookahead(pose, 1.0)
        assert not got.fallback
        np.testing.assert_allclose(got.point[1], paper_circle_ye(circle, pose, 1.0), atol=1e-9)


def test_circle_centre_and_huge_lookahead_are_finite():
    circle = Circle(0.0, 0.0, 2.0)
    at_centre = circle.lookahead([0.0, 0.0, 0.3], 1.0)
    assert at_centre.fallback and np.allclose(at_centre.point, [2.0, 0.0])
    huge = circle.lookahead([2.0, 0.0, 0.0], 10.0)  # look-ahead circle contains the road
    assert huge.fallback
    np.testing.assert_allclose(np.hypot(*huge.point), 4.0)  # the farthest road point


@pytest.mark.parametrize(
    "road",
    [
        Line(0.0, 1.0, 0.7),
        Line(2.0, 0.0, math.pi / 2),
        Circle(1.0, 2.0, 4.0, "ccw"),
        Circle(1.0, 2.0, 4.0, "cw"),
    ],
)
def test_offset_nearest_point_and_heading(road):
    rng = np.random.default_rng(2)
    pts = rng.uniform(-3, 3, size=(500, 2)) + np.array([1.0, 2.0])
    e = road.lateral_offset(pts)
    near = road.nearest_point(pts)
    np.testing.assert_allclose(np.hypot(*(pts - near).T), np.abs(e), atol=1e-12)
    np.testing.assert_allclose(road.lateral_offset(near), 0.0, atol=1e-12)
    # left of the direction of travel is positive
    h = road.heading_at(pts)
    left = np.stack((-np.sin(h), np.cos(h)), -1)
    np.testing.assert_allclose(np.sum((pts - near) * left, -1), e, atol=1e-12)
    moved = road.with_offset(pts, 0.25)
    np.testing.assert_allclose(road.lateral_offset(moved), 0.25, atol=1e-12)
    np.testing.assert_allclose(road.nearest_point(moved), near, atol=1e-12)


def test_paper_slope_intercept_constructor():
    line = Line.from_slope_intercept(1.0, 2.0)
    assert line.heading == pytest.approx(math.pi / 4)
    assert line.lateral_offset([[0.0, 2.0], [1.0, 3.0]]) == pytest.approx([0.0, 0.0])
    assert line.lateral_offset([0.0, 3.0]) > 0  # above the line is left when going to +x


def test_invalid_roads():
    with pytest.raises(ValueError, match="radius"):
        Circle(0, 0, -1)
    with pytest.raises(ValueError, match="direction"):
        Circle(0, 0, 1, "up")
    with pytest.raises(ValueError, match="heading"):
        Line(0, 0, float("nan"))
