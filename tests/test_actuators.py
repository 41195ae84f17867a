"""The steering and speed actuators' dead times and first-order lags (utpp.kernels.vehicle
first_order_lag, lagged_steering, lagged_speed, delayed) against their closed forms: a step
of the command gives ``1 - exp(-(t - T_d) / tau)`` at the end of each period after the dead
time ``T_d``, in simulate, Tracker and the Gymnasium environment, for the kinematic and the
CommonRoad models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utpp.errors import ConfigError, ParameterError
from utpp.kernels import vehicle as kv
from utpp.sim.config import parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.sim.tracker import Tracker
from utpp.vehicles.kinematic import Actuator

DT = 0.1


def step_response(k, delay, tau):
    """The lag's unit step response at the end of period ``k`` (``t = (k + 1) dt``) after a
    dead time ``delay`` [s]."""
    t = (np.asarray(k) + 1) * DT - delay
    return np.where(t > 1e-12, 1.0 - np.exp(-np.maximum(t, 0.0) / tau), 0.0)


def test_lag_kernel_is_the_closed_form_step_response():
    y, out = 0.0, []
    for _ in range(50):
        y = kv.first_order_lag(1.0, y, DT, 0.35)
        out.append(y)
    np.testing.assert_allclose(out, step_response(np.arange(50), 0.0, 0.35), rtol=0, atol=1e-14)
    assert kv.first_order_lag(0.3, 0.1, DT, 0.0) == 0.3


def test_speed_change_is_limited_by_acceleration_and_braking():
    assert kv.lagged_speed(30.0, 10.0, DT, 0.0, 2.0, 8.0) == pytest.approx(10.2, abs=1e-15)
    assert kv.lagged_speed(0.0, 10.0, DT, 0.0, 2.0, 8.0) == pytest.approx(9.2, abs=1e-15)
    assert kv.lagged_speed(10.05, 10.0, DT, 0.0, 2.0, 8.0) == 10.05


def saturated(model="exact", **vehicle):
    """A line road and a start 3 m off it, turned 60 deg away: the controller's command is
    its 20 deg limit (a step from the straight wheels at t = 0) for the first seconds."""
    vehicle = {"max_steer_deg": 20.0, **vehicle}
    if model == "exact":
        vehicle = {"wheelbase": 2.5, **vehicle}
    return parse_config(
        {
            "road": {"type": "line", "slope": 0.0, "intercept": 0.0},
            "vehicle": {"model": model, "speed": 5.0, **vehicle},
            "controller": {"type": "pp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "noise": {"enabled": False},
            "simulation": {"dt": DT, "steps": 30, "start_x": 0.0, "start_y": 3.0,
                           "start_yaw_deg": 60.0},
        }
    )  # fmt: skip


@pytest.mark.parametrize("model", ["exact", "st"])
def test_steering_step_after_the_dead_time(model):
    config = saturated(model, steer_delay=0.3, steer_time_constant=0.25)
    e = build_experiment(config)
    result = simulate(**e.simulate_kwargs())
    limit = math.radians(config.vehicle["max_steer_deg"])
    k = np.arange(15)
    assert np.all(np.abs(result.command[0, k]) == limit)  # the command is the step
    sign = np.sign(result.command[0, 0])
    np.testing.assert_allclose(
        result.steer[0, k], sign * limit * step_response(k, 0.3, 0.25), rtol=0, atol=1e-12
    )


def test_speed_step_after_the_dead_time_and_the_braking_limit():
    """The regulated speed (at the saturated steering) is the speed command's step from 5
    m/s down to v_r: it arrives 0.2 s late, lags with tau = 0.5 s, then a braking limit
    turns the lag into a ramp."""
    keys = {"regulated_min_radius": 20.0, "speed_delay": 0.2, "speed_time_constant": 0.5}
    e = build_experiment(saturated(**keys))
    result = simulate(**e.simulate_kwargs())
    k = np.arange(15)
    v_r = kv.regulated_speed(result.steer[0, 0], 5.0, 2.5, 20.0, 0.5)
    assert v_r < 4.0
    want = 5.0 + (v_r - 5.0) * step_response(k, 0.2, 0.5)
    np.testing.assert_allclose(result.speed[0, k], want, rtol=0, atol=1e-12)
    e = build_experiment(saturated(**keys, max_braking=1.0))
    braked = simulate(**e.simulate_kwargs()).speed[0, k]
    np.testing.assert_allclose(braked[2:8], 5.0 - 0.1 * (k[2:8] - 1), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(braked[:2], 5.0)


def test_st_follows_the_lagged_speed():
    """st's speed state reaches each period's actuator speed by the period's end: the rear
    axle's distance travelled is about the speed's integral (no slip on a straight)."""
    config = parse_config(
        {
            "road": {"type": "line", "slope": 0.0, "intercept": 0.0},
            "vehicle": {"model": "st", "speed": 5.0, "speed_time_constant": 0.4,
                        "max_acceleration": 1.5},
            "controller": {"type": "pp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "noise": {"enabled": False},
            "simulation": {"dt": DT, "steps": 40, "start_x": 0.0, "start_y": 0.0,
                           "start_yaw_deg": 0.0},
        }
    )  # fmt: skip
    e = build_experiment(config)
    result = simulate(**e.simulate_kwargs())
    np.testing.assert_allclose(result.speed[0], 5.0, rtol=0, atol=0)  # target = start speed
    np.testing.assert_allclose(result.poses[0, -1, 0], 40 * DT * 5.0, rtol=1e-9)


def test_tracker_applies_the_steering_dead_time_and_lag():
    config = saturated(steer_delay=0.2, steer_time_constant=0.3)
    e = build_experiment(config)
    tracker = Tracker(e.road, e.controller, speed=5.0, dt=DT, actuator=e.actuator)
    limit = math.radians(20.0)
    out = [tracker.steer((0.0, 3.0, math.pi / 3)) for _ in range(12)]
    assert abs(tracker.last_command) == limit
    sign = np.sign(tracker.last_command)
    np.testing.assert_allclose(out, sign * limit * step_response(np.arange(12), 0.2, 0.3),
                               rtol=0, atol=1e-12)  # fmt: skip
    tracker.reset()
    assert tracker.steer((0.0, 3.0, math.pi / 3)) == 0.0  # the dead time starts again


def test_gym_environment_reproduces_simulate_with_actuators():
    gymnasium = pytest.importorskip("gymnasium")
    from utpp.envs import PathTrackingEnv

    # both dead times: the environment keeps both rings between its calls
    config = saturated(
        steer_delay=0.2, steer_time_constant=0.3, speed_time_constant=0.5, speed_delay=0.3,
        regulated_min_radius=20.0,
    )  # fmt: skip
    ref = simulate(**build_experiment(config).simulate_kwargs())
    env = PathTrackingEnv(config, action="residual", lane_half_width=100.0)
    _, info = env.reset(seed=0)
    poses = [info["pose"]]
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([0.0]))
        poses.append(info["pose"])
        done = terminated or truncated
    assert isinstance(env, gymnasium.Env)
    np.testing.assert_allclose(np.array(poses), ref.poses[0], rtol=0, atol=1e-9)


def test_actuator_keys_are_checked():
    with pytest.raises(ConfigError, match=r"\[vehicle\] steer_delay = 0.25: must be a whole"):
        build_experiment(saturated(steer_delay=0.25))
    with pytest.raises(ConfigError, match=r"\[vehicle\] max_braking = -1"):
        saturated(max_braking=-1.0)
    with pytest.raises(ParameterError, match="steer_time_constant"):
        Actuator(steer_time_constant=-0.1)
    with pytest.raises(ParameterError, match="speed_delay"):
        Actuator(speed_delay=20.0).delay_periods(0.1)
