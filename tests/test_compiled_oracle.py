"""The compiled closed loop against the readable NumPy oracle (``tests/oracle``).

The oracle is utpp's former NumPy implementation of the roads' look-ahead, the controllers
and the simulator, fed with the same random numbers. Tolerances: steering to 1e-9 rad open
loop, trajectories to 1e-6 m over 300 closed-loop steps. UTPP is compared at ``alpha = 1``:
at the paper's ``alpha = 1e-3`` the UT's weights (``1 / (6 alpha^2)``, about 1.7e5) multiply
the rounding of each sigma point's steering (1e-16 rad) into about 1e-11 rad of steering, and
the closed loop carries such differences on; that case is checked at a looser bound.

Curves are compared on smooth roads (a clothoid path, whose joints are G1, and the lanes of
curves.xodr for PP): UTPP evaluates its sigma points on the smooth stretch that holds the
mean pose's target, while the oracle solves each sigma point on the whole road, so the two
differ (by design) where sigma points straddle a gap or kink of the road.
"""

import math

import numba
import numpy as np
import pytest

from oracle.numpy_controllers import oracle_controller
from oracle.numpy_roads import oracle_road
from oracle.numpy_simulate import simulate as oracle_simulate
from test_curve_roads import CLOTHOID
from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
from utpp.controllers.trackers import LqrSteering, RearWheelFeedback
from utpp.roads import Circle, Line
from utpp.roads.curve import CurveRoad, LaneCurve, Path, Polyline
from utpp.roads.opendrive import read_opendrive
from utpp.sim.examples import MAPS
from utpp.sim.simulate import simulate
from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import Actuator, Vehicle

DATA = MAPS / "opendrive" / "esmini"
COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
PP = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
UT1 = UnscentedPurePursuit(PP, COV, SigmaPoints(alpha=1.0))


def lane_road(mode="exact"):
    net = read_opendrive(DATA / "curves.xodr", warn=False)
    return CurveRoad(LaneCurve(net.road("1"), -1), mode)


ROADS = {
    "line": lambda: Line(0.0, 0.0, 0.3),
    "circle": lambda: Circle(0.0, 5.0, 5.0, "ccw"),
    "clothoid": lambda: CurveRoad(Path(CLOTHOID)),
    "clothoid osculating": lambda: CurveRoad(Path(CLOTHOID), "osculating"),
    "polyline": lambda: CurveRoad(
        Polyline(np.column_stack([np.linspace(0, 60, 121), 3 * np.sin(np.linspace(0, 6, 121))]))
    ),
    "lane": lane_road,
}


def start_of(road):
    if isinstance(road, CurveRoad):
        return road.pose_at(3.0, 0.4, 0.05)
    if isinstance(road, Line):
        return np.array([0.0, 0.5, 0.3])
    return np.array([0.0, 0.5, 0.0])


# a full covariance: the first two columns of its lower-triangular factor move position and
# heading (no shared look-ahead point); the last, (0, 0, l22), is a pure heading column as
# always, whose sigma points see the mean's target from turned frames
FULL = PoseCovariance.from_matrix(
    [[0.02, 0.005, 0.004], [0.005, 0.01, -0.003], [0.004, -0.003, 0.03]]
)

CONTROLLERS = {
    "pp": PP,
    "utpp": UT1,
    "utpp full covariance": UnscentedPurePursuit(PP, FULL, SigmaPoints(alpha=1.0)),
    "mc-pp": MonteCarloPurePursuit(PP, COV, samples=20),
    "ci-pp": ConfidencePurePursuit(PP, COV, 0.9),
    "stanley": Stanley(1.0, 0.8, 1.0),
    "pp adaptive": PurePursuit(1.0, 1.0, 0.5, None, 0.5, 0.0, 0.4, 5.0),
    "rear-wheel": RearWheelFeedback(1.0, 1.0, 0.5),
    "lqr": LqrSteering(1.0, 1.0, 0.1, (1.0, 0.5, 2.0, 0.3), 0.7),
}


# UTPP on the polyline is not here: its sigma points straddle the vertices, where the
# compiled loop evaluates them on one piece by design (test_ut_at_a_kink_...)
OPEN_LOOP = [
    (r, c) for r in ROADS for c in CONTROLLERS if not (r == "polyline" and c.startswith("utpp"))
]


@pytest.mark.parametrize(("road_name", "ctrl_name"), OPEN_LOOP)
def test_open_loop_steering_matches_the_oracle(road_name, ctrl_name):
    road, controller = ROADS[road_name](), CONTROLLERS[ctrl_name]
    o_road, o_ctrl = oracle_road(road), oracle_controller(controller)
    rng = np.random.default_rng(7)
    base = start_of(road)
    poses = base + rng.normal(0.0, [0.3, 0.3, 0.15], (40, 3))
    station = road.project(poses[:, :2], hint=np.full(40, road.project(base[:2])))
    if ctrl_name.startswith("utpp"):
        # the same branch at every sigma point (the branch rule is test_ut_follows_...)
        d = PP.lookahead_distance(1.0)
        sigma = controller.sigma_points.points(poses, controller.covariance.factor)
        fb = o_road.lookahead(sigma, d, station[:, None]).fallback
        keep = ~fb.any(axis=1)
        assert keep.sum() >= 30
        poses, station = poses[keep], station[keep]
    if isinstance(controller, MonteCarloPurePursuit):
        z = rng.standard_normal((40, controller.samples, 3))
        got = controller.steer(road, poses, 1.0, station=station, normals=z)
        want = o_ctrl.steer(o_road, poses, 1.0, station=station, normals=z)
    else:
        got = controller.steer(road, poses, 1.0, station=station)
        want = o_ctrl.steer(o_road, poses, 1.0, station=station)
    np.testing.assert_allclose(got.angle, want.angle, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.fallback, want.fallback)


def _both(road, controller, **kwargs):
    kw = dict(start=start_of(road), dt=0.1, steps=300, runs=3, seed=5) | kwargs
    runs = kw.pop("runs")
    got = simulate(road, controller, Vehicle(1.0, 1.0, kw.pop("model", "paper")), runs=runs, **kw)
    want = []
    for k in range(runs):  # one run at a time: each run ends at its own road end
        want.append(
            oracle_simulate(
                road, controller, got_vehicle(kwargs), runs=1, first_run=k, **_oracle_kw(kw)
            )
        )
    return got, want


def got_vehicle(kwargs):
    return Vehicle(1.0, 1.0, kwargs.get("model", "paper"))


def _oracle_kw(kw):
    return {k: v for k, v in kw.items() if k != "model"}


CLOSED_LOOP = [
    ("circle", "pp", {}),
    ("circle", "utpp", {}),
    ("line", "utpp", {"model": "exact"}),
    ("clothoid", "pp", {}),
    ("clothoid", "utpp", {}),
    ("clothoid osculating", "utpp", {}),
    ("polyline", "pp", {}),
    ("lane", "pp", {}),
    ("circle", "mc-pp", {"steps": 60}),
    ("circle", "ci-pp", {}),
    ("circle", "stanley", {}),
    ("circle", "rear-wheel", {}),
    ("clothoid", "rear-wheel", {}),
    ("circle", "lqr", {}),
    ("clothoid", "lqr", {"actuator": Actuator(0.6, 1.0, 3.0, 0.4)}),
    ("clothoid", "pp adaptive", {}),
    ("circle", "utpp", {"actuator": Actuator(0.6, 1.0, 3.0, 0.4)}),
]


@pytest.mark.parametrize(("road_name", "ctrl_name", "extra"), CLOSED_LOOP)
def test_closed_loop_matches_the_oracle(road_name, ctrl_name, extra):
    road, controller = ROADS[road_name](), CONTROLLERS[ctrl_name]
    got, want = _both(road, controller, noise=PaperNoise(COV, 0.5), **extra)
    for k, w in enumerate(want):
        n = int(got.rows[k])
        assert n == w.poses.shape[1]
        np.testing.assert_allclose(got.poses[k, :n], w.poses[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.steer[k, :n], w.steer[0], rtol=0, atol=1e-6)
        # the oracle's projection (Newton steps bounded by 2 m) stops next to, not at, a
        # polyline vertex in the cone outside it: its lateral offset there is off by ~1e-5 m
        lateral_tol = 2e-5 if road_name == "polyline" else 1e-6
        np.testing.assert_allclose(got.lateral[k, :n], w.lateral[0], rtol=0, atol=lateral_tol)


MEASURED = MeasurementNoise(
    PoseCovariance.from_std(0.01, 0.01, 0.003),
    PoseCovariance.from_std(0.05, 0.05, 0.02),
    PoseCovariance.from_std(0.02, 0.05, 0.01),
    1.0,
)
"""The measurement model of the oracle tests with a UKF."""
UKF = UkfParameters(np.diag([1e-4, 1e-4, 9e-6]), np.diag([0.0025, 0.0025, 4e-4]))


def test_closed_loop_with_measurements_and_a_ukf_matches_the_oracle():
    road = ROADS["circle"]()
    got, want = _both(road, UT1, noise=MEASURED, estimator=UKF, steps=200)
    for k, w in enumerate(want):
        np.testing.assert_allclose(got.poses[k], w.poses[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.observed[k], w.observed[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.estimate_cov[k], w.estimate_cov[0], rtol=1e-6, atol=1e-12)


def test_paper_alpha_agrees_to_the_amplified_rounding():
    ut = UnscentedPurePursuit(PP, COV, SigmaPoints(alpha=1e-3))
    got, want = _both(ROADS["circle"](), ut, noise=PaperNoise(COV, 0.5))
    for k, w in enumerate(want):
        np.testing.assert_allclose(got.poses[k], w.poses[0], rtol=0, atol=1e-7)


# --- reproducibility ----------------------------------------------------------------------


def test_run_k_is_the_same_bytes_for_any_batch_slice_or_thread_count():
    road = ROADS["clothoid"]()
    kw = dict(start=start_of(road), dt=0.1, steps=120, seed=42, noise=PaperNoise(COV, 0.5))
    vehicle = Vehicle()
    big = simulate(road, UT1, vehicle, runs=40, **kw)
    part = simulate(road, UT1, vehicle, runs=5, first_run=17, **kw)
    np.testing.assert_array_equal(big.poses[17:22], part.poses)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = simulate(road, UT1, vehicle, runs=40, **kw)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(big.poses, single.poses)
    metrics = simulate(road, UT1, vehicle, runs=40, trajectories=False, **kw)
    np.testing.assert_allclose(
        metrics.rms_lateral, np.sqrt(np.nanmean(big.lateral**2, 1)), rtol=1e-14
    )


def test_ut_follows_the_branch_of_the_mean_pose():
    # 1.5 m from a straight road with d_l = 1 m: the mean falls back to the nearest road
    # point, and so does every sigma point (some of which would reach the road): the UT of
    # the nearest-point law atan(2 L y / |q|^2), computed here by hand
    road = Line(0.0, 0.0, 0.0)
    cov = PoseCovariance.from_std(0.3, 0.4, 0.2)
    ut = UnscentedPurePursuit(PP, cov, SigmaPoints(alpha=1.0))
    pose = np.array([2.0, 1.05, -0.4])
    sigma = ut.sigma_points.points(pose, cov.factor)
    assert (np.abs(sigma[:, 1]) < 1.0).any()  # some sigma points are within d_l of the road
    dx, dy = sigma[:, 0] - sigma[:, 0], -sigma[:, 1]  # to the foot point (x, 0)
    c, s = np.cos(sigma[:, 2]), np.sin(sigma[:, 2])
    qx, qy = c * dx + s * dy, -s * dx + c * dy
    angles = np.arctan(2.0 * qy / (qx**2 + qy**2))
    want = angles[0] + ut.sigma_points.weight_others * np.sum(angles[1:] - angles[0])
    got = ut.steer(road, pose, 1.0)
    assert got.fallback
    assert float(got.angle) == pytest.approx(want, abs=1e-12)


# --- UTPP at a kink -----------------------------------------------------------------------


def test_ut_at_a_kink_uses_the_smooth_stretch_of_the_mean_target():
    # a polyline with one vertex: sigma points whose own targets fall past the vertex are
    # evaluated on the mean target's piece, extended: exactly UTPP on that piece's line
    corner = CurveRoad(Polyline(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 3.0]])))
    ut = UT1  # alpha = 1: the sigma points' own targets spread over +-0.3 m around the mean's
    before = Line(0.0, 0.0, 0.0)
    after = Line(10.0, 0.0, math.atan2(3.0, 10.0))
    for x in np.linspace(8.9, 9.1, 81):  # the target (d = 1) sweeps across the vertex
        pose = np.array([x, 0.05, 0.02])
        got = float(ut.steer(corner, pose, 1.0).angle)
        target = corner.lookahead(pose, 1.0)
        from utpp.frames import to_global

        tx = to_global(target.point, pose)[0]
        piece = before if tx < 10.0 else after
        want = float(ut.steer(piece, pose, 1.0).angle)
        assert got == pytest.approx(want, abs=1e-12)
    straddled = 0  # the test sees the case it is about: plain per-point solves would differ
    for x in np.linspace(8.9, 9.1, 81):
        pose = np.array([x, 0.05, 0.02])
        sigma = ut.sigma_points.points(pose, ut.covariance.factor)
        own = [float(PP.steer(corner, p, 1.0).angle) for p in sigma]
        plain = own[0] + ut.sigma_points.weight_others * sum(a - own[0] for a in own[1:])
        straddled += abs(plain - float(ut.steer(corner, pose, 1.0).angle)) > 1e-6
    assert straddled >= 5


def test_the_ukf_keeps_tracking_with_the_papers_zero_x_variance():
    # the baseline study's measurement scenario: sigma_x = 0 makes the posterior x variance
    # collapse towards 0; the filter must go on updating (not freeze) and track the truth
    from utpp.sim.config import apply_overrides
    from utpp.sim.experiment import build_experiment
    from utpp.sim.scenarios import paper_config

    config = apply_overrides(
        paper_config("circle", "utpp_with_noise", steps=300, runs=20),
        {"noise.model": "measurement", "estimator.type": "ukf"},
    )
    result = simulate(**build_experiment(config).simulate_kwargs())
    error = np.hypot(*(result.observed[..., :2] - result.poses[..., :2]).T)
    assert np.mean(error) < 0.1
    moves = np.abs(np.diff(result.observed[..., 0], axis=1))
    assert np.all(moves.max(axis=1) > 0.0) and np.mean(moves == 0.0) < 0.01
    assert np.sqrt(np.mean(result.lateral**2)) < 0.3
