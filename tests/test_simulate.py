import math

import numpy as np
import pytest

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.kernels.rng import normals
from utpp.roads import Circle, Line
from utpp.sim.simulate import simulate
from utpp.uncertainty.noise import PaperNoise
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles.kinematic import Vehicle

COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
START = np.array([0.0, 0.5, 0.0])


def run(controller, road, runs, seed=3, first_run=0, steps=60):
    return simulate(
        road,
        controller,
        Vehicle(),
        start=START,
        dt=0.1,
        steps=steps,
        runs=runs,
        seed=seed,
        noise=PaperNoise(COV),
        first_run=first_run,
    )


def test_run_k_does_not_depend_on_batch_size():
    ut = UnscentedPurePursuit(PurePursuit(), COV)
    road = Circle(0.0, 5.0, 5.0)
    big = run(ut, road, runs=9)
    small = run(ut, road, runs=2)
    part = run(ut, road, runs=3, first_run=5)
    np.testing.assert_array_equal(big.poses[:2], small.poses)
    np.testing.assert_array_equal(big.poses[5:8], part.poses)
    assert not np.array_equal(big.poses[0], big.poses[1])


def test_noise_is_the_counter_based_stream_of_the_run():
    # PP on a line, no lateral bound in effect: pose_{k+1} = step(pose_k) + S z_k with z the
    # Philox normals of (seed, run, step k, stream 0)
    cov = PoseCovariance.from_std(0.05, 0.1, 0.02)
    road, vehicle = Line(0.0, 0.0, 0.0), Vehicle()
    res = simulate(
        road, PurePursuit(), vehicle, start=START, dt=0.1, steps=20, runs=3, seed=11,
        first_run=4, noise=PaperNoise(cov, lateral_limit=100.0),
    )  # fmt: skip
    z = normals(11, 3, 20, 3, 0, first_run=4)
    moved = vehicle.step(res.poses[:, :-1], res.steer[:, :-1], 0.1)
    np.testing.assert_allclose(res.poses[:, 1:] - moved, z @ cov.factor.T, atol=1e-13)


def test_rows_hold_pose_and_its_steering():
    pp = PurePursuit()
    road = Line.from_slope_intercept(0.0, 0.0)
    res = simulate(road, pp, Vehicle(), start=START, dt=0.1, steps=5)
    assert res.poses.shape == (1, 6, 3) and res.steer.shape == (1, 6)
    np.testing.assert_array_equal(res.poses[0, 0], START)
    assert res.steer[0, 0] == pytest.approx(-math.pi / 4)
    for k in range(6):
        assert res.steer[0, k] == pp.steer(road, res.poses[0, k], 1.0).angle
    np.testing.assert_allclose(res.lateral, res.poses[..., 1])


def test_noise_free_pure_pursuit_converges():
    res = simulate(
        Line.from_slope_intercept(0.0, 0.0),
        PurePursuit(),
        Vehicle(),
        start=START,
        dt=0.1,
        steps=300,
    )
    assert abs(res.lateral[0, -1]) < 1e-3 and np.abs(res.lateral[0, 100:]).max() < 0.01
    # on the circle PP settles near the steady-state steering atan(L/R) with a small offset
    res_c = simulate(
        Circle(0.0, 5.0, 5.0), PurePursuit(), Vehicle(), start=START, dt=0.1, steps=300
    )
    assert res_c.steer[0, -1] == pytest.approx(math.atan(1 / 5), abs=0.01)
    assert abs(res_c.lateral[0, -1]) < 0.12


def test_argument_validation():
    with pytest.raises(ValueError, match="dt"):
        simulate(Line(0, 0, 0), PurePursuit(), Vehicle(), start=START, dt=0.0, steps=3)
    with pytest.raises(ValueError, match="runs"):
        simulate(Line(0, 0, 0), PurePursuit(), Vehicle(), start=START, dt=0.1, steps=3, runs=0)
    with pytest.raises(ValueError, match="start"):
        simulate(Line(0, 0, 0), PurePursuit(), Vehicle(), start=[0, 0], dt=0.1, steps=3)


def test_keep_runs_keeps_the_first_runs_and_the_metrics_of_all():
    ut = UnscentedPurePursuit(PurePursuit(), COV)
    road = Circle(0.0, 5.0, 5.0)
    full = run(ut, road, runs=7)
    part = simulate(
        road, ut, Vehicle(), start=START, dt=0.1, steps=60, runs=7, seed=3,
        noise=PaperNoise(COV), keep_runs=3,
    )  # fmt: skip
    assert (part.runs, part.kept_runs, part.steps) == (7, 3, full.steps)
    assert (full.runs, full.kept_runs) == (7, 7)
    for name in ("poses", "steer", "lateral", "heading_error", "fallback", "station"):
        np.testing.assert_array_equal(getattr(part, name), getattr(full, name)[:3])
    np.testing.assert_array_equal(part.row_counts, full.row_counts[:3])
    assert part.metrics is not None and full.metrics is not None
    for name, column in full.metrics.as_columns().items():
        np.testing.assert_array_equal(part.metrics.as_columns()[name], column)
    # the loop's metrics are those of the result's rows
    from utpp.sim.metrics import run_metrics

    again = run_metrics(
        full.lateral, full.heading_error, full.steer, full.dt, fallback=full.fallback_count
    )
    for name, column in again.as_columns().items():
        np.testing.assert_array_equal(full.metrics.as_columns()[name], column)
    with pytest.raises(ValueError, match="keep_runs"):
        simulate(road, ut, Vehicle(), start=START, dt=0.1, steps=3, runs=2, keep_runs=0)
    with pytest.raises(ValueError, match="keep_runs"):
        simulate(road, ut, Vehicle(), start=START, dt=0.1, steps=3, trajectories=False, keep_runs=1)
