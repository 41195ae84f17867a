"""The speed profile along the road (utpp.kernels.profile, utpp.vehicles.speed_profile,
``[speed_profile]``) against independent computations: the closed form on a circle
(``sqrt(a_lat R)``), the braking parabola ``v^2 = v_c^2 + 2 b (s_c - s)`` before a circle,
and the largest feasible profile as the pointwise minimum over every station's cap carried
at the acceleration and braking limits (a shortest path of the difference constraints on
``v^2``, brute force over all pairs); then the closed loop's speed against ``v(s)``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utpp.errors import ConfigError, ParameterError
from utpp.kernels import profile as kp
from utpp.roads import Circle, Line
from utpp.roads.curve import CurveRoad, LaneCurve, Path
from utpp.roads.files import chain_segments
from utpp.roads.opendrive import read_opendrive
from utpp.roads.table import build_table
from utpp.sim.config import apply_overrides, dump_config, json_schema, load_config, parse_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment
from utpp.sim.maneuver import run_maneuver
from utpp.sim.simulate import simulate
from utpp.sim.tracker import Tracker
from utpp.vehicles.speed_profile import SpeedProfile


def brute_force(cap, arc, closed, a, b):
    """``v_i^2 = min_j cap_j^2 + 2 a d(j -> i)`` (``j`` before ``i``) or ``+ 2 b d(i -> j)``
    (``j`` after ``i``), ``d`` the arc length between them; on a loop both ways round."""
    s = np.concatenate([[0.0], np.cumsum(arc)])
    if closed:
        s, cap = s[:-1], cap[:-1]
        length = float(np.sum(arc))
    c2 = cap[None, :] ** 2
    d = s[:, None] - s[None, :]  # d[i, j] = s_i - s_j
    if closed:
        # accelerating from j forward to i, or braking from i forward to j
        u = np.minimum(c2 + 2 * a * np.mod(d, length), c2 + 2 * b * np.mod(-d, length))
    else:
        u = np.where(d >= 0, c2 + 2 * a * d, c2 - 2 * b * d)
    v = np.sqrt(u.min(axis=1))
    return np.append(v, v[0]) if closed else v


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_forward_backward_is_the_largest_feasible_profile(closed, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    kappa = rng.choice([0.0, 0.02, -0.1, 0.3], n) * rng.uniform(0.5, 1.5, n)
    arc = rng.uniform(0.2, 3.0, n - 1)
    a_lat, a, b, v_max = 3.0, float(rng.uniform(0.3, 3)), float(rng.uniform(0.3, 6)), 15.0
    out = np.empty(n)
    kp.forward_backward(kappa, arc, closed, a_lat, a, b, v_max, np.empty(n), out)
    cap = np.minimum(v_max, np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-300)))
    if closed:
        kappa[-1] = kappa[0]
        cap[-1] = cap[0]
    np.testing.assert_allclose(out, brute_force(cap, arc, closed, a, b), rtol=1e-13, atol=0)
    # and it is feasible
    assert np.all(out <= cap * (1 + 1e-13))
    du = np.diff(out**2)
    assert np.all(du <= 2 * a * arc * (1 + 1e-12) + 1e-12)
    assert np.all(-du <= 2 * b * arc * (1 + 1e-12) + 1e-12)


def test_on_a_circle_the_profile_is_the_constant_cap():
    table = build_table(Circle(0.0, 20.0, 20.0, "ccw"))
    ds, v = SpeedProfile(2.0, 1.0, 3.0, 30.0).speeds(table)
    assert v.size == math.ceil(2 * math.pi * 20 / 0.5) + 1
    assert ds * (v.size - 1) == pytest.approx(2 * math.pi * 20, rel=1e-15)
    np.testing.assert_allclose(v, math.sqrt(2.0 * 20.0), rtol=1e-14)
    _, fast = SpeedProfile(20.0, 1.0, 3.0, 5.0).speeds(table)
    np.testing.assert_array_equal(fast, 5.0)  # below the cap: the largest speed


def test_on_a_line_the_profile_is_the_largest_speed():
    _, v = SpeedProfile(2.0, 1.0, 3.0, 7.0).speeds(build_table(Line(0, 0, 0.3)))
    assert v.tolist() == [7.0]


def line_then_circle(line=60.0, radius=20.0, turn=math.pi):
    """A 60 m line, then a half circle of radius 20 m, then a 60 m line (a path road)."""
    pieces = [
        {"type": "line", "length": line},
        {"type": "arc", "length": radius * turn, "curvature": 1 / radius},
        {"type": "line", "length": line},
    ]
    segments = chain_segments((0.0, 0.0, 0.0), pieces)
    return CurveRoad(Path(segments))


def test_braking_parabola_before_and_acceleration_after_the_circle():
    a_lat, a, b, v_max, radius = 2.0, 1.0, 1.5, 12.0, 20.0
    road = line_then_circle(radius=radius)
    ds, v = SpeedProfile(a_lat, a, b, v_max, 0.25).speeds(build_table(road))
    s = np.arange(v.size) * ds
    v_c = math.sqrt(a_lat * radius)
    # the curvature is sampled at the stations: the circle's first and last of them
    s_c, s_e = s[s >= 60.0][0], s[s <= 60.0 + math.pi * radius][-1]
    assert s_c - 60.0 < ds
    want = np.full_like(s, v_c)
    before, after = s < s_c, s > s_e
    want[before] = np.minimum(v_max, np.sqrt(v_c**2 + 2 * b * (s_c - s[before])))
    want[after] = np.minimum(v_max, np.sqrt(v_c**2 + 2 * a * (s[after] - s_e)))
    np.testing.assert_allclose(v, want, rtol=0, atol=1e-9)
    assert v[0] == pytest.approx(v_max) and v[-1] == pytest.approx(v_max)


def test_interpolation_is_linear_in_v_squared():
    speeds = np.array([1.0, 3.0, 2.0])
    assert kp.profile_speed(speeds, 2.0, 1.0, False) == pytest.approx(math.sqrt(5.0), abs=1e-15)
    assert kp.profile_speed(speeds, 2.0, -1.0, False) == 1.0
    assert kp.profile_speed(speeds, 2.0, 9.0, False) == 2.0
    assert kp.profile_speed(speeds, 2.0, 5.0, True) == pytest.approx(math.sqrt(5.0), abs=1e-15)


def independent_speed(ds, v, s):
    return np.sqrt(np.interp(s, np.arange(v.size) * ds, v**2))


CURVES = {
    "road": {"type": "opendrive", "file": str(MAPS / "opendrive/esmini/curves.xodr"),
             "road_id": "1", "lane_id": -1},
    "vehicle": {"model": "exact", "wheelbase": 2.7, "speed": 25.0},
    "controller": {"type": "pp", "lookahead_gain": 0.6, "min_lookahead": 4.0},
    "noise": {"enabled": False},
    "speed_profile": {"max_lateral_accel": 4.0, "max_accel": 2.0, "max_brake": 4.0},
    "simulation": {"dt": 0.05, "steps": 400},
}  # fmt: skip


def test_closed_loop_commands_the_profile_at_its_station_and_steers_at_the_actual_speed():
    config = parse_config(CURVES)
    e = build_experiment(config)
    assert e.speed_profile == SpeedProfile(4.0, 2.0, 4.0, 25.0, 0.5)
    r = simulate(**e.simulate_kwargs())
    n = int(r.rows[0])
    ds, v = e.speed_profile.speeds(build_table(e.road))
    assert v.min() < 20.0 < 24.9 < v.max()  # the curves slow it down
    want = independent_speed(ds, v, r.station[0, :n])
    np.testing.assert_allclose(r.speed[0, :n], want, rtol=0, atol=1e-12)
    # the law's speed at row k: the speed of row k - 1 (the start: the profile's)
    actual = np.concatenate([[want[0]], r.speed[0, : n - 1]])
    for k in range(0, n, 37):
        got = e.controller.steer(e.road, r.poses[0, k], actual[k], station=r.station[0, k])
        assert got.angle == pytest.approx(r.steer[0, k], abs=1e-9)
    # the lateral acceleration stays near the limit it was planned for
    kappa = np.diff(r.poses[0, :n, 2]) / (r.speed[0, : n - 1] * 0.05)
    assert np.max(np.abs(kappa) * r.speed[0, : n - 1] ** 2) < 4.0 * 1.2


def test_the_st_model_follows_the_profile_through_the_speed_actuator():
    raw = {**CURVES, "vehicle": {"model": "st", "speed": 25.0, "speed_time_constant": 0.2,
                                "max_acceleration": 3.0, "max_braking": 6.0}}  # fmt: skip
    e = build_experiment(parse_config(raw))
    r = simulate(**e.simulate_kwargs())
    n = int(r.rows[0])
    ds, v = e.speed_profile.speeds(build_table(e.road))
    want = independent_speed(ds, v, r.station[0, :n])
    assert np.max(np.abs(r.speed[0, :n] - want)) < 4.0 * 0.2 * 1.1  # the lag: b tau late
    assert np.max(np.abs(r.lateral[0, :n])) <= 0.5  # from its start 0.5 m off the lane
    assert np.all(np.diff(r.speed[0, :n]) <= 3.0 * 0.05 + 1e-12)


def test_without_the_table_nothing_changes():
    raw = {k: v for k, v in CURVES.items() if k != "speed_profile"}
    config = parse_config(raw)
    assert "speed_profile" not in config.to_dict()
    assert "speed_profile" not in dump_config(config)
    assert build_experiment(config).speed_profile is None
    assert "speed_profile" not in build_experiment(config).simulate_kwargs()


def test_max_speed_and_station_step_are_read_and_the_sweep_key_applies():
    raw = {**CURVES, "speed_profile": {**CURVES["speed_profile"], "max_speed": 12.0,
                                       "station_step": 0.2}}  # fmt: skip
    e = build_experiment(parse_config(raw))
    assert e.speed_profile == SpeedProfile(4.0, 2.0, 4.0, 12.0, 0.2)
    swept = apply_overrides(parse_config(CURVES), {"speed_profile.max_lateral_accel": 3.0})
    assert swept.speed_profile["max_lateral_accel"] == 3.0
    # a sweep key on a file without the table names the keys it still needs
    bare = parse_config({k: v for k, v in CURVES.items() if k != "speed_profile"})
    with pytest.raises(ConfigError, match=r"^\[speed_profile\] max_accel: missing"):
        apply_overrides(bare, {"speed_profile.max_lateral_accel": 3.0})


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"max_lateral_accel": -1.0, "max_accel": 1.0, "max_brake": 1.0},
         r"^\[speed_profile\] max_lateral_accel = -1\.0: must be"),
        ({"max_lateral_accel": 1.0, "max_accel": 0.0, "max_brake": 1.0},
         r"^\[speed_profile\] max_accel = 0\.0: must be"),
        ({"max_lateral_accel": 1.0, "max_accel": 1.0, "max_brake": "x"},
         r"^\[speed_profile\] max_brake = 'x': must be a number"),
        ({"max_lateral_accel": 1.0, "max_accel": 1.0},
         r"^\[speed_profile\] max_brake: missing"),
        ({}, r"^\[speed_profile\] max_lateral_accel: missing"),
        ({"max_lateral_accel": 1.0, "max_accel": 1.0, "max_brake": 1.0, "max_speed": 2000.0},
         r"^\[speed_profile\] max_speed = 2000\.0: must be"),
        ({"max_lateral_accel": 1.0, "max_accel": 1.0, "max_brake": 1.0, "station_step": 0.0},
         r"^\[speed_profile\] station_step = 0\.0: must be"),
        ({"max_lateral_accel": 1.0, "max_accel": 1.0, "max_brake": 1.0, "a_lat": 1.0},
         r"^\[speed_profile\] a_lat: unknown key"),
    ],
)  # fmt: skip
def test_bad_values_are_refused_in_one_line_naming_the_key(table, message):
    with pytest.raises(ConfigError, match=message) as info:
        parse_config({**CURVES, "speed_profile": table})
    assert "\n" not in str(info.value)


def test_the_profile_object_refuses_bad_values():
    with pytest.raises(ParameterError, match=r"SpeedProfile.max_brake must be a finite"):
        SpeedProfile(1.0, 1.0, math.nan, 3.0)


def test_schema_declares_the_table_and_its_required_keys():
    section = json_schema()["properties"]["speed_profile"]
    assert section["required"] == ["max_lateral_accel", "max_accel", "max_brake"]
    assert set(section["properties"]) == {
        "max_lateral_accel", "max_accel", "max_brake", "max_speed", "station_step"
    }  # fmt: skip


def test_tracker_refuses_a_speed_profile(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text(dump_config(parse_config(CURVES)))
    with pytest.raises(ConfigError, match=r"^\[speed_profile\]: Tracker steers"):
        Tracker.from_config(path)


def test_a_lane_curve_profile_uses_the_lane_arc_length():
    """On a lane offset from its road's reference line the station is the reference line's
    and the arc length the lane's: the profile's passes run on the lane's."""
    net = read_opendrive(MAPS / "opendrive/esmini/curves.xodr", warn=False)
    road = CurveRoad(LaneCurve(net.road("1"), -1))
    table = build_table(road)
    ds, n = SpeedProfile(4.0, 2.0, 4.0, 25.0).stations(table)
    kappa, arc = np.empty(n), np.empty(n - 1)
    kp.sample_road(table, ds, kappa, arc)
    fine = road.curve.point(np.linspace(0.0, (n - 1) * ds, 40 * (n - 1) + 1))
    chords = np.hypot(*np.diff(fine, axis=0).T).reshape(n - 1, 40).sum(axis=1)
    np.testing.assert_allclose(arc, chords, rtol=3e-3)  # Simpson across the lane's kinks
    assert np.sum(arc) == pytest.approx(np.sum(chords), rel=1e-5)


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"speed_profile.max_lateral_accel": 2.0, "speed_profile.max_accel": 1.0,
          "speed_profile.max_brake": 1.0}, r"\[speed_profile\]"),
        ({"noise.localization_delay": 0.1}, r"\[noise\] localization_delay"),
    ],
)  # fmt: skip
def test_a_maneuver_refuses_both_in_one_line(overrides, key):
    config = apply_overrides(load_config(EXAMPLES / "parallel_parking.toml"), overrides)
    with pytest.raises(ConfigError, match=rf"^{key}: not on a manoeuvre"):
        run_maneuver(config)
