"""The Gymnasium environment (utpp.envs): reproduction of ``utpp simulate``'s runs, the
reward, termination, observation and action semantics, the vector environment's autoreset,
check_env, rendering and bad input."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import utpp.envs
from utpp.envs import PathTrackingEnv, PathTrackingVectorEnv, observation_names
from utpp.sim.config import ConfigError, apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
CURVES = EXAMPLES / "curves_utpp.toml"
TOL = 1e-9  # [m], the bar for the reproduction


def reference(path, overrides=None, *, seed, runs=1):
    """``utpp simulate``'s result for the file with overrides."""
    config = load_config(path)
    if overrides:
        config = apply_overrides(config, overrides)
    kwargs = build_experiment(config).simulate_kwargs()
    kwargs.update(runs=runs, seed=seed)
    return simulate(**kwargs)


def play(env, *, seed=None, residual=False):
    """One episode driven by the reference steering (or a zero residual): arrays of the
    true poses, applied steering, rewards, observations, and the final flags."""
    obs, info = env.reset(seed=seed)
    poses, steer, rewards, observations = [info["pose"]], [info["steer"]], [], [obs]
    done = False
    while not done:
        action = 0.0 if residual else info["reference_steer"]
        obs, reward, terminated, truncated, info = env.step(np.array([action]))
        poses.append(info["pose"])
        steer.append(info["steer"])
        rewards.append(reward)
        observations.append(obs)
        done = terminated or truncated
    return (
        np.array(poses),
        np.array(steer),
        np.array(rewards),
        np.array(observations),
        terminated,
        truncated,
    )


def test_paper_circle_episode_reproduces_simulate_run_0():
    env = gymnasium.make("utpp/PathTracking-v0", config=str(CIRCLE))
    poses, steer, _, _, terminated, truncated = play(env, seed=11)
    ref = reference(CIRCLE, seed=11)
    assert poses.shape == ref.poses[0].shape == (301, 3)
    assert np.abs(poses - ref.poses[0]).max() <= TOL
    assert truncated and not terminated
    # info["steer"] of step k is the steering applied from row k - 1 (row k - 1 of simulate)
    assert np.abs(steer[1:] - ref.steer[0, :-1]).max() <= 1e-12


def test_opendrive_lane_episode_reproduces_simulate_run_0_to_the_road_end():
    env = PathTrackingEnv(CURVES, lane_half_width=100.0)
    poses, _, _, _, terminated, truncated = play(env, seed=5)
    ref = reference(CURVES, seed=5)
    rows = int(ref.row_counts[0])
    assert rows < env.experiment.steps + 1  # the run ends at the end of the lane
    assert poses.shape == (rows, 3)
    assert np.abs(poses - ref.poses[0, :rows]).max() <= TOL
    assert terminated and not truncated


UKF_RATE = {
    "noise.model": "measurement",
    "estimator.type": "ukf",
    "uncertainty.vehicle.sigma_x": 0.1,
    "vehicle.max_steer_deg": 30.0,
    "vehicle.max_steer_rate_deg": 40.0,
    "vehicle.regulated_min_radius": 20.0,
    "vehicle.regulated_min_speed": 2.0,
    "simulation.steps": 400,
}


def test_opendrive_lane_with_ukf_measurement_and_actuator_limits_reproduces_simulate():
    env = PathTrackingEnv(CURVES, overrides=UKF_RATE, lane_half_width=100.0)
    poses, steer, _, observations, _, truncated = play(env, seed=2)
    ref = reference(CURVES, UKF_RATE, seed=2)
    assert truncated
    assert np.abs(poses - ref.poses[0]).max() <= TOL
    assert np.abs(steer[1:] - ref.steer[0, :-1]).max() <= 1e-12
    # the observed standard deviations are the UKF's
    std = np.sqrt(np.diagonal(ref.estimate_cov[0], axis1=-2, axis2=-1))
    np.testing.assert_allclose(observations[:, 3:6], std, rtol=0, atol=1e-12)
    # the observed speed is the regulated speed of the last period
    np.testing.assert_allclose(observations[1:, 2], ref.speed[0, :-1], rtol=0, atol=1e-12)


def test_zero_residual_reproduces_simulate_and_later_episodes_are_the_next_runs():
    env = PathTrackingEnv(CIRCLE, action="residual", overrides={"simulation.steps": 50})
    ref = reference(CIRCLE, {"simulation.steps": 50}, seed=3, runs=3)
    first = play(env, seed=3, residual=True)[0]
    second = play(env, residual=True)[0]  # no seed: the next run
    third = play(env, residual=True)[0]
    for k, poses in enumerate((first, second, third)):
        assert np.abs(poses - ref.poses[k]).max() <= TOL
    again = play(env, seed=3, residual=True)[0]
    np.testing.assert_array_equal(again, first)


def test_unseeded_first_reset_plays_the_files_seed():
    env = PathTrackingEnv(CIRCLE, overrides={"simulation.seed": 9, "simulation.steps": 20})
    poses = play(env)[0]
    ref = reference(CIRCLE, {"simulation.steps": 20}, seed=9)
    assert np.abs(poses - ref.poses[0]).max() <= TOL


def test_reward_is_minus_squared_true_offset_and_weighted_steering_rate():
    w = 0.05
    env = PathTrackingEnv(CIRCLE, rate_weight=w)
    _, _, rewards, _, _, _ = play(env, seed=4)
    ref = reference(CIRCLE, seed=4)
    e = ref.lateral[0, 1:]
    rate = np.diff(np.concatenate([[0.0], ref.steer[0, :-1]])) / ref.dt
    np.testing.assert_allclose(rewards, -(e**2 + w * rate**2), rtol=1e-12, atol=1e-15)


def test_terminates_when_the_true_offset_leaves_the_lane():
    width = 0.3
    env = PathTrackingEnv(CIRCLE, lane_half_width=width)
    poses, _, _, _, terminated, _ = play(env, seed=1)
    ref = reference(CIRCLE, seed=1)
    outside = np.flatnonzero(np.abs(ref.lateral[0, 1:]) > width)
    assert outside.size > 0
    assert terminated
    assert len(poses) - 1 == outside[0] + 1  # the step that left the lane is the last one


def test_observation_is_the_controllers_view_in_the_road_frame():
    ahead = (0.0, 3.0)
    env = PathTrackingEnv(CIRCLE, curvature_ahead=ahead, overrides={"simulation.steps": 30})
    _, _, _, obs, _, _ = play(env, seed=8)
    ref = reference(CIRCLE, {"simulation.steps": 30}, seed=8)
    assert obs.shape == (31, len(observation_names(ahead))) == (31, 8)
    # paper noise: the controller sees the (redrawn) pose itself
    np.testing.assert_allclose(obs[:, 0], ref.lateral[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(obs[:, 1], ref.heading_error[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(obs[:, 2], 1.0)
    np.testing.assert_allclose(obs[:, 3:6], [[0.0, 0.1, math.radians(10.0)]] * 31, atol=1e-15)
    np.testing.assert_allclose(obs[:, 6:], 1.0 / 5.0, rtol=1e-12)  # ccw circle, R = 5 m


def test_measured_observation_is_the_perceived_pose_not_the_truth():
    over = {"noise.model": "measurement", "simulation.steps": 40}
    env = PathTrackingEnv(CIRCLE, overrides=over)
    obs, info = env.reset(seed=6)
    ref = reference(CIRCLE, over, seed=6)
    road = env.experiment.road
    seen = ref.observed[0, 0]
    expected = road.lateral_offset(seen[:2])
    assert obs[0] == pytest.approx(float(expected), abs=1e-9)
    assert info["lateral_true"] == pytest.approx(float(ref.lateral[0, 0]), abs=1e-12)
    assert abs(obs[0] - info["lateral_true"]) > 1e-4  # the measurement is not the truth


def paper_update(pose, delta, speed, dt, wheelbase):
    """The paper's pose update (eq. 30-33), as bench/reference.py transcribes it."""
    x, y, yaw = pose
    beta = speed * dt * math.tan(delta) / wheelbase
    yaw += beta
    return np.array([x + speed * dt * math.cos(yaw), y + speed * dt * math.sin(yaw), yaw])


def test_steer_action_replaces_the_controller_and_drives_the_vehicle_model():
    env = PathTrackingEnv(CIRCLE, overrides={"noise.enabled": False, "simulation.steps": 25})
    _, info = env.reset(seed=0)
    pose = info["pose"]
    actions = np.linspace(-0.3, 0.4, 25)
    for a in actions:
        _, _, _, _, info = env.step(np.array([a]))
        pose = paper_update(pose, a, 1.0, 0.1, 1.0)
        np.testing.assert_allclose(info["pose"], pose, rtol=0, atol=1e-12)
        assert info["command"] == a and info["steer"] == a


def test_actuator_limits_apply_after_the_action():
    over = {"vehicle.max_steer_deg": 20.0, "vehicle.max_steer_rate_deg": 30.0}
    env = PathTrackingEnv(CIRCLE, action="residual", overrides=over)
    assert env.action_space.high[0] == pytest.approx(math.radians(20.0))
    _, info = env.reset(seed=0)
    previous = 0.0
    for _ in range(30):
        reference_steer = info["reference_steer"]
        _, _, _, _, info = env.step(np.array([0.3]))
        assert info["command"] == pytest.approx(reference_steer + 0.3, abs=1e-15)
        change = info["steer"] - previous
        assert abs(change) <= math.radians(30.0) * 0.1 + 1e-12
        assert abs(info["steer"]) <= math.radians(20.0) + 1e-12
        previous = info["steer"]
    assert previous == pytest.approx(math.radians(20.0))  # held at the angle limit


def test_steering_bound_applies_after_a_steer_or_residual_action_without_an_actuator():
    # vehicle.max_steer_deg alone (no rate limit, so no [actuator] of the experiment): the
    # angle bound still applies to what the action commands
    limit = math.radians(30.0)
    env = PathTrackingEnv(CIRCLE, overrides={"vehicle.max_steer_deg": 30.0})
    assert env.action_space.high[0] == pytest.approx(limit)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([limit]))
    assert info["steer"] == pytest.approx(limit, abs=1e-15)
    env = PathTrackingEnv(CIRCLE, action="residual", overrides={"vehicle.max_steer_deg": 30.0})
    _, info = env.reset(seed=0)
    for _ in range(5):
        reference_steer = info["reference_steer"]
        _, _, _, _, info = env.step(np.array([limit]))
        assert info["command"] == pytest.approx(reference_steer + limit, abs=1e-15)
        assert abs(info["steer"]) <= limit + 1e-15


@pytest.mark.parametrize("action", [100.0, -100.0, 0.6])
def test_an_action_outside_the_action_space_is_refused(action):
    env = PathTrackingEnv(CIRCLE, overrides={"vehicle.max_steer_deg": 30.0})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action = {action!r} rad: must be within the action "):
        env.step(np.array([action]))
    env.step(np.array([0.1]))  # the refused step did not advance the episode
    envs = PathTrackingVectorEnv(3, CIRCLE, **{"vehicle.max_steer_deg": 30.0})
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action\[2\] = {action!r} rad: must be within"):
        envs.step(np.array([[0.0], [0.1], [action]]))
    _, _, _, _, info = envs.step(np.zeros((3, 1)))
    np.testing.assert_array_equal(info["step"], [1, 1, 1])


def test_reset_options_other_than_the_known_ones_are_refused():
    env = PathTrackingEnv(CIRCLE)
    with pytest.raises(ValueError, match=r"options\['start'\]: unknown option of reset"):
        env.reset(seed=0, options={"start": 3.0})
    env.reset(seed=0, options={})
    envs = PathTrackingVectorEnv(2, CIRCLE)
    with pytest.raises(ValueError, match=r"options\['reset_masks'\]: unknown option of reset"):
        envs.reset(seed=0, options={"reset_masks": [True, False]})


def test_vector_env_sub_environments_are_the_runs_and_autoreset_next_step():
    n, steps = 5, 12
    over = {"simulation.steps": steps}
    envs = gymnasium.make_vec(
        "utpp/PathTracking-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        config=str(CIRCLE),
        **over,
    )
    assert isinstance(envs.unwrapped, PathTrackingVectorEnv)
    ref = reference(CIRCLE, over, seed=21, runs=2 * n)
    obs, info = envs.reset(seed=21)
    assert obs.shape == (n, 10) and obs in envs.observation_space
    np.testing.assert_array_equal(info["run"], np.arange(n))
    for k in range(1, steps + 1):
        obs, reward, terminated, truncated, info = envs.step(info["reference_steer"][:, None])
        assert np.abs(info["pose"] - ref.poses[:n, k]).max() <= TOL
    assert truncated.all() and not terminated.any()
    # next step: every sub-environment starts its next run (i + N), reward 0, action ignored
    obs, reward, terminated, truncated, info = envs.step(np.full((n, 1), 0.7))
    np.testing.assert_array_equal(info["run"], np.arange(n, 2 * n))
    np.testing.assert_array_equal(reward, 0.0)
    assert not (terminated | truncated).any()
    assert np.abs(info["pose"] - ref.poses[n:, 0]).max() == 0.0
    for k in range(1, steps + 1):
        obs, reward, terminated, truncated, info = envs.step(info["reference_steer"][:, None])
        assert np.abs(info["pose"] - ref.poses[n:, k]).max() <= TOL


def test_vector_env_large_batch_parallel_kernel_matches_the_serial_one():
    over = {"simulation.steps": 8}
    big = PathTrackingVectorEnv(80, CIRCLE, action="residual", **over)
    big.core._choose = lambda: big.core.kernels.parallel  # always the parallel kernel
    small = PathTrackingVectorEnv(1, CIRCLE, action="residual", **over)  # the serial one
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, size=(8, 80, 1))
    big.reset(seed=[100 + i for i in range(80)])
    trace = [big.step(actions[k])[:2] for k in range(8)]
    for i in (0, 37, 79):
        small.reset(seed=[100 + i])
        for k in range(8):
            obs, reward, *_ = small.step(actions[k, i : i + 1])
            np.testing.assert_array_equal(obs[0], trace[k][0][i])
            assert reward[0] == trace[k][1][i]


def test_vector_env_parallel_kernel_matches_the_serial_one_with_the_ukf():
    # the step runs without reference counting: the UKF's case, whose callees allocate,
    # compiles and gives the same bytes on all cores as on one
    over = {**UKF_RATE, "simulation.steps": 6}
    envs = [PathTrackingVectorEnv(70, CURVES, action="residual", **over) for _ in range(2)]
    envs[0].core._choose = lambda: envs[0].core.kernels.parallel
    envs[1].core._choose = lambda: envs[1].core.kernels.serial
    first = [env.reset(seed=3)[0] for env in envs]
    np.testing.assert_array_equal(first[0], first[1])
    actions = np.random.default_rng(1).uniform(-0.05, 0.05, size=(9, 70, 1))
    for k in range(9):  # through the end of the episodes and their autoreset
        big, small = (env.step(actions[k]) for env in envs)
        for a, b in zip(big[:4], small[:4], strict=True):
            np.testing.assert_array_equal(a, b)
        for key, value in big[4].items():
            np.testing.assert_array_equal(value, small[4][key])


def test_vector_env_per_environment_seeds_and_partial_reset():
    over = {"simulation.steps": 10}
    envs = PathTrackingVectorEnv(3, CIRCLE, **over)
    ref = reference(CIRCLE, over, seed=77)
    _, info = envs.reset(seed=[5, 77, 6])
    np.testing.assert_array_equal(info["seed"], [5, 77, 6])
    np.testing.assert_array_equal(info["run"], [0, 0, 0])
    for k in range(1, 4):
        info = envs.step(info["reference_steer"][:, None])[-1]
        assert np.abs(info["pose"][1] - ref.poses[0, k]).max() <= TOL
    _, info = envs.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(info["step"], [3, 0, 3])
    np.testing.assert_array_equal(info["run"], [0, 1, 0])


def test_check_env_passes():
    env = gymnasium.make("utpp/PathTracking-v0", config=str(CIRCLE), render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advice about unbounded Boxes only
        check_env(env.unwrapped, skip_render_check=False)


def test_render_rgb_array_draws_road_vehicle_and_targets():
    env = PathTrackingEnv(CIRCLE, render_mode="rgb_array", **{"ut.alpha": 1.0})
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample() * 0.0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 20
    # red look-ahead marker and magenta sigma-point targets are drawn
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    magenta = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] > 150)
    assert red.sum() > 10 and magenta.sum() > 5


def test_render_without_mode_returns_none():
    env = PathTrackingEnv(CIRCLE)
    env.reset(seed=0)
    assert env.render() is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"action": "torque"}, r"action = 'torque': must be one of 'steer', 'residual'"),
        ({"rate_weight": -1.0}, r"rate_weight = -1.0: must be a finite number >= 0"),
        ({"lane_half_width": 0.0}, r"lane_half_width = 0.0: must be a finite number > 0 m"),
        ({"curvature_ahead": (1.0, -2.0)}, r"curvature_ahead = \(1.0, -2.0\): must be"),
        ({"curvature_ahead": (1e300,)}, r"curvature_ahead = \(1e\+300,\): must be .* \[0, 1e7\]"),
        ({"rate_weight": 1e300}, r"rate_weight = 1e\+300: must be <= 1e\+100"),
        ({"lane_half_width": 1e300}, r"lane_half_width = 1e\+300: must be in \(0, 1e\+07\] m"),
        ({"speed": 3.0}, r"speed: unknown option of utpp/PathTracking-v0"),
        ({"render_mode": "human"}, r"render_mode = 'human': must be None or 'rgb_array'"),
        ({"vehicle.speed": -1.0}, r"\[vehicle\] speed = -1.0"),
        ({"config": 3}, r"config = 3: must be an experiment file path or an ExperimentConfig"),
    ],
)
def test_bad_options_name_the_field(kwargs, match):
    kwargs = {"config": CIRCLE, **kwargs}
    with pytest.raises(ConfigError, match=match):
        PathTrackingEnv(**kwargs)


def test_bad_actions_and_seeds_are_refused():
    env = PathTrackingEnv(CIRCLE)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.array([0.0]))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(ValueError, match=r"action must hold 1 steering value\(s\)"):
        env.step(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\*\*63\)"):
        env.reset(seed=-1)
    envs = PathTrackingVectorEnv(2, CIRCLE)
    with pytest.raises(ValueError, match="seed must be one integer or 2 integers"):
        envs.reset(seed=[1, 2, 3])


def test_registered_id_and_observation_names():
    assert utpp.envs.ENV_ID in gymnasium.registry
    names = observation_names((0.0, 2.5))
    assert names[:3] == ("lateral [m]", "heading_error [rad]", "speed [m/s]")
    assert names[-1] == "curvature_at_2.5m [1/m]"


def test_readme_gym_example_runs(monkeypatch, tmp_path):
    import re

    monkeypatch.chdir(tmp_path)  # an empty folder: the example file is the package's
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    block = next(b for b in blocks if "utpp/PathTracking-v0" in b)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert scope["obs"].shape == (10,) and isinstance(scope["reward"], float)
    assert scope["info"]["run"] == 0 and scope["info"]["step"] == 1
