"""Roads of any shape: paths of segments, polylines, OpenDRIVE lanes."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.frames import to_vehicle
from utpp.roads import Circle, Line
from utpp.roads.curve import CurveRoad, LaneCurve, Path, Polyline, menger_curvature
from utpp.roads.files import chain_segments
from utpp.roads.opendrive import read_opendrive
from utpp.roads.segments import ArcSegment, SpiralSegment
from utpp.sim.examples import MAPS
from utpp.uncertainty.unscented import PoseCovariance

DATA = MAPS / "opendrive"
COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))


def chained(start, pieces):
    """Segments chained end to start from ``start = (x, y, heading)``."""
    keys = {"line": (), "arc": ("curvature",), "spiral": ("curv_start", "curv_end")}
    tables = [
        {"type": kind, "length": length, **dict(zip(keys[kind], curv, strict=True))}
        for kind, length, *curv in pieces
    ]
    return chain_segments(start, tables)


CLOTHOID = chained(
    (1.0, -2.0, 0.3),
    [
        ("line", 10.0),
        ("spiral", 20.0, 0.0, 0.08),
        ("arc", 15.0, 0.08),
        ("spiral", 25.0, 0.08, -0.05),
        ("line", 20.0),
    ],
)


def random_poses(road, rng, n, lateral=0.8, yaw=0.5, margin=5.0):
    s = rng.uniform(margin, road.length - 3 * margin, n)
    return np.stack(
        [road.pose_at(si, rng.uniform(-lateral, lateral), rng.uniform(-yaw, yaw)) for si in s]
    )


def test_single_arc_path_is_the_circle():
    road = CurveRoad(Path([ArcSegment(0.0, 0.0, 0.0, 2 * math.pi * 5.0, 0.2)]))
    circle = Circle(0.0, 5.0, 5.0, "ccw")
    assert road.closed and road.length == pytest.approx(10 * math.pi)
    rng = np.random.default_rng(0)
    poses = np.column_stack(
        (rng.uniform(-3, 3, 300), rng.uniform(0, 1, 300), rng.uniform(-0.5, 0.5, 300))
    )
    for method in ("exact", "osculating"):
        r = CurveRoad(road.curve, method)
        np.testing.assert_allclose(
            r.lookahead(poses, 1.0).point, circle.lookahead(poses, 1.0).point, atol=1e-12
        )
    np.testing.assert_allclose(
        road.lateral_offset(poses[:, :2]), circle.lateral_offset(poses[:, :2]), atol=1e-12
    )
    # steering through the controllers, UT included
    ut = UnscentedPurePursuit(PurePursuit(), COV)
    np.testing.assert_allclose(
        ut.steer(road, poses, 1.0).angle, ut.steer(circle, poses, 1.0).angle, atol=1e-8
    )


def test_polyline_of_a_straight_road_is_the_line():
    line = Line(2.0, 1.0, 0.4)
    pts = line.point_at(np.linspace(-50, 50, 37))
    road = CurveRoad(Polyline(pts))
    rng = np.random.default_rng(1)
    poses = np.stack(
        [
            [*line.point_at(rng.uniform(-30, 30), rng.uniform(-1, 1)), 0.4 + rng.uniform(-1, 1)]
            for _ in range(200)
        ]
    )
    got, want = road.lookahead(poses, 2.0), line.lookahead(poses, 2.0)
    np.testing.assert_allclose(got.point, want.point, atol=1e-11)
    np.testing.assert_allclose(
        road.lateral_offset(poses[:, :2]), line.lateral_offset(poses[:, :2]), atol=1e-11
    )


def brute_force_first_crossing(road, pose, d):
    """First root of |p(s) - x| = d after the projection, from a fine grid and brentq."""
    s0 = float(road.project(pose[:2]))
    grid = s0 + np.linspace(0.0, 4 * d, 4001)
    grid = grid[grid <= road.length]
    h = np.hypot(*(road.curve.point(grid) - pose[:2]).T) - d
    k = np.nonzero((h[:-1] < 0) & (h[1:] >= 0))[0]
    if len(k) == 0:
        return None
    f = lambda s: float(np.hypot(*(road.curve.point(np.array([s]))[0] - pose[:2])) - d)  # noqa: E731
    return brentq(f, grid[k[0]], grid[k[0] + 1], xtol=1e-14, rtol=1e-15)


def test_exact_lookahead_on_clothoids_against_brute_force():
    road = CurveRoad(Path(CLOTHOID))
    rng = np.random.default_rng(2)
    poses = random_poses(road, rng, 150)
    d = rng.uniform(1.0, 6.0, len(poses))
    look = road.lookahead(poses, d)
    for pose, dd, point, fb in zip(poses, d, look.point, look.fallback, strict=True):
        s = brute_force_first_crossing(road, pose, dd)
        assert (s is None) == bool(fb)
        if s is None:
            continue
        want = to_vehicle(road.curve.point(np.array([s]))[0], pose)
        np.testing.assert_allclose(point, want, atol=1e-9)
        # the solved point is on the look-ahead circle to rounding
        assert abs(np.hypot(*point) - dd) < 1e-12


def test_exact_lookahead_point_lies_on_the_road():
    road = CurveRoad(Path(CLOTHOID))
    rng = np.random.default_rng(3)
    poses = random_poses(road, rng, 200)
    look = road.lookahead(poses, 3.0)
    from utpp.frames import to_global

    glob = to_global(look.point, poses)
    assert np.abs(road.lateral_offset(glob)).max() < 1e-12


def test_fallbacks_far_road_and_road_end():
    road = CurveRoad(Path(CLOTHOID))
    far = road.pose_at(30.0, 4.0, 0.0)
    look = road.lookahead(far, 2.0)
    assert look.fallback  # road farther than d: target is the nearest road point
    np.testing.assert_allclose(np.hypot(*look.point), 4.0, atol=1e-9)
    # near the end of an open road the target lies on the end tangent, d ahead
    near_end = road.pose_at(road.length - 1.0, 0.0, 0.0)
    look = road.lookahead(near_end, 3.0)
    assert not look.fallback
    end = road.curve.point(np.array([road.length]))[0]
    h = float(road.curve.heading(np.array([road.length]))[0])
    want = to_vehicle(end + 2.0 * np.array([math.cos(h), math.sin(h)]), near_end)
    np.testing.assert_allclose(look.point, want, atol=1e-9)


def test_g1_gaps_reported_and_checked():
    segs = chained((0.0, 0.0, 0.0), [("line", 5.0), ("arc", 5.0, 0.1)])
    path = Path(segs)
    assert not path.closed and path.gaps.shape == (1, 2) and path.gaps.max() < 1e-12
    broken = [segs[0], ArcSegment(5.0, 0.01, 0.0, 5.0, 0.1)]
    assert Path(broken, tolerance=0.05).gaps[0, 0] == pytest.approx(0.01)
    with pytest.raises(ValueError, match=r"segments 0 and 1 do not join.*0\.01 m"):
        Path(broken)
    kinked = [segs[0], ArcSegment(5.0, 0.0, 0.01, 5.0, 0.1)]
    with pytest.raises(ValueError, match=r"heading gap 0\.01 rad"):
        Path(kinked)


@pytest.mark.parametrize("radius", [3.0, 40.0])
def test_menger_curvature_of_a_sampled_circle_is_exact(radius):
    t = np.linspace(0, 2 * math.pi, 50)
    pts = radius * np.stack((np.cos(t), np.sin(t)), -1) + np.array([100.0, -50.0])
    np.testing.assert_allclose(
        menger_curvature(pts[:-2], pts[1:-1], pts[2:]), 1 / radius, rtol=1e-9
    )
    np.testing.assert_allclose(
        menger_curvature(pts[2:], pts[1:-1], pts[:-2]), -1 / radius, rtol=1e-9
    )


def test_menger_curvature_of_a_sampled_clothoid_converges_to_the_analytic_curvature():
    spiral = SpiralSegment(0.0, 0.0, 0.2, 60.0, -0.02, 0.1)
    errors = []
    for h in (1.0, 0.5, 0.25):
        s = np.arange(h, 60.0 - h, h)
        k = menger_curvature(spiral.point(s - h), spiral.point(s), spiral.point(s + h))
        errors.append(np.abs(k - spiral.curvature(s)).max())
    assert errors[-1] < 1e-4
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0  # second order in h


def test_osculating_and_exact_steering_differ_little_on_clothoids():
    exact = CurveRoad(Path(CLOTHOID), "exact")
    rng = np.random.default_rng(4)
    poses = random_poses(exact, rng, 300, lateral=0.3, yaw=0.2)
    pp = PurePursuit()
    a = pp.steer(exact, poses, 2.0).angle
    worst = []
    for spacing in (1.0, 0.25):
        osc = CurveRoad(Path(CLOTHOID), "osculating", waypoint_spacing=spacing)
        worst.append(np.abs(pp.steer(osc, poses, 2.0).angle - a).max())
    # measured: 0.079 deg at 1 m, 0.0054 deg at 0.25 m waypoint spacing
    assert worst[1] < math.radians(0.02) and worst[0] < math.radians(0.2)
    assert worst[0] / worst[1] > 4.0  # the reduction converges as the waypoints get denser
    assert worst[1] > 0  # they are different methods


def test_projection_warm_start_equals_the_kd_tree_fix():
    road = CurveRoad(Path(CLOTHOID))
    rng = np.random.default_rng(5)
    poses = random_poses(road, rng, 100)
    cold = road.project(poses[:, :2])
    warm = road.project(poses[:, :2], hint=cold + rng.uniform(-0.5, 0.5, 100))
    np.testing.assert_allclose(warm, cold, atol=1e-9)


def test_closed_polyline_has_no_seam():
    t = np.linspace(0, 2 * math.pi, 400, endpoint=False)
    loop = CurveRoad(Polyline(np.stack((10 * np.cos(t), 10 * np.sin(t)), -1), closed=True))
    assert loop.closed
    near_seam = np.array([[10.2, -0.01], [10.2, 0.01]])
    s = loop.project(near_seam)
    assert s[0] > loop.length - 0.1 and s[1] < 0.1
    np.testing.assert_allclose(loop.lateral_offset(near_seam), -0.2, atol=2e-3)
    look = loop.lookahead(np.array([10.0, -0.05, math.pi / 2]), 1.0)
    assert not look.fallback and look.point[0] > 0.9


def test_opendrive_lane_road():
    net = read_opendrive(DATA / "esmini" / "curves.xodr")
    lane = CurveRoad(LaneCurve(net.roads[0], -1))
    assert not lane.closed
    rng = np.random.default_rng(6)
    poses = random_poses(lane, rng, 50, margin=20.0)
    s = rng.uniform(20, 1000, 50)
    pts = np.stack([lane.pose_at(si, 0.25)[:2] for si in s])
    np.testing.assert_allclose(lane.lateral_offset(pts), 0.25, atol=1e-4)  # joins: 1.6e-5 m gaps
    look = lane.lookahead(poses, 5.0)
    assert not look.fallback.any()
    np.testing.assert_allclose(np.hypot(*look.point.T), 5.0, atol=1e-12)
    velodrome = CurveRoad(
        LaneCurve(read_opendrive(DATA / "esmini" / "velodrome.xodr").roads[0], -1)
    )
    assert velodrome.closed


def test_bad_curve_roads():
    with pytest.raises(ValueError, match="lookahead_point"):
        CurveRoad(Path(CLOTHOID), "nearest")
    with pytest.raises(ValueError, match="at least 2 distinct"):
        Polyline(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="shape"):
        Polyline(np.zeros((3, 3)))


def test_a_run_crosses_the_seam_of_a_closed_opendrive_loop():
    from utpp.sim.simulate import simulate
    from utpp.vehicles.kinematic import Vehicle

    odr = read_opendrive(DATA / "esmini" / "velodrome.xodr").roads[0]
    loop = CurveRoad(LaneCurve(odr, -1))
    start = loop.pose_at(loop.length - 3.0, 0.2, 0.0)
    res = simulate(
        loop, PurePursuit(lookahead_gain=2.0), Vehicle(speed=2.0), start=start, dt=0.1, steps=60
    )
    assert res.steps == 60  # a loop has no end
    stations = loop.project(res.poses[0, :, :2])
    assert stations[0] > loop.length - 4 and stations[-1] < 10.0  # went round the seam
    assert np.abs(np.diff(res.lateral[0])).max() < 0.05  # no jump at the seam
    assert np.abs(res.lateral[0, -1]) < np.abs(res.lateral[0, 0])
