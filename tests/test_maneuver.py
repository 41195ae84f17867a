"""Manoeuvres with cusps (utpp.sim.maneuver): the reversal transform against the reversing bicycle
and a closed-form reverse pure pursuit, cusp detection, the segment runner, the parking
example, the experiment file and the command line."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utpp.cli import main
from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.controllers.baselines import Stanley
from utpp.kernels import vehicle as kv
from utpp.roads import Circle, Line
from utpp.roads.curve import CurveRoad, Polyline
from utpp.sim.config import ConfigError, load_config, parse_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.maneuver import (
    ManeuverError,
    PathSegment,
    body_poses,
    parallel_parking_waypoints,
    reversing_steer,
    run_maneuver,
    segment_seed,
    simulate_maneuver,
    split_at_cusps,
    travel_poses,
)
from utpp.sim.simulate import simulate
from utpp.uncertainty.noise import PaperNoise
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import Vehicle

PARKING_CSV = EXAMPLES / "parallel_parking.csv"
PARKING_TOML = EXAMPLES / "parallel_parking.toml"


# -- 1. the reversal transform against the reversing bicycle -------------------------------


def _rk4_reversing(pose, delta, v, wheelbase, dt, n=2000):
    """x' = v cos th, y' = v sin th, th' = v tan(delta) / L, integrated by RK4 (v < 0)."""

    def f(q):
        return np.array([v * math.cos(q[2]), v * math.sin(q[2]), v * math.tan(delta) / wheelbase])

    q = np.array(pose, dtype=float)
    h = dt / n
    for _ in range(n):
        k1 = f(q)
        k2 = f(q + h / 2 * k1)
        k3 = f(q + h / 2 * k2)
        k4 = f(q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


@pytest.mark.parametrize("delta", [0.3, -0.45, 1e-9, 0.0])
def test_reversing_is_forward_with_flipped_heading_exact_arc(delta):
    u, wheelbase, dt = 1.3, 2.7, 0.4
    pose = (1.0, -2.0, 0.7)
    truth = _rk4_reversing(pose, delta, -u, wheelbase, dt)
    # the equivalent forward vehicle: heading + pi, steering -delta, speed +u
    x, y, phi = kv.exact_arc_update(pose[0], pose[1], pose[2] + math.pi, -delta, u, wheelbase, dt)
    np.testing.assert_allclose([x, y, phi - math.pi], truth, rtol=0, atol=1e-11)


@pytest.mark.parametrize("delta", [0.3, -0.45, 0.0])
def test_reversing_is_forward_with_flipped_heading_paper_update(delta):
    # eq. 30-33 with v = -u, written out: move v T along the final heading theta + beta
    u, wheelbase, dt = 1.3, 2.7, 0.4
    x0, y0, th = 1.0, -2.0, 0.7
    beta = -u * dt * math.tan(delta) / wheelbase
    truth = (x0 - u * dt * math.cos(th + beta), y0 - u * dt * math.sin(th + beta), th + beta)
    x, y, phi = kv.paper_update(x0, y0, th + math.pi, -delta, u, wheelbase, dt)
    np.testing.assert_allclose([x, y, phi - math.pi], truth, rtol=0, atol=1e-14)


def test_travel_and_body_poses_are_inverse():
    poses = np.array([[1.0, 2.0, 0.3], [-4.0, 0.5, -2.0]])
    np.testing.assert_array_equal(travel_poses(poses, 1), poses)
    np.testing.assert_allclose(travel_poses(poses, -1)[:, 2], poses[:, 2] + math.pi)
    np.testing.assert_allclose(body_poses(travel_poses(poses, -1), -1), poses, atol=1e-15)


# -- 2. reverse pure pursuit: closed forms ------------------------------------------------


def _reverse_pp_on_x_axis(pose, d, wheelbase):
    """Reverse pure pursuit on the line y = 0 travelled towards -x, in closed form.

    The target is the intersection of the circle of radius d about the rear axle with the
    line, ahead in the direction of travel: (x - sqrt(d^2 - y^2), 0). PythonRobotics' reverse
    law: alpha = atan2(ty - y, tx - x) - phi with phi = theta + pi the direction of travel,
    delta = -atan(2 L sin(alpha) / d)."""
    x, y, theta = pose
    tx, ty = x - math.sqrt(d * d - y * y), 0.0
    alpha = math.atan2(ty - y, tx - x) - (theta + math.pi)
    return -math.atan2(2.0 * wheelbase * math.sin(alpha), d)


def test_reverse_steering_offset_closed_form():
    # facing +x, reversing towards -x, rear axle e to the left: delta = -atan(2 L e / d^2)
    wheelbase, d, e = 2.7, 2.0, 0.4
    pp = PurePursuit(wheelbase=wheelbase, lookahead_gain=0.0, min_lookahead=d)
    road = Line(0.0, 0.0, math.pi)
    got = reversing_steer(pp, road, [0.0, e, 0.0], speed=1.0).angle
    assert got == pytest.approx(-math.atan(2.0 * wheelbase * e / d**2), abs=1e-14)
    assert got < 0.0  # the rear swings right (towards the path) while reversing


def test_reverse_steering_matches_pythonrobotics_law_on_random_poses():
    rng = np.random.default_rng(5)
    wheelbase, d = 2.9, 2.5
    pp = PurePursuit(wheelbase=wheelbase, lookahead_gain=0.0, min_lookahead=d)
    road = Line(0.0, 0.0, math.pi)
    poses = np.column_stack(
        (rng.uniform(-5, 5, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-1.0, 1.0, 50))
    )
    got = reversing_steer(pp, road, poses, speed=1.0).angle
    want = [_reverse_pp_on_x_axis(p, d, wheelbase) for p in poses]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_reverse_steering_tangent_on_circle():
    # reversing along a ccw circle with the body facing against the travel: theta' = u / R
    # needs -u tan(delta) / L = u / R, delta = -atan(L / R)
    wheelbase, radius = 1.0, 5.0
    pp = PurePursuit(wheelbase=wheelbase, lookahead_gain=1.0)
    road = Circle(0.0, radius, radius, "ccw")  # at (0, 0) the direction of travel is +x
    got = reversing_steer(pp, road, [0.0, 0.0, math.pi], speed=1.0).angle
    assert got == pytest.approx(-math.atan(wheelbase / radius), abs=1e-14)


@pytest.mark.parametrize(("alpha", "atol"), [(1.0, 1e-13), (1e-3, 1e-6)])
def test_reverse_utpp_is_the_ut_of_the_reverse_law(alpha, atol):
    wheelbase, d = 2.7, 2.0
    cov = PoseCovariance.from_std(0.05, 0.1, math.radians(5.0))
    pp = PurePursuit(wheelbase=wheelbase, lookahead_gain=0.0, min_lookahead=d)
    ut = UnscentedPurePursuit(pp, cov, SigmaPoints(alpha=alpha, kappa=0.0))
    pose = np.array([1.0, 0.3, 0.1])
    got = float(reversing_steer(ut, Line(0.0, 0.0, math.pi), pose, speed=1.0).angle)
    # the scaled UT written out: L + lambda = alpha^2 (3 + kappa), sigma points +- columns of
    # sqrt(L + lambda) S, W0 = lambda / (L + lambda), Wi = 1 / (2 (L + lambda))
    scale = alpha**2 * 3.0
    lam = scale - 3.0
    cols = math.sqrt(scale) * np.diag([0.05, 0.1, math.radians(5.0)])
    points = [pose] + [pose + c for c in cols.T] + [pose - c for c in cols.T]
    values = [_reverse_pp_on_x_axis(p, d, wheelbase) for p in points]
    want = lam / scale * values[0] + sum(values[1:]) / (2.0 * scale)
    assert got == pytest.approx(want, abs=atol)


def test_stanley_is_refused_when_reversing():
    st = Stanley(2.7, 0.5, 1.0, None)
    with pytest.raises(ValueError, match="Stanley cannot reverse"):
        reversing_steer(st, Line(0.0, 0.0, math.pi), [0.0, 0.1, 0.0], speed=1.0)


# -- 3. the compiled loop on a reversing segment against an independent loop --------------


def test_compiled_reverse_segment_matches_an_independent_reversing_loop():
    wheelbase, u, dt, d = 2.7, 1.0, 0.1, 2.0
    seg = PathSegment(np.column_stack((np.linspace(0.0, -20.0, 41), np.zeros(41))), -1, (0, 40))
    pp = PurePursuit(wheelbase=wheelbase, lookahead_gain=0.0, min_lookahead=d)
    start = np.array([0.0, 0.4, 0.05])
    result = simulate_maneuver(
        [seg], pp, Vehicle(wheelbase, u, "exact"), start=start, dt=dt, steps=400
    ).results[0]
    n = int(result.row_counts[0])
    # independent: the physical reversing vehicle, v = -u, the closed-form reverse law and the
    # exact arc x1 = x + R (sin th1 - sin th), y1 = y - R (cos th1 - cos th), R = L / tan(delta)
    q, rows, steers = start.copy(), [], []
    while True:
        delta = _reverse_pp_on_x_axis(q, d, wheelbase)
        rows.append(q.copy())
        steers.append(delta)
        if -q[0] >= 20.0 - 1e-9:
            break
        q = _reversing_arc(q, delta, u, wheelbase, dt)
    assert n == len(rows)
    np.testing.assert_allclose(result.poses[0, :n], rows, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.steer[0, :n], steers, rtol=0, atol=1e-9)
    # body convention: the lateral offset is left of the vehicle (+y here, facing +x)
    np.testing.assert_allclose(result.lateral[0, :n], np.array(rows)[:, 1], atol=1e-9)
    # the heading error is the body yaw minus the body reference heading (0 here)
    wrapped = (np.array(rows)[:, 2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(result.heading_error[0, :n], wrapped, atol=1e-9)
    assert abs(rows[-1][1]) < 0.01  # converged onto the path while reversing


def _reversing_arc(q, delta, u, wheelbase, dt):
    """The physical exact arc at v = -u: th1 = th + v T tan(delta) / L and, for delta != 0,
    x1 = x + R (sin th1 - sin th), y1 = y - R (cos th1 - cos th) with R = L / tan(delta)."""
    th1 = q[2] - u * dt * math.tan(delta) / wheelbase
    r = wheelbase / math.tan(delta)
    dx = r * (math.sin(th1) - math.sin(q[2]))
    dy = -r * (math.cos(th1) - math.cos(q[2]))
    return np.array([q[0] + dx, q[1] + dy, th1])


def test_compiled_reverse_on_a_curve_with_noise_matches_the_physical_vehicle():
    # a reversing quarter circle (R = 6 m, clockwise in the direction of travel) with the
    # paper's redraw: the physical vehicle moves by the exact arc at v = -u, steered by
    # reversing_steer, and is redrawn by S z in global (x, y, theta) with the loop's own
    # normals (stream 0): the covariance needs no change for the reversed heading
    from utpp.kernels.loop import NOISE
    from utpp.kernels.rng import fill_row

    wheelbase, u, dt, radius = 2.7, 1.0, 0.1, 6.0
    h = np.linspace(0.0, math.pi / 2.0, 200)
    points = np.column_stack((radius * np.sin(h), radius * np.cos(h) - radius))  # from (0, 0)
    seg = PathSegment(points, -1, (0, 199))
    cov = PoseCovariance.from_matrix([[4e-4, 1e-4, 2e-4], [1e-4, 9e-4, -3e-4], [2e-4, -3e-4, 1e-3]])
    ut = UnscentedPurePursuit(
        PurePursuit(wheelbase=wheelbase, lookahead_gain=2.0), cov, SigmaPoints()
    )
    noise = PaperNoise(cov, 1e6)  # the lateral bound never acts
    start = np.array([0.0, 0.1, math.pi])  # body facing -x, travelling +x
    got = simulate_maneuver(
        [seg], ut, Vehicle(wheelbase, u, "exact"), start=start, dt=dt, steps=40, seed=3,
        noise=noise, first_run=4,
    ).results[0]  # fmt: skip
    road = seg.road()
    q, z = start.copy(), np.empty(3)
    for k in range(40):
        np.testing.assert_allclose(got.poses[0, k], q, rtol=0, atol=1e-9)
        delta = float(reversing_steer(ut, road, q, speed=u).angle)
        assert got.steer[0, k] == pytest.approx(delta, abs=1e-9)
        fill_row(3, 4, k, NOISE, z)
        q = _reversing_arc(q, delta, u, wheelbase, dt) + cov.factor @ z
    assert int(got.row_counts[0]) == 41  # 4 m of a 9.4 m arc: steps ran out first


def test_one_forward_segment_is_the_plain_simulation():
    points = np.column_stack((np.linspace(0.0, 15.0, 31), 0.02 * np.linspace(0.0, 15.0, 31) ** 2))
    seg = PathSegment(points, 1, (0, 30))
    cov = PoseCovariance.from_std(0.0, 0.05, math.radians(2.0))
    ut = UnscentedPurePursuit(PurePursuit(wheelbase=2.7, lookahead_gain=1.0), cov, SigmaPoints())
    kw = dict(dt=0.1, steps=300, runs=3, seed=11, noise=PaperNoise(cov, 0.3))
    vehicle = Vehicle(2.7, 1.5, "exact")
    got = simulate_maneuver([seg], ut, vehicle, start=[0.0, 0.2, 0.0], **kw).results[0]
    want = simulate(CurveRoad(Polyline(points)), ut, vehicle, start=[0.0, 0.2, 0.0], **kw)
    np.testing.assert_array_equal(got.poses, want.poses)
    np.testing.assert_array_equal(got.steer, want.steer)


# -- 4. cusps -------------------------------------------------------------------------------


def test_cusps_detected_where_the_path_turns_back():
    pts = [(0, 0), (1, 0), (2, 0), (1, 0.1), (0, 0.2), (1, 0.3)]
    segs = split_at_cusps(pts)
    assert [s.direction for s in segs] == [1, -1, 1]
    assert [s.rows for s in segs] == [(0, 2), (2, 4), (4, 5)]
    np.testing.assert_array_equal(segs[1].points[0], segs[0].points[-1])


def test_cusp_threshold():
    # a turn of 100 deg at (1, 0): no cusp at the default 120 deg, a cusp at 90 deg
    h = math.radians(180.0 - 100.0)
    pts = [(0.0, 0.0), (1.0, 0.0), (1.0 - math.cos(h), math.sin(h))]
    assert len(split_at_cusps(pts)) == 1
    assert [s.direction for s in split_at_cusps(pts, cusp_deg=90.0)] == [1, -1]
    with pytest.raises(ValueError, match="cusp_deg must be in"):
        split_at_cusps(pts, cusp_deg=60.0)


def test_direction_column_first_segment_reversing_and_duplicate_cusp():
    # the cusp point given twice (once per direction), a reversing start
    pts = [(0, 0), (-1, 0), (-2, 0), (-2, 0), (-1, 0.1), (0, 0.2)]
    segs = split_at_cusps(pts, [-1, -1, -1, 1, 1, 1])
    assert [s.direction for s in segs] == [-1, 1]
    assert [s.rows for s in segs] == [(0, 3), (3, 5)]
    assert len(segs[0].points) == 3  # the duplicate merged


def test_direction_column_in_conflict_with_the_geometry():
    straight = [(0, 0), (1, 0), (2, 0), (3, 0)]
    with pytest.raises(ManeuverError, match=r"turns by only 0\.000 deg") as info:
        split_at_cusps(straight, [1, 1, -1, -1])
    assert info.value.index == 2
    back = [(0, 0), (1, 0), (2, 0), (1, 0.1)]
    with pytest.raises(ManeuverError, match="with no change of direction") as info:
        split_at_cusps(back, [1, 1, 1, 1])
    assert info.value.index == 2
    with pytest.raises(ManeuverError, match="direction = 0: must be 1 or -1") as info:
        split_at_cusps(back, [1, 0, 1, 1])
    assert info.value.index == 1
    with pytest.raises(ManeuverError, match="at least 2 distinct"):
        split_at_cusps([(1, 1), (1, 1)])


@settings(max_examples=200, deadline=None)
@given(
    data=st.data(),
    pieces=st.integers(1, 5),
    start_reversing=st.booleans(),
)
def test_cusps_found_on_random_manoeuvres(data, pieces, start_reversing):
    # pieces of 2..12 stretches of 0.05..2 m turning by at most 40 deg at a waypoint, each
    # next piece leaving its start turned back by 180 deg minus at most 40 deg
    turn = st.floats(-math.radians(40), math.radians(40))
    heading, xy, points, cusp_rows, directions = 0.0, np.zeros(2), [np.zeros(2)], [], []
    sense = -1 if start_reversing else 1
    for k in range(pieces):
        if k:
            heading += math.pi - data.draw(turn)
            cusp_rows.append(len(points) - 1)
            sense = -sense
        for i in range(data.draw(st.integers(2, 12))):
            if i:
                heading += data.draw(turn)
            xy = xy + data.draw(st.floats(0.05, 2.0)) * np.array(
                [math.cos(heading), math.sin(heading)]
            )
            points.append(xy)
            directions.append(sense)
    directions.append(sense)  # the last row's (not used)
    given_column = split_at_cusps(points, directions)
    geometric = split_at_cusps(points)
    bounds = [0, *cusp_rows, len(points) - 1]
    assert [g.rows for g in given_column] == list(itertools.pairwise(bounds))
    assert [g.rows for g in geometric] == [g.rows for g in given_column]
    want = [(-1 if start_reversing else 1) * (-1) ** k for k in range(pieces)]
    assert [g.direction for g in given_column] == want
    assert [g.direction for g in geometric] == [(-1) ** k for k in range(pieces)]  # forward first


# -- 5. the parking example ---------------------------------------------------------------


def _menger(a, b, c):
    ab, bc, ca = np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)
    cross = (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]
    return 2.0 * cross / (ab * bc * ca)


def test_parallel_parking_construction():
    radius, offset, approach, settle = 5.0, 2.5, 8.0, 1.5
    points, directions = parallel_parking_waypoints(radius, offset, approach, settle, 0.05)
    segs = split_at_cusps(points, directions)
    assert [s.direction for s in segs] == [1, -1, 1]
    # the geometry alone finds the same cusps
    assert [s.rows for s in split_at_cusps(points)] == [s.rows for s in segs]
    a = math.acos(1.0 - offset / (2.0 * radius))
    np.testing.assert_allclose(segs[0].points[[0, -1]], [[0, offset], [approach, offset]])
    back = approach - 2.0 * radius * math.sin(a)
    np.testing.assert_allclose(segs[1].points[-1], [back, 0.0], atol=1e-12)
    np.testing.assert_allclose(segs[2].points[-1], [back + settle, 0.0], atol=1e-12)
    assert segs[1].length == pytest.approx(2.0 * radius * a, rel=1e-4)  # chords of the arcs
    # every waypoint of the reversing S lies on a circle of radius R: Menger curvature 1/R,
    # turning towards the kerb first (ccw in the direction of travel), then back
    p = segs[1].points
    k = np.array([_menger(p[i - 1], p[i], p[i + 1]) for i in range(1, len(p) - 1)])
    mid = len(p) // 2
    np.testing.assert_allclose(np.abs(k[np.abs(np.arange(len(k)) + 1 - mid) > 1]), 1 / radius)
    assert np.all(k[: mid - 2] > 0) and np.all(k[mid + 1 :] < 0)
    assert np.max(np.hypot(*np.diff(points, axis=0).T)) <= 0.05 + 1e-12


def test_example_waypoint_file_is_the_construction():
    from utpp.roads.files import read_directed_waypoints

    points, directions, _ = read_directed_waypoints(PARKING_CSV)
    want_p, want_d = parallel_parking_waypoints()
    np.testing.assert_allclose(points, want_p, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(directions, want_d)


@pytest.fixture(scope="module")
def parking_noise_free():
    config = load_config(PARKING_TOML)
    raw = config.to_dict()
    raw["controller"]["type"] = "pp"
    raw["noise"]["enabled"] = False
    raw["simulation"]["runs"] = 1
    return run_maneuver(parse_config(raw))


def test_noise_free_pp_parks(parking_noise_free):
    result = parking_noise_free
    assert result.directions == (1, -1, 1)
    assert result.reached_end.all()
    rms = [float(m.rms_lateral[0]) for m in result.metrics()]
    assert rms[0] < 1e-12  # starts on the straight
    assert rms[1] < 0.06 and rms[2] < 0.03  # the S cut by the 1.5 m look-ahead
    # each segment starts where the previous one stopped, the body heading continuous
    for j in range(2):
        np.testing.assert_allclose(result.results[j + 1].poses[:, 0], result.final_poses(j))
    end = result.final_poses(2)[0]
    goal = result.segments[2].points[-1]
    # stopped within one step (u T = 0.1 m) past the end, aligned with the kerb
    assert 0.0 <= end[0] - goal[0] <= 0.1 + 1e-9
    assert abs(end[1]) < 0.05 and abs(end[2]) < math.radians(1.0)
    # reversing: the steering turns the rear towards the kerb first (right: delta < 0)
    steer = result.results[1].steer[0]
    assert steer[np.isfinite(steer)][5] < 0.0
    np.testing.assert_allclose(result.start_times[0], [0.0, 8.0, 15.2], atol=1e-9)


def test_noisy_maneuver_reproducible_per_run_and_segment_streams():
    config = load_config(PARKING_TOML)
    raw = config.to_dict()
    raw["simulation"]["runs"] = 3
    all3 = run_maneuver(parse_config(raw))
    assert all3.reached_end.all()
    segs = all3.segments
    # the objects of the example file, built by hand; run 2 alone
    cov = PoseCovariance.from_std(0.02, 0.02, math.radians(2.0))
    pp = PurePursuit(
        wheelbase=2.7, lookahead_gain=1.0, min_lookahead=1.5, max_steer=math.radians(35)
    )
    ut = UnscentedPurePursuit(pp, cov, SigmaPoints(alpha=1e-3, kappa=0.0, beta=2.0))
    start = all3.results[0].poses[2, 0]
    np.testing.assert_array_equal(start, [0.0, 2.5, 0.0])
    alone = simulate_maneuver(
        segs, ut, Vehicle(2.7, 1.0, "exact"), start=start, dt=0.1, steps=200, runs=1, seed=0,
        noise=PaperNoise(cov, 0.3), first_run=2,
    )  # fmt: skip
    for a, b in zip(all3.results, alone.results, strict=True):
        n = int(b.row_counts[0])
        np.testing.assert_array_equal(a.poses[2, :n], b.poses[0, :n])
    seeds = [segment_seed(0, j) for j in range(3)]
    assert seeds[0] == 0 and len(set(seeds)) == 3 and all(0 <= s < 2**63 for s in seeds)
    assert segment_seed(0, 1) == segment_seed(0, 1) != segment_seed(1, 1)


def test_start_relative_to_a_reversing_first_segment():
    seg = PathSegment(np.array([[0.0, 0.0], [-10.0, 0.0]]), -1, (0, 1))
    from utpp.sim.maneuver import _start_pose

    pose = _start_pose((seg,), {"start_lateral": 0.3, "start_heading_deg": 10.0})
    # facing +x (against the travel), 0.3 m to the vehicle's left (+y), 10 deg to the left
    np.testing.assert_allclose(pose, [0.0, 0.3, math.radians(10.0)], atol=1e-15)


# -- 6. experiment files and the command line ---------------------------------------------


def _write(tmp_path: Path, csv: str, **sections) -> Path:
    (tmp_path / "path.csv").write_text(csv)
    text = '[road]\ntype = "maneuver"\nfile = "path.csv"\n'
    for name, body in sections.items():
        text += f"[{name}]\n{body}\n"
    path = tmp_path / "m.toml"
    path.write_text(text)
    return path


def test_cli_simulate_writes_per_segment_metrics(tmp_path, capsys):
    config = tmp_path / "parking.toml"
    waypoints = tmp_path / "waypoints" / "parallel_parking.csv"  # a user's file: copied
    waypoints.parent.mkdir()
    waypoints.write_bytes(PARKING_CSV.read_bytes())
    text = PARKING_TOML.read_text().replace('"parallel_parking.csv"', f'"{waypoints}"')
    config.write_text(text.replace("runs = 20", "runs = 2"))
    assert main(["simulate", str(config), "--out", str(tmp_path / "out")]) == 0
    assert "segment 1: reversing, 7.227 m, 2/2 runs reached its end" in capsys.readouterr().out
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {
        "config.toml", "maneuver.png", "metrics.csv", "road", "summary.json", "trajectories.csv",
    }  # fmt: skip
    assert (out / "road" / "parallel_parking.csv").read_bytes() == PARKING_CSV.read_bytes()
    rows = (out / "metrics.csv").read_text().splitlines()
    head = rows[0].split(",")
    assert head[:5] == ["run", "segment", "direction", "length", "reached_end"]
    assert "rms_lateral" in head and len(rows) == 1 + 2 * 3
    summary = json.loads((out / "summary.json").read_text())
    assert [s["direction"] for s in summary["segments"]] == [1, -1, 1]
    assert all(s["runs_reached_end"] == 2 for s in summary["segments"])
    traj = np.genfromtxt(out / "trajectories.csv", delimiter=",", names=True)
    for run in (0, 1):
        t = traj["t"][traj["run"] == run]
        assert np.all(np.diff(t) >= 0.0) and set(traj["segment"][traj["run"] == run]) == {0, 1, 2}
    # the resolved config runs again
    assert load_config(out / "config.toml").road["type"] == "maneuver"


def test_bad_direction_names_the_line(tmp_path, capsys):
    path = _write(tmp_path, "x,y,direction\n0,0,1\n1,0,0\n2,0,1\n")
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "path.csv: line 3: direction = '0': must be 1 (forward) or -1 (reversing)" in err
    assert not (tmp_path / "o").exists()


def test_direction_change_without_a_cusp_names_the_line(tmp_path):
    path = _write(tmp_path, "x,y,direction\n0,0,1\n1,0,1\n2,0,-1\n3,0,-1\n")
    with pytest.raises(ConfigError, match=r"path.csv: line 4: the direction changes from 1 to -1"):
        run_maneuver(load_config(path))


def test_reversing_rows_in_a_waypoints_road_are_refused(tmp_path):
    (tmp_path / "p.csv").write_text("x,y,direction\n0,0,1\n1,0,-1\n2,0,-1\n")
    raw = {"road": {"type": "waypoints", "file": str(tmp_path / "p.csv")}}
    with pytest.raises(ConfigError, match=r"line 3: direction = -1 .* type = \"maneuver\""):
        build_experiment(parse_config(raw))


def test_maneuver_only_in_simulate_and_without_stanley(tmp_path):
    path = _write(tmp_path, "x,y\n0,0\n5,0\n10,0\n5,0.1\n0,0.2\n", controller='type = "stanley"')
    config = load_config(path)
    with pytest.raises(ConfigError, match="front-axle reference would be a point one wheelbase"):
        run_maneuver(config)
    with pytest.raises(ConfigError, match="driven segment by segment; run it with `utpp simulate`"):
        build_experiment(config)
    with pytest.raises(ConfigError, match=r"\[road\] cusp_deg = 45.0: must be in \[90, 179\] deg"):
        parse_config(
            {"road": {"type": "maneuver", "file": str(tmp_path / "path.csv"), "cusp_deg": 45.0}}
        )


def test_segment_shorter_than_one_step_is_refused(tmp_path):
    path = _write(tmp_path, "x,y\n0,0\n5,0\n4.95,0.001\n", vehicle="speed = 1.0")
    with pytest.raises(ConfigError, match=r"segment 1 \(waypoint rows 1 to 2\) is 0.05"):
        run_maneuver(load_config(path))
