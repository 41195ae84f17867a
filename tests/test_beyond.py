"""Beyond the paper, wired into configs, the simulator and compare: MC-PP, CI-PP and Stanley
from config, the adaptive look-ahead, actuator limits, the measurement noise model with a UKF
in the loop, full covariances in the config."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from oracle.numpy_simulate import perceived_pose
from utpp.cli import main
from utpp.controllers import PurePursuit, UnscentedPurePursuit, pursuit_angle
from utpp.controllers.baselines import MonteCarloPurePursuit
from utpp.roads import Circle, Line
from utpp.sim.config import ConfigError, apply_overrides, parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate
from utpp.study.compare import CONTROLLER_TYPES
from utpp.uncertainty.noise import MeasurementNoise
from utpp.uncertainty.ukf import UkfState, nees
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import Actuator, Vehicle


def cfg(road="straight", steps=60, runs=6, **overrides):
    return apply_overrides(paper_config(road, "utpp_with_noise", steps=steps, runs=runs), overrides)


def run(config):
    return simulate(**build_experiment(config).simulate_kwargs())


# --- config keys ------------------------------------------------------------------------------

BASE_TOML = """
[road]
type = "line"
[simulation]
steps = 5
runs = 2
"""


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ('[controller]\ntype = "nmpc"', "type"),
        ("[controller]\nsamples = 0", "samples"),
        ("[controller]\nconfidence = 1.0", "confidence"),
        ("[controller]\ngain = -1.0", "gain"),
        ("[controller]\nlateral_gain = -0.1", "lateral_gain"),
        ("[controller]\nmax_lookahead = 0.5\nmin_lookahead = 1.0", "max_lookahead"),
        ("[controller]\ntype = 'pp'\nsigma_gain = 1.0", "sigma_gain"),
        ("[vehicle]\nmax_steer_rate_deg = 0.0", "max_steer_rate_deg"),
        ("[vehicle]\nregulated_min_radius = -1.0", "regulated_min_radius"),
        ("[vehicle]\nregulated_min_radius = 2.0\nregulated_min_speed = 3.0", "regulated_min_speed"),
        ('[noise]\nmodel = "kalman"', "model"),
        ("[noise]\nroad_correlation_time = -1.0", "road_correlation_time"),
        ('[estimator]\ntype = "ekf"', "type"),
        ('[estimator]\ntype = "ukf"', "[estimator] type"),
        ("[estimator]\ntypo = 1", "typo"),
        ("[uncertainty.vehicle]\ncovariance = [[1, 2, 0], [0, 1, 0], [0, 0, 1]]", "covariance"),
        ("[uncertainty.vehicle]\ncovariance = [[1, 2, 0], [2, 1, 0], [0, 0, 1]]", "covariance"),
        ("[uncertainty.road]\ncovariance = [[1, 0], [0, 1]]", "covariance"),
        (
            "[uncertainty.road]\ncovariance = [[0, 0, 0], [0, 1, 0], [0, 0, 1]]\nsigma_y = 1",
            "sigma_y",
        ),
    ],
)
def test_bad_new_keys_exit_2_naming_the_key(tmp_path, capsys, extra, key):
    path = tmp_path / "exp.toml"
    path.write_text(BASE_TOML + extra + "\n")
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and "utpp: error:" in err
    assert not out.exists()


def test_new_keys_accepted_and_round_trip(tmp_path):
    text = (
        BASE_TOML
        + """
[controller]
type = "mc-pp"
samples = 50
lateral_gain = 0.5
max_lookahead = 5.0
[vehicle]
max_steer_deg = 35.0
max_steer_rate_deg = 60.0
regulated_min_radius = 2.0
regulated_min_speed = 0.5
[noise]
model = "measurement"
process_sigma_yaw_deg = 0.5
road_correlation_time = 1.0
[estimator]
type = "ukf"
[uncertainty.vehicle]
covariance = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.001], [0.0, 0.001, 0.01]]
"""
    )
    path = tmp_path / "exp.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 0
    again = (out / "config.toml").read_text()
    assert "covariance" in again and 'type = "ukf"' in again


def test_defaults_keep_the_old_schema_values():
    c = paper_config("straight", "utpp_with_noise")
    assert "max_steer_deg" not in c.vehicle and "max_steer_rate_deg" not in c.vehicle
    assert c.noise["model"] == "paper" and c.estimator["type"] == "none"
    e = build_experiment(c)
    assert e.actuator is None and e.estimator is None
    assert set(e.simulate_kwargs()) == {
        "road", "controller", "vehicle", "noise", "start", "dt", "steps", "runs", "seed"
    }  # fmt: skip


def test_full_covariance_equals_the_sigma_form():
    s = (0.05, 0.1, math.radians(10.0))
    a = cfg(steps=40)
    raw = a.to_dict()
    raw["uncertainty"]["vehicle"] = {"covariance": np.diag(np.square(s)).tolist()}
    a = apply_overrides(a, {"uncertainty.vehicle.sigma_x": s[0]})
    b = parse_config(raw)
    ra, rb = run(a), run(b)
    np.testing.assert_allclose(ra.poses, rb.poses, rtol=0, atol=1e-12)


def test_default_pursuit_law_is_kd_v():
    pp = PurePursuit(wheelbase=1.0, lookahead_gain=1.0, max_lookahead=1e9)
    poses = np.array([[0.0, 0.5, 0.1], [1.0, -0.3, 0.0]])
    assert pp.lookahead_distances(Line(0, 0, 0), poses, 1.3) == 1.3
    assert not pp.adaptive


# --- controllers from config ------------------------------------------------------------------


def test_compare_all_controller_types(tmp_path, capsys):
    assert set(CONTROLLER_TYPES) == {
        "pp",
        "utpp",
        "mc-pp",
        "ci-pp",
        "stanley",
        "rear-wheel",
        "lqr",
        "mpc",
        "python",
    }
    path = tmp_path / "exp.toml"
    path.write_text(BASE_TOML.replace("steps = 5", "steps = 20") + "[controller]\nsamples = 20\n")
    out = tmp_path / "cmp"
    specs = "pp,utpp,mc-pp,ci-pp,stanley,rear-wheel,lqr"
    assert main(["compare", str(path), "--controllers", specs, "--out", str(out)]) == 0
    assert "`stanley`" in capsys.readouterr().out


def test_mc_pp_runs_do_not_depend_on_the_batch():
    config = cfg(
        "circle", steps=30, runs=4, **{"controller.type": "mc-pp", "controller.samples": 30}
    )
    e = build_experiment(config)
    kw = e.simulate_kwargs()
    whole = simulate(**kw)
    for k in (0, 3):
        alone = simulate(**{**kw, "runs": 1, "first_run": k})
        np.testing.assert_array_equal(alone.poses[0], whole.poses[k])
    pair = simulate(**{**kw, "runs": 2, "first_run": 2})
    np.testing.assert_array_equal(pair.steer, whole.steer[2:])
    # Without pose noise, the runs still differ: each has its own controller sampling stream.
    quiet = run(apply_overrides(config, {"noise.enabled": False}))
    assert not np.array_equal(quiet.steer[0], quiet.steer[1])


def test_mc_pp_noise_is_common_with_pp():
    # The sampling stream (k, 1) is separate from the noise stream (k,): with a tiny
    # covariance in the controller, MC-PP reproduces PP's path to rounding.
    pp = cfg("circle", steps=30, **{"controller.type": "pp"})
    tiny = {"controller.type": "mc-pp", "controller.samples": 10}
    r_pp = run(pp)
    mc = build_experiment(apply_overrides(pp, tiny))
    ctrl = MonteCarloPurePursuit(mc.controller.pursuit, PoseCovariance.from_std(1e-9, 1e-9, 1e-9))
    r_mc = simulate(**{**mc.simulate_kwargs(), "controller": ctrl})
    np.testing.assert_allclose(r_mc.poses, r_pp.poses, atol=1e-6)


def test_stanley_from_config_converges_on_a_straight_road():
    config = cfg(steps=600, runs=1, **{"controller.type": "stanley", "noise.enabled": False})
    r = run(config)
    assert abs(r.lateral[0, 0]) == pytest.approx(0.5)
    assert np.all(np.abs(r.lateral[0, -50:]) < 1e-4)
    assert np.all(np.abs(r.heading_error[0, -50:]) < 1e-4)
    assert np.all(np.diff(np.abs(r.lateral[0, 100:])) < 0)  # monotone decay


def test_ci_pp_from_config_uses_the_confidence():
    e = build_experiment(cfg(**{"controller.type": "ci-pp", "controller.confidence": 0.5}))
    assert e.controller.confidence == 0.5


# --- adaptive look-ahead ----------------------------------------------------------------------


def test_adaptive_lookahead_law_per_pose():
    pp = PurePursuit(
        lookahead_gain=1.0,
        min_lookahead=1.2,
        lateral_gain=2.0,
        sigma_gain=3.0,
        curvature_gain=4.0,
        max_lookahead=2.0,
    )
    road = Circle(0.0, 5.0, 5.0)
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, -1.0, 0.0]])
    s = PoseCovariance.from_std(0.0, 0.01, 0.0).factor
    d = pp.lookahead_distances(road, poses, 0.1, factor=s)
    e = np.abs(road.lateral_offset(poses[:, :2]))
    want = np.clip(0.1 + 2.0 * e + 3.0 * 0.01 + 4.0 / 5.0, 1.2, 2.0)
    np.testing.assert_allclose(d, want, rtol=1e-12)
    assert d[0] == pytest.approx(1.2) and d[2] == 2.0


def test_utpp_shares_the_mean_pose_distance_among_sigma_points():
    road = Line(0.0, 0.0, 0.0)
    pursuit = PurePursuit(lateral_gain=1.0, sigma_gain=0.5)
    cov = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
    sp = SigmaPoints(1e-3, 0.0, 2.0)
    ut = UnscentedPurePursuit(pursuit, cov, sp)
    poses = np.array([[0.0, 0.5, 0.0], [2.0, -0.3, 0.2]])
    got = ut.steer(road, poses, 1.0).angle
    points = sp.points(poses, cov.factor)
    d_mean = 1.0 + np.abs(poses[:, 1]) + 0.5 * 0.1
    angles, _ = pursuit_angle(road, points, d_mean[:, None], 1.0)
    # alpha = 1e-3: the weights 1 / (2 alpha^2 L) ~ 1.7e5 amplify rounding of the sigma
    # points' angles (1e-16) to ~1e-11 rad, whichever way each angle is computed
    np.testing.assert_allclose(got, pursuit.limit(sp.mean(angles)), rtol=0.0, atol=1e-9)
    # A distance per sigma point would differ by ~1e-4 m and be amplified by the 1e6 weights.
    d_each = 1.0 + np.abs(points[..., 1]) + 0.5 * 0.1
    per_point = sp.mean(pursuit_angle(road, points, d_each, 1.0)[0])
    assert np.max(np.abs(per_point - got)) > 1e-3


def test_adaptive_lookahead_changes_the_loop():
    a = run(cfg("circle", steps=40))
    b = run(cfg("circle", steps=40, **{"controller.lateral_gain": 1.0}))
    assert not np.array_equal(a.steer, b.steer)


# --- actuator limits --------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["pp", "utpp", "mc-pp", "ci-pp", "stanley"])
def test_rate_and_steering_limits_are_never_exceeded(kind):
    rate, limit = 40.0, 20.0
    config = cfg(
        "circle",
        steps=80,
        runs=5,
        **{
            "controller.type": kind,
            "controller.samples": 20,
            "vehicle.max_steer_deg": limit,
            "vehicle.max_steer_rate_deg": rate,
        },
    )
    r = run(config)
    dt = r.dt
    steps = np.diff(np.concatenate((np.zeros((r.runs, 1)), r.steer), axis=1), axis=1)
    assert np.max(np.abs(steps)) <= math.radians(rate) * dt * (1 + 1e-12)
    assert np.max(np.abs(r.steer)) <= math.radians(limit) * (1 + 1e-12)
    assert np.max(np.abs(r.command)) <= math.radians(limit) * (1 + 1e-12)  # after averaging
    assert np.max(np.abs(np.diff(r.command, axis=1))) > math.radians(rate) * dt  # it binds


def test_regulated_speed_on_a_tight_circle():
    keys = {"vehicle.regulated_min_radius": 10.0, "vehicle.regulated_min_speed": 0.3}
    noisy = run(cfg("circle", steps=100, runs=4, **keys))
    assert np.all(noisy.speed >= 0.3) and np.all(noisy.speed <= 1.0)
    assert np.any(noisy.speed == 0.3)  # the floor binds under the paper's noise
    config = cfg("circle", steps=200, runs=2, **keys, **{"noise.enabled": False})
    r = run(config)
    assert r.speed is not None and r.speed.shape == r.steer.shape
    assert np.all(r.speed >= 0.3) and np.all(r.speed <= 1.0)
    # R_cmd ~ 5 m on the circle: v ~ 1 m/s * 5 / 10.
    assert 0.35 < np.median(r.speed[:, 50:]) < 0.65
    want = np.maximum(0.3, np.minimum(1.0, 1.0 / (10.0 * np.abs(np.tan(r.steer)))))
    np.testing.assert_allclose(r.speed, want, rtol=1e-12)
    # The vehicle really moves at that speed (arc length per step).
    moved = np.hypot(*np.diff(r.poses[0, :, :2], axis=0).T)
    assert np.mean(moved[50:]) < 0.07


def test_actuator_first_step_relative_to_zero():
    act = Actuator(max_steer_rate=1.0)
    assert act.steering(0.5, 0.0, 0.1) == pytest.approx(0.1)
    assert Actuator().speed(0.3, 2.0, 1.0) == pytest.approx(2.0)


def test_vehicle_step_speed_array_backward_compatible():
    v = Vehicle(1.0, 1.0, "exact")
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]])
    steer = np.array([0.1, -0.2])
    np.testing.assert_array_equal(v.step(poses, steer, 0.1), v.step(poses, steer, 0.1, 1.0))
    half = v.step(poses, steer, 0.1, np.array([1.0, 0.5]))
    np.testing.assert_array_equal(half[0], v.step(poses, steer, 0.1)[0])
    np.testing.assert_allclose(half[1], Vehicle(1.0, 0.5, "exact").step(poses, steer, 0.1)[1])


# --- measurement model and UKF ------------------------------------------------------------------


def test_controller_sees_a_measurement_with_covariance_sigma_v():
    sv = (0.05, 0.1, math.radians(5.0))
    config = cfg(
        steps=200,
        runs=50,
        **{
            "controller.type": "pp",
            "noise.model": "measurement",
            "uncertainty.vehicle.sigma_x": sv[0],
            "uncertainty.vehicle.sigma_y": sv[1],
            "uncertainty.vehicle.sigma_yaw_deg": 5.0,
        },
    )
    r = run(config)
    err = (r.observed - r.poses).reshape(-1, 3)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=3e-3)
    np.testing.assert_allclose(err.std(axis=0), sv, rtol=0.03)
    assert abs(np.corrcoef(err.T)[0, 1]) < 0.03
    # Consecutive measurement errors are independent.
    e = r.observed[..., 1] - r.poses[..., 1]
    assert abs(np.corrcoef(e[:, 1:].ravel(), e[:, :-1].ravel())[0, 1]) < 0.03


def test_road_error_is_held_for_the_correlation_time():
    config = cfg(
        steps=100,
        runs=200,
        **{
            "controller.type": "pp",
            "noise.model": "measurement",
            "noise.road_correlation_time": 0.45,  # ceil(0.45 / 0.1) = 5 steps
            "uncertainty.vehicle.sigma_y": 0.0,
            "uncertainty.vehicle.sigma_yaw_deg": 0.0,
            "uncertainty.road.sigma_y": 0.2,
            "uncertainty.road.sigma_yaw_deg": 3.0,
        },
    )
    r = run(config)
    # On a line, the perceived pose is at lateral e - b cos(phi)... and yaw psi - phi.
    phi = r.poses[..., 2] - r.observed[..., 2]
    blocks = phi[:, :100].reshape(200, 20, 5)
    np.testing.assert_allclose(blocks, np.broadcast_to(blocks[..., :1], blocks.shape), atol=1e-12)
    assert not np.allclose(blocks[:, 1:, 0], blocks[:, :-1, 0])
    assert np.std(blocks[..., 0]) == pytest.approx(math.radians(3.0), rel=0.06)
    b = r.poses[..., 1] - r.observed[..., 1]  # lateral shift, first order (phi is small)
    assert np.std(b[:, ::5]) == pytest.approx(0.2, rel=0.06)


def test_perceived_pose_is_exact_on_a_line():
    road = Line(1.0, -2.0, 0.4)
    rng = np.random.default_rng(5)
    z = rng.normal(size=(20, 3)) + np.array([1.0, -2.0, 0.4])
    err = rng.normal(scale=(0.5, 0.3, 0.2), size=(20, 3))
    seen = perceived_pose(road, z, err)
    for zi, ei, si in zip(z, err, seen, strict=True):
        p = road.nearest_point(zi[:2])
        t = np.array([math.cos(0.4), math.sin(0.4)])
        n = np.array([-t[1], t[0]])
        q = p + ei[0] * t + ei[1] * n
        detected = Line(q[0], q[1], 0.4 + ei[2])
        assert road.lateral_offset(si[:2]) == pytest.approx(detected.lateral_offset(zi[:2]))
        along = np.dot(si[:2] - p, t)
        along_detected = np.dot(zi[:2] - q, [math.cos(0.4 + ei[2]), math.sin(0.4 + ei[2])])
        assert along == pytest.approx(along_detected)
        assert si[2] - 0.4 == pytest.approx(zi[2] - (0.4 + ei[2]))


def test_in_loop_ukf_nees_is_consistent():
    # Looser than the standalone filter test: the steering that drives the prediction is
    # computed from the filter's own estimate (closed loop), and the errors of one run are
    # correlated in time, so the per-step averages over runs are not independent; a band on
    # the overall mean NEES and on the share of per-step averages inside their 95% chi-square
    # interval is what we can check with few runs. No road error (it is correlated in time,
    # which the filter does not model) and the exact vehicle model (the filter's).
    runs = 60
    config = cfg(
        "circle",
        steps=150,
        runs=runs,
        **{
            "vehicle.model": "exact",
            "noise.model": "measurement",
            "estimator.type": "ukf",
            "uncertainty.vehicle.sigma_x": 0.1,
            "uncertainty.vehicle.sigma_y": 0.1,
            "uncertainty.vehicle.sigma_yaw_deg": 5.0,
        },
    )
    r = run(config)
    assert r.estimate_cov is not None
    values = np.stack(
        [
            nees(UkfState(r.observed[:, k], r.estimate_cov[:, k]), r.poses[:, k])
            for k in range(r.steps + 1)
        ],
        axis=1,
    )
    assert 2.6 < values[:, 10:].mean() < 3.4
    avg = values[:, 10:].mean(axis=0)
    low, high = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    assert np.mean((avg > low) & (avg < high)) > 0.85
    # The filter helps: its lateral error is below the raw measurement's sigma_y.
    est = r.observed[..., 1] - r.poses[..., 1]
    raw = run(apply_overrides(config, {"estimator.type": "none"}))
    assert np.std(est[:, 10:]) < 0.8 * np.std(raw.observed[..., 1] - raw.poses[..., 1])


def test_measurement_model_needs_measurement_for_ukf():
    with pytest.raises(ConfigError, match=r"\[estimator\] type"):
        build_experiment(cfg(**{"estimator.type": "ukf"}))
    with pytest.raises(ValueError, match="estimator"):
        e = build_experiment(cfg())
        simulate(**e.simulate_kwargs(), estimator=object())  # type: ignore[arg-type]


def test_measurement_noise_hold_steps():
    zero = PoseCovariance.zero()
    assert MeasurementNoise(zero, zero, zero, 2.0).hold_steps(0.1) == 20
    assert MeasurementNoise(zero, zero, zero, 0.0).hold_steps(0.1) == 1
    assert MeasurementNoise(zero, zero, zero, 0.25).hold_steps(0.1) == 3


def test_baselines_cli_rejects_bad_arguments(tmp_path, capsys):
    assert main(["baselines", "--out", str(tmp_path / "d"), "--runs", "1"]) == 2
    assert "--runs" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
