"""The localization delay (``[noise] localization_delay``, ``simulate(localization_delay=)``):
the controller sees the view of ``d`` periods ago (the start pose before that), the UKF is
corrected with the measurement of ``d`` periods ago. Against the NumPy oracle's delayed
loop (:mod:`oracle.numpy_simulate`) and the delayed-input closed form on a straight road."""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracle.numpy_simulate import simulate as oracle_simulate
from test_compiled_oracle import COV, MEASURED, PP, ROADS, UKF, UT1, start_of
from utpp.errors import ConfigError, ParameterError
from utpp.roads import Line
from utpp.sim.config import apply_overrides, dump_config, parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.sim.tracker import Tracker
from utpp.uncertainty.noise import PaperNoise
from utpp.vehicles.kinematic import Vehicle

CASES = {
    "circle pp paper noise": ("circle", PP, {"noise": PaperNoise(COV, 0.5)}),
    "clothoid utpp paper noise": ("clothoid", UT1, {"noise": PaperNoise(COV, 0.5)}),
    "lane pp measured": ("lane", PP, {"noise": MEASURED}),
    "circle utpp measured ukf": ("circle", UT1, {"noise": MEASURED, "estimator": UKF}),
    "circle pp no noise": ("circle", PP, {}),
}


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("delay", [1, 4])
def test_the_delayed_loop_matches_the_oracle(name, delay):
    road_name, controller, extra = CASES[name]
    road = ROADS[road_name]()
    kw = dict(start=start_of(road), dt=0.1, steps=150, seed=3, **extra)
    got = simulate(road, controller, Vehicle(), runs=2, localization_delay=delay * 0.1, **kw)
    for k in range(2):
        want = oracle_simulate(
            road, controller, Vehicle(), runs=1, first_run=k, localization_delay=delay, **kw
        )
        n = int(got.rows[k])
        assert n == want.poses.shape[1]
        np.testing.assert_allclose(got.poses[k, :n], want.poses[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.steer[k, :n], want.steer[0], rtol=0, atol=1e-6)
        if want.observed is not None:
            np.testing.assert_allclose(got.observed[k, :n], want.observed[0], rtol=0, atol=1e-6)
    plain = simulate(road, controller, Vehicle(), runs=2, **kw)
    assert np.abs(plain.poses[0] - got.poses[0]).max() > 1e-3  # the delay matters


def test_on_a_straight_road_the_steering_is_the_law_of_the_pose_d_periods_ago():
    road = Line(0.0, 0.0, 0.0)
    d = 5
    r = simulate(road, PP, Vehicle(1.0, 1.0, "exact"), start=[0.0, 0.5, 0.0], dt=0.1,
                 steps=80, localization_delay=d * 0.1)  # fmt: skip
    start = PP.steer(road, np.array([0.0, 0.5, 0.0]), 1.0).angle
    np.testing.assert_array_equal(r.steer[0, :d], start)  # the start pose, d periods
    for k in range(d, 81):
        want = PP.steer(road, r.poses[0, k - d], 1.0, station=r.station[0, k - d]).angle
        assert r.steer[0, k] == pytest.approx(want, abs=1e-12)
    # late steering overshoots: 0.3 m to the other side, ten times the undelayed loop's
    plain = simulate(road, PP, Vehicle(1.0, 1.0, "exact"), start=[0.0, 0.5, 0.0], dt=0.1,
                     steps=80)  # fmt: skip
    assert r.lateral[0].min() < -0.25 and plain.lateral[0].min() > -0.03


def test_the_delay_must_be_whole_periods():
    road = Line(0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match=r"^localization_delay = 0\.15: must be a whole"):
        simulate(road, PP, Vehicle(), start=[0, 0.5, 0], dt=0.1, steps=3, localization_delay=0.15)
    with pytest.raises(ParameterError, match=r"^localization_delay must be a finite"):
        simulate(road, PP, Vehicle(), start=[0, 0.5, 0], dt=0.1, steps=3, localization_delay=-1)


BASE = {
    "road": {"type": "circle", "radius": 5.0},
    "controller": {"type": "pp"},
    "simulation": {"steps": 50},
}


def test_the_key_is_read_refused_in_one_line_and_absent_by_default(tmp_path):
    config = parse_config(BASE)
    assert "localization_delay" not in config.noise
    assert "localization_delay" not in dump_config(config)
    assert "localization_delay" not in build_experiment(config).simulate_kwargs()
    delayed = apply_overrides(config, {"noise.localization_delay": 0.3})
    assert build_experiment(delayed).localization_delay == 0.3
    with pytest.raises(ConfigError, match=r"^\[noise\] localization_delay = 0\.25: must be a "
                       r"whole number of periods \(\[simulation\] dt = 0\.1 s\)"):  # fmt: skip
        build_experiment(apply_overrides(config, {"noise.localization_delay": 0.25}))
    with pytest.raises(ConfigError, match=r"^\[noise\] localization_delay = -0\.1: must be"):
        apply_overrides(config, {"noise.localization_delay": -0.1})
    path = tmp_path / "exp.toml"
    path.write_text(dump_config(delayed))
    with pytest.raises(ConfigError, match=r"^\[noise\] localization_delay: Tracker steers"):
        Tracker.from_config(path)


def test_the_file_runs_as_the_direct_call():
    config = parse_config({**BASE, "noise": {"localization_delay": 0.2}})
    e = build_experiment(config)
    got = simulate(**e.simulate_kwargs())
    kw = e.simulate_kwargs()
    assert kw["localization_delay"] == 0.2
    direct = simulate(e.road, e.controller, e.vehicle, start=e.start, dt=e.dt, steps=e.steps,
                      noise=e.noise, localization_delay=0.2)  # fmt: skip
    np.testing.assert_array_equal(got.poses, direct.poses)
    assert math.isfinite(float(got.metrics.rms_lateral[0]))


BOTH = {
    "speed_profile.max_lateral_accel": 0.1,
    "speed_profile.max_accel": 0.5,
    "speed_profile.max_brake": 1.0,
    "noise.localization_delay": 0.3,
    "simulation.steps": 600,
}


def test_the_gymnasium_environment_reproduces_simulate_with_a_profile_and_a_delay():
    pytest.importorskip("gymnasium")
    from test_envs import CURVES, TOL, play, reference
    from utpp.envs import PathTrackingEnv

    env = PathTrackingEnv(CURVES, overrides=BOTH, lane_half_width=100.0)
    poses, steer, _, observations, _, _ = play(env, seed=4)
    ref = reference(CURVES, BOTH, seed=4)
    rows = int(ref.row_counts[0])
    assert np.abs(poses - ref.poses[0, :rows]).max() <= TOL
    assert np.abs(steer[1:] - ref.steer[0, : rows - 1]).max() <= 1e-12
    np.testing.assert_allclose(observations[1:, 2], ref.speed[0, : rows - 1], rtol=0, atol=1e-12)
    assert np.ptp(ref.speed[0, :rows]) > 0.5  # the profile changes the speed
