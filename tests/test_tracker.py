"""utpp.Tracker: one steering command per call, the same law as the closed loop."""

import math

import numpy as np
import pytest

from utpp import Tracker
from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.roads import Circle
from utpp.roads.curve import CurveRoad, Path
from utpp.roads.segments import LineSegment
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles.kinematic import Actuator, Vehicle


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("curves_utpp.toml", {}),
        ("curves_utpp.toml", {"controller.type": "pp", "vehicle.max_steer_rate_deg": 40.0}),
        ("paper_circle_utpp.toml", {"controller.type": "mc-pp", "controller.samples": 7}),
        ("paper_circle_utpp.toml", {"controller.type": "stanley"}),
        ("paper_circle_utpp.toml", {"controller.type": "rear-wheel"}),
        ("curves_utpp.toml", {"controller.type": "lqr", "vehicle.max_steer_rate_deg": 40.0}),
    ],
)
def test_a_tracker_loop_reproduces_the_noise_free_simulation(name, overrides):
    overrides = {"noise.enabled": False, "simulation.steps": 150, **overrides}
    config = apply_overrides(load_config(EXAMPLES / name), overrides)
    result = simulate(**build_experiment(config).simulate_kwargs())
    tracker = Tracker.from_config(EXAMPLES / name, overrides)
    vehicle = build_experiment(config).vehicle
    pose = np.array(tracker.start_pose)
    np.testing.assert_array_equal(pose, result.poses[0, 0])
    for k in range(result.steps + 1):
        delta = tracker.steer(pose)
        assert delta == pytest.approx(result.steer[0, k], abs=1e-12)
        pose = vehicle.step(pose, delta, config.simulation["dt"])
    assert tracker.station == pytest.approx(result.station[0, -1], abs=1e-9)


def test_rate_limit_and_reset():
    road = Circle(0.0, 5.0, 5.0)
    tracker = Tracker(road, PurePursuit(), dt=0.1, actuator=Actuator(max_steer_rate=1.0))
    first = tracker.steer([0.0, 0.5, 0.0])
    assert first == pytest.approx(-0.1)  # from straight wheels, 1 rad/s for 0.1 s
    assert tracker.last_command < -0.1
    assert tracker.steer([0.0, 0.5, 0.0]) == pytest.approx(-0.2)
    tracker.reset()
    assert math.isnan(tracker.station)
    assert tracker.steer([0.0, 0.5, 0.0]) == pytest.approx(-0.1)


def test_covariance_per_call_is_the_filter_covariance():
    road = Circle(0.0, 5.0, 5.0)
    cov = PoseCovariance.from_std(0.05, 0.1, 0.2)
    ut = UnscentedPurePursuit(PurePursuit(), PoseCovariance.zero())
    pose = np.array([0.3, 0.4, 0.1])
    with_cov = Tracker(road, ut).steer(pose, covariance=cov.matrix)
    want = float(UnscentedPurePursuit(PurePursuit(), cov).steer(road, pose, 1.0).angle)
    assert with_cov == pytest.approx(want, abs=1e-12)
    assert Tracker(road, ut).steer(pose) == pytest.approx(
        float(PurePursuit().steer(road, pose, 1.0).angle), abs=1e-15
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda t: t.steer([0.0, 0.5]), "pose must be three numbers"),
        (lambda t: t.steer([0.0, math.nan, 0.0]), "pose must be finite"),
        (lambda t: t.steer([0.0, 0.5, 0.0], speed=-1.0), r"speed = -1.0: must be in \(0, 1000\]"),
        (lambda t: t.steer([0.0, 0.5, 0.0], speed=math.nan), r"speed = nan: must be in \(0, 1000"),
        (lambda t: t.steer([0.0, 0.5, 0.0], speed=1e300), r"speed = 1e\+300: must be in \(0, 1000"),
        (lambda t: t.steer([0.0, 0.5, 0.0], speed="5"), "speed = '5': must be a number"),
        (
            lambda t: t.steer([1e300, 1e300, 0.0]),
            r"^pose x = 1e\+300: must be in \[-1e\+07, 1e\+07\] m \(a continent",
        ),
        (lambda t: t.steer([0.0, -2e7, 0.0]), r"^pose y = -20000000.0: must be in \[-1e\+07"),
        (lambda t: t.steer([0.0, 0.5, math.inf]), "pose must be finite"),
        (
            lambda t: t.steer([0.0, 0.5, 0.0], covariance=np.eye(3) * 1e300),
            r"^covariance: variance \[0\]\[0\] = 1e\+300 must be <= 1e\+14 m\^2",
        ),
        (
            lambda t: t.steer([0.0, 0.5, 0.0], covariance=np.diag([1.0, 1.0, 40.0])),
            r"^covariance: variance \[2\]\[2\] = 40 must be <= 39.4784 rad\^2",
        ),
        (
            lambda t: t.steer([0.0, 0.5, 0.0], covariance=np.eye(3) * math.inf),
            "covariance must be finite",
        ),
        (lambda t: t.steer([0.0, 0.5, 0.0], covariance=np.eye(2)), "covariance must have"),
        (lambda t: t.steer([0.0, 0.5, 0.0], covariance=-np.eye(3)), "non-negative variances"),
    ],
)
def test_bad_calls_are_refused_with_the_field(call, match):
    tracker = Tracker(Circle(0.0, 5.0, 5.0), PurePursuit())
    with pytest.raises(ValueError, match=match):
        call(tracker)


def test_a_refused_call_keeps_nothing_and_the_next_call_is_finite():
    tracker = Tracker(Circle(0.0, 5.0, 5.0), PurePursuit())
    first = tracker.steer([0.0, 0.5, 0.0])
    station = tracker.station
    with pytest.raises(ValueError):
        tracker.steer([1e300, 1e300, 0.0])
    assert tracker.station == station
    assert tracker.steer([0.0, 0.5, 0.0]) == first


def test_at_end_turns_true_past_the_end_of_an_open_road():
    road = CurveRoad(Path((LineSegment(0.0, 0.0, 0.0, 20.0),)))
    tracker = Tracker(road, PurePursuit())
    assert not tracker.at_end  # no pose yet
    tracker.steer([10.0, 0.2, 0.0])
    assert not tracker.at_end
    delta = tracker.steer([25.0, 0.2, 0.0])
    assert tracker.at_end and math.isfinite(delta) and tracker.station > 20.0
    tracker.reset()
    assert not tracker.at_end
    loop = Tracker(Circle(0.0, 5.0, 5.0), PurePursuit())
    loop.steer([0.0, 0.5, 0.0])
    assert not loop.at_end


def test_bad_construction_is_refused():
    road = Circle(0.0, 5.0, 5.0)
    with pytest.raises(ValueError, match=r"Tracker\.dt"):
        Tracker(road, PurePursuit(), dt=0.0)
    with pytest.raises(ValueError, match=r"Tracker\.dt = 1e-300: must be in \[1e-06, 10\] s"):
        Tracker(road, PurePursuit(), dt=1e-300)
    with pytest.raises(ValueError, match=r"Tracker\.speed = 1e\+300: must be in \(0, 1000\]"):
        Tracker(road, PurePursuit(), speed=1e300)
    with pytest.raises(ValueError, match="not a utpp controller"):
        Tracker(road, object())
    with pytest.raises(ValueError, match="start_pose"):
        _ = Tracker(road, PurePursuit()).start_pose
    assert Vehicle().speed == Tracker(road, PurePursuit()).speed
