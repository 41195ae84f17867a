"""CommonRoad's ks, st and std models (utpp.kernels.dynamics) against the vehiclemodels
package (commonroad-vehicle-models) integrated by scipy's solve_ivp, the closed loop's
rear-axle pose and velocity states, the steady-cornering closed forms and the experiment keys.

solve_ivp: RK45 at rtol 1e-10, atol 1e-12 on the package's own right-hand sides, one call
per period with the period's inputs held (as the kernels hold them). Bars: position within
1e-6 m over 10 s for ks and st, 1e-4 m for std.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from utpp.errors import ConfigError, ParameterError
from utpp.kernels import dynamics as kd
from utpp.kernels import loop as kl
from utpp.kernels.codes import VehicleModel
from utpp.kernels.rng import fill_row
from utpp.sim.config import dump_config, json_schema, parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.vehicles.dynamics import integrate, rear_axle
from utpp.vehicles.kinematic import Vehicle
from utpp.vehicles.parameters import DATA_FILE, PARAMETER_SETS, VehicleParameters

vm = pytest.importorskip("vehiclemodels")
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1  # noqa: E402
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2  # noqa: E402
from vehiclemodels.parameters_vehicle3 import parameters_vehicle3  # noqa: E402
from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks  # noqa: E402
from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st  # noqa: E402
from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std  # noqa: E402

PACKAGE = {"ford_escort": parameters_vehicle1, "bmw_320i": parameters_vehicle2}
PACKAGE["vw_vanagon"] = parameters_vehicle3
FUNCTIONS = {"ks": vehicle_dynamics_ks, "st": vehicle_dynamics_st, "std": vehicle_dynamics_std}
BAR = {"ks": 1e-6, "st": 1e-6, "std": 1e-4}


def reference(model, q0, inputs, p, dt):
    """The package's model integrated by solve_ivp over the periods of ``inputs``."""
    f = FUNCTIONS[model]
    q = np.array(q0, dtype=float)
    out = [q.copy()]
    for rate, acc in inputs:
        sol = solve_ivp(
            lambda t, x, u=(rate, acc): f(list(x), list(u), p), (0.0, dt), q,
            rtol=1e-10, atol=1e-12,
        )  # fmt: skip
        q = sol.y[:, -1]
        out.append(q.copy())
    return np.array(out)


def start_state(model, v, p):
    q = [0.0, 0.0, 0.0, v, 0.3]
    if model in ("st", "std"):
        q += [0.0, 0.0]
    if model == "std":
        q += [v / p.R_w, v / p.R_w]
    return q


@pytest.mark.parametrize(
    ("model", "name", "seed", "speed"),
    [("ks", "bmw_320i", 0, 12.0), ("st", "bmw_320i", 1, 12.0), ("st", "ford_escort", 2, 12.0),
     ("st", "bmw_320i", 6, 1.0), ("std", "bmw_320i", 3, 12.0), ("std", "vw_vanagon", 4, 12.0),
     ("std", "ford_escort", 7, 25.0)],
)  # fmt: skip
def test_models_follow_the_package_through_solve_ivp(model, name, seed, speed):
    """Random steering velocities (uniform in +-0.5 rad/s, so the package's 0.4 rad/s limit
    clips some) and accelerations (+-2 m/s^2, scaled down below 5 m/s so that the speed
    stays positive); std at 25 m/s drifts (slip angles to 0.17 rad)."""
    rng = np.random.default_rng(seed)
    dt, periods = 0.1, 100  # 10 s
    scale = min(1.0, speed / 12.0)
    inputs = np.column_stack(
        [rng.uniform(-0.5, 0.5, periods), scale * rng.uniform(-2.0, 2.0, periods)]
    )
    p = PACKAGE[name]()
    q0 = start_state(model, speed, p)
    ref = reference(model, q0, inputs, p, dt)
    ours = VehicleParameters(name)
    q = np.array(q0)
    worst = 0.0
    for k, (rate, acc) in enumerate(inputs):
        q = integrate(model, q, rate, acc, ours, dt)
        worst = max(worst, float(np.hypot(*(q[:2] - ref[k + 1, :2]))))
        np.testing.assert_allclose(q[2:], ref[k + 1, 2:], rtol=0, atol=100 * BAR[model])
    assert worst <= BAR[model], (model, worst)
    assert ref[:, 3].min() > 0.5 * speed  # the random speeds stayed in the tested range


def test_parameters_are_the_package_values():
    data = tomllib.loads(DATA_FILE.read_text())
    for name, make in PACKAGE.items():
        p = make()
        values = VehicleParameters(name).values
        for key in ("a", "b", "m", "I_z", "h_s", "R_w", "I_y_w", "T_sb", "T_se"):
            assert values[key] == float(getattr(p, key)), (name, key)
        for key in ("min", "max", "v_min", "v_max"):
            assert values[f"steering_{key}"] == float(getattr(p.steering, key))
        for key in ("a_max", "v_switch", "v_min", "v_max"):
            assert values[key] == float(getattr(p.longitudinal, key))
        for key, value in data["tire"].items():
            assert values[key] == float(getattr(p.tire, key)) == value
        assert values["mu"] == float(p.tire.p_dy1)
    assert set(PACKAGE) == set(PARAMETER_SETS)


def test_rear_axle_conversion_is_b_behind_the_centre_of_gravity():
    p = VehicleParameters("bmw_320i")
    b = p.values["b"]
    rng = np.random.default_rng(5)
    for _ in range(20):
        x, y, yaw = rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-7, 7)
        cx, cy = kd.rear_to_cg(x, y, yaw, b)
        assert math.isclose(math.hypot(cx - x, cy - y), b, rel_tol=1e-12)
        assert math.isclose(math.atan2(cy - y, cx - x), math.atan2(math.sin(yaw), math.cos(yaw)))
        rx, ry = kd.cg_to_rear(cx, cy, yaw, b)
        assert abs(rx - x) < 1e-12 and abs(ry - y) < 1e-12
        state = np.array([cx, cy, 0.0, 10.0, yaw, 0.0, 0.0])
        np.testing.assert_allclose(rear_axle("st", state, p), [x, y, yaw], atol=1e-12)
        np.testing.assert_allclose(rear_axle("ks", state[:5], p), [cx, cy, yaw], atol=0)


def circle_config(model, speed, start_y, radius, steps, **vehicle):
    return parse_config(
        {
            "road": {"type": "circle", "center_x": 0.0, "center_y": radius, "radius": radius},
            "vehicle": {"model": model, "speed": speed, **vehicle},
            "controller": {"type": "pp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "noise": {"enabled": False},
            "simulation": {"dt": 0.1, "steps": steps, "start_x": 0.0, "start_y": start_y,
                           "start_yaw_deg": 0.0},
        }
    )  # fmt: skip


def run(config):
    e = build_experiment(config)
    return simulate(**e.simulate_kwargs()), e


def test_closed_loop_st_replays_with_the_package_at_the_rear_axle():
    """The loop's rear-axle rows from the package's st model driven by the rows' steering
    and speed (the steering velocity ``(delta_k - delta) / dt`` of the kernels)."""
    result, _ = run(circle_config("st", 10.0, 0.3, 30.0, 100, parameters="ford_escort"))
    p = parameters_vehicle1()
    poses, steer, dt = result.poses[0], result.steer[0], result.dt
    x, y, yaw = poses[0]
    q = np.array([x + p.b * math.cos(yaw), y + p.b * math.sin(yaw), 0.0, 10.0, yaw, 0.0, 0.0])
    for k in range(100):
        u = [(steer[k] - q[2]) / dt, (10.0 - q[3]) / dt]
        q = reference("st", q, [u], p, dt)[-1]
        rear = [q[0] - p.b * math.cos(q[4]), q[1] - p.b * math.sin(q[4])]
        assert math.hypot(*(poses[k + 1, :2] - rear)) < 1e-6, k
        assert abs(poses[k + 1, 2] - q[4]) < 1e-8


def test_steady_cornering_st_bmw_at_20_m_s():
    """On R = 50 m at 20 m/s (t >= 20 s): the rear axle's direction of travel minus its yaw
    is -v^2 / (mu C_S g R) within 5 %, the steering L / R within 3 %."""
    result, e = run(circle_config("st", 20.0, 0.0, 50.0, 400, parameters="bmw_320i"))
    p = e.vehicle.parameters.values
    poses = result.poses[0]
    k = np.arange(200, 400)
    travel = np.arctan2(poses[k + 1, 1] - poses[k, 1], poses[k + 1, 0] - poses[k, 0])
    slip = np.angle(np.exp(1j * (travel - (poses[k, 2] + poses[k + 1, 2]) / 2)))  # mid-period
    closed = -(20.0**2) / (p["mu"] * (-p["p_ky1"] / p["p_dy1"]) * 9.81 * 50.0)
    assert abs(slip.mean() / closed - 1) < 0.05, (slip.mean(), closed)
    assert np.ptp(slip) < 0.05 * abs(closed)  # steady
    neutral = e.vehicle.wheelbase / 50.0
    assert abs(result.steer[0, k].mean() / neutral - 1) < 0.03, (result.steer[0, k].mean(), neutral)


def test_st_at_walking_pace_is_the_kinematic_bicycle():
    """At 1 m/s from 0.5 m inside R = 20 m: st's lateral offset within 2 cm of the exact
    kinematic bicycle's with the same wheelbase and steering limit."""
    st, e = run(circle_config("st", 1.0, 0.5, 20.0, 600, parameters="bmw_320i"))
    limit = math.degrees(e.vehicle.parameters.values["steering_max"])
    exact, _ = run(circle_config("exact", 1.0, 0.5, 20.0, 600, wheelbase=e.vehicle.wheelbase,
                                 max_steer_deg=limit))  # fmt: skip
    assert np.max(np.abs(st.lateral[0] - exact.lateral[0])) < 0.02
    assert abs(st.lateral[0, 0] - 0.5) < 1e-9  # it did start inside the circle (left)


def test_redraw_moves_the_pose_and_keeps_the_velocity_states():
    """With the paper's eq. 46 redraw, row k + 1 is the model's step from row k plus the
    drawn pose noise, the model's velocity states carried on undisturbed from the start."""
    raw = circle_config("st", 15.0, 0.0, 50.0, 60).to_dict()
    raw["noise"] = {"enabled": True, "lateral_limit": 10.0}
    raw["uncertainty"]["vehicle"] = {"sigma_x": 0.02, "sigma_y": 0.05, "sigma_yaw_deg": 1.0}
    e = build_experiment(parse_config(raw))
    result = simulate(**e.simulate_kwargs())
    poses, steer, dt = result.poses[0], result.steer[0], result.dt
    p = e.vehicle.parameters.vector()
    factor = e.noise.covariance.factor
    state = np.zeros(kd.DYNAMIC_STATES)
    state[1] = 15.0
    state[4] = state[5] = 15.0 / e.vehicle.parameters.values["R_w"]
    z, scratch = np.empty(3), np.empty((kd.SCRATCH_ROWS, 3))
    for k in range(60):
        new = kd.dynamic_step(
            int(VehicleModel.ST), *poses[k], state, steer[k], 15.0, p, dt, scratch
        )
        fill_row(result.seed, 0, k, kl.NOISE, z)
        np.testing.assert_allclose(poses[k + 1], np.asarray(new) + factor @ z, atol=1e-9)
    assert state[3] != 0.0 and state[2] != 0.0  # slip and yaw rate built up


def test_vehicle_keys():
    config = circle_config("std", 10.0, 0.0, 50.0, 10, parameters="vw_vanagon")
    v = config.vehicle
    values = VehicleParameters("vw_vanagon").values
    assert v["wheelbase"] == values["a"] + values["b"]
    assert v["max_steer_deg"] == math.degrees(values["steering_max"])
    assert parse_config(tomllib.loads(dump_config(config))).vehicle == v  # round trip
    wet = circle_config("st", 10.0, 0.0, 50.0, 10, overrides={"mu": 0.5, "m": 1500})
    assert wet.vehicle["parameters"] == "bmw_320i"
    e = build_experiment(wet)
    assert e.vehicle.parameters.values["mu"] == 0.5
    assert e.vehicle.parameters.values["m"] == 1500.0
    assert "[vehicle.overrides]" in dump_config(wet)
    with pytest.raises(ConfigError, match=r"\[vehicle.overrides\] mass = 1: unknown parameter"):
        circle_config("st", 10.0, 0.0, 50.0, 10, overrides={"mass": 1})
    with pytest.raises(ConfigError, match=r"\[vehicle.overrides\] mu = -0.2: must be > 0"):
        circle_config("st", 10.0, 0.0, 50.0, 10, overrides={"mu": -0.2})
    with pytest.raises(ConfigError, match=r"\[vehicle\] parameters = 'golf'"):
        circle_config("st", 10.0, 0.0, 50.0, 10, parameters="golf")
    assert "overrides" in json_schema()["properties"]["vehicle"]["properties"]
    with pytest.raises(ParameterError, match="a \\+ b"):
        Vehicle(2.0, 10.0, "st")
    with pytest.raises(ParameterError, match="keeps velocity states"):
        Vehicle(VehicleParameters().wheelbase, 10.0, "ks").step(np.zeros(3), 0.0, 0.1)


def test_friction_scales_the_st_cornering_stiffness():
    """st's lateral forces are mu C_S F_z alpha: halving mu doubles the rear slip angle of
    steady cornering (the closed form -v^2 / (mu C_S g R))."""
    slips = []
    for mu in (1.0489, 0.5 * 1.0489):
        config = circle_config("st", 12.0, 0.0, 50.0, 300, overrides={"mu": mu})
        result, _ = run(config)
        poses = result.poses[0]
        k = np.arange(200, 300)
        travel = np.arctan2(poses[k + 1, 1] - poses[k, 1], poses[k + 1, 0] - poses[k, 0])
        slips.append(np.angle(np.exp(1j * (travel - (poses[k, 2] + poses[k + 1, 2]) / 2))).mean())
    assert abs(slips[1] / slips[0] - 2.0) < 0.05
