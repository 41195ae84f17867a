"""Tests for utpp.engine: the compiled simulator reproduces utpp.simulate bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

from utpp import engine
from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.metrics import METRIC_NAMES, run_metrics
from utpp.noise import PaperNoise
from utpp.roads import Circle, Line
from utpp.roads.segments import LineSegment
from utpp.simulate import run_normals, simulate
from utpp.uncertainty import PoseCovariance, SigmaPoints
from utpp.vehicle import Vehicle

ATOL = 1e-12
COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
FULL_COV = PoseCovariance.from_matrix(
    [[0.02, 0.004, 0.001], [0.004, 0.01, -0.002], [0.001, -0.002, 0.03]]
)
NOISE = PaperNoise(COV, lateral_limit=0.5)

ROADS = {
    "line-0": Line(0.0, 0.0, 0.0),
    "line-0.7": Line(1.0, -2.0, 0.7),
    "line-vertical": Line(0.0, 0.0, math.pi / 2),
    "line--2.5": Line(-1.0, 3.0, -2.5),
    "circle-ccw": Circle(0.0, 5.0, 5.0, "ccw"),
    "circle-cw": Circle(1.0, -4.0, 4.0, "cw"),
}


def _utpp(alpha: float, max_steer: float | None = None, cov: PoseCovariance = COV):
    return UnscentedPurePursuit(PurePursuit(1.0, 1.0, max_steer=max_steer), cov, SigmaPoints(alpha))


CONTROLLERS = {
    "pp": PurePursuit(1.0, 1.0),
    "pp-limit": PurePursuit(1.0, 1.0, max_steer=0.25),
    "utpp-0.001": _utpp(0.001),
    "utpp-1": _utpp(1.0),
    "utpp-0.001-limit": _utpp(0.001, max_steer=0.25),
}


def _start(road: Line | Circle, offset: float = 0.5, yaw_error: float = 0.2) -> np.ndarray:
    """A pose ``offset`` left of the road with a heading error, near the road's origin."""
    if isinstance(road, Line):
        x, y = road.point_at(0.0, offset)
        return np.array([x, y, road.heading + yaw_error])
    x, y = road.with_offset(np.array([road.xc, road.yc - road.radius]), offset)
    return np.array([x, y, float(road.heading_at(np.array([x, y]))) + yaw_error])


def _assert_same(fast, ref) -> None:
    assert isinstance(fast, type(ref))
    for name in ("poses", "steer", "lateral", "heading_error"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0.0, atol=ATOL, err_msg=name)
    np.testing.assert_array_equal(fast.fallback, ref.fallback)
    assert (fast.dt, fast.seed, fast.first_run) == (ref.dt, ref.seed, ref.first_run)


def _both(road, controller, vehicle, **kw):
    return engine.simulate_fast(road, controller, vehicle, **kw), simulate(
        road, controller, vehicle, **kw
    )


@pytest.mark.parametrize("noise", [None, NOISE], ids=["quiet", "noise"])
@pytest.mark.parametrize("model", ["paper", "exact"])
@pytest.mark.parametrize("controller", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize("road", ROADS.values(), ids=ROADS.keys())
def test_trajectories_equal_reference(road, controller, model, noise):
    fast, ref = _both(
        road,
        controller,
        Vehicle(1.0, 1.0, model),
        start=_start(road),
        dt=0.1,
        steps=40,
        runs=3,
        seed=11,
        noise=noise,
    )
    _assert_same(fast, ref)


def test_steering_limit_is_active():
    road = ROADS["circle-ccw"]
    fast, ref = _both(
        road, CONTROLLERS["utpp-0.001-limit"], Vehicle(), start=(0.0, 2.0, -1.0), dt=0.1, steps=30
    )
    _assert_same(fast, ref)
    assert np.any(np.abs(ref.steer) == 0.25)


@pytest.mark.parametrize("controller", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize(
    ("road", "start"),
    [
        (ROADS["line-0.7"], (4.0, -6.0, 2.0)),
        (ROADS["line-vertical"], (-3.0, 1.0, 0.3)),
        (ROADS["circle-ccw"], (0.0, 5.0, 0.4)),  # at the centre: every road point as far
        (ROADS["circle-ccw"], (7.0, -3.0, 1.0)),  # far outside
        (ROADS["circle-cw"], (1.0, -4.5, -2.0)),  # near the centre
    ],
    ids=["line", "vertical", "centre", "outside", "inside"],
)
def test_fallback_far_from_road(road, start, controller):
    fast, ref = _both(
        road, controller, Vehicle(), start=start, dt=0.1, steps=25, runs=2, seed=4, noise=NOISE
    )
    _assert_same(fast, ref)
    assert ref.fallback_count.sum() > 0
    np.testing.assert_array_equal(fast.fallback_count, ref.fallback_count)


@pytest.mark.parametrize("alpha", [0.001, 1.0])
def test_full_controller_covariance(alpha):
    road = ROADS["line-0.7"]
    controller = _utpp(alpha, cov=FULL_COV)
    fast, ref = _both(
        road, controller, Vehicle(), start=_start(road), dt=0.1, steps=40, runs=3, noise=NOISE
    )
    _assert_same(fast, ref)


def test_full_noise_covariance():
    """A non-diagonal noise factor: the BLAS product, reproduced to rounding (alpha = 1)."""
    road = ROADS["circle-cw"]
    fast, ref = _both(
        road,
        _utpp(1.0),
        Vehicle(model="exact"),
        start=_start(road),
        dt=0.1,
        steps=40,
        runs=4,
        noise=PaperNoise(FULL_COV, 0.3),
    )
    _assert_same(fast, ref)


def test_start_per_run_and_given_normals():
    road = ROADS["circle-ccw"]
    start = np.array([_start(road, 0.1 * k, 0.05 * k) for k in range(5)])
    z = run_normals(8, 5, 30)
    kw = dict(start=start, dt=0.1, steps=30, runs=5, seed=8, noise=NOISE)
    ref = simulate(road, CONTROLLERS["utpp-0.001"], Vehicle(), **kw)
    _assert_same(engine.simulate_fast(road, CONTROLLERS["utpp-0.001"], Vehicle(), **kw), ref)
    given = engine.simulate_fast(road, CONTROLLERS["utpp-0.001"], Vehicle(), normals=z, **kw)
    _assert_same(given, ref)


# ----------------------------------------------------------------------------- metrics


def _metrics_case(road, controller, model, noise, lane_half_width, settle_band, start):
    kw = dict(start=start, dt=0.1, steps=60, runs=4, seed=5, noise=noise)
    ref = simulate(road, controller, Vehicle(model=model), **kw)
    expected = run_metrics(
        ref.lateral,
        ref.heading_error,
        ref.steer,
        ref.dt,
        fallback=ref.fallback_count,
        settle_band=settle_band,
        lane_half_width=lane_half_width,
    )
    got = engine.simulate_fast(
        road,
        controller,
        Vehicle(model=model),
        keep_trajectories=False,
        settle_band=settle_band,
        lane_half_width=lane_half_width,
        **kw,
    )
    return got, expected


@pytest.mark.parametrize(
    ("road", "controller", "model", "noise", "lane", "band", "start"),
    [
        (ROADS["circle-ccw"], CONTROLLERS["utpp-0.001"], "paper", NOISE, 1.75, 0.1, None),
        (ROADS["circle-cw"], CONTROLLERS["pp-limit"], "exact", NOISE, 0.3, 0.2, None),
        (ROADS["line-vertical"], CONTROLLERS["utpp-1"], "paper", None, 0.3, 0.05, None),
        (ROADS["line--2.5"], CONTROLLERS["pp"], "exact", NOISE, 1.0, 0.1, (0.0, 2.0, 0.5)),
        (ROADS["circle-ccw"], CONTROLLERS["utpp-0.001"], "exact", NOISE, 0.5, 0.1, (7, -3, 1)),
    ],
)
def test_metrics_only_equal_run_metrics(road, controller, model, noise, lane, band, start):
    start = _start(road) if start is None else start
    got, expected = _metrics_case(road, controller, model, noise, lane, band, start)
    for name in METRIC_NAMES:
        a, b = getattr(got, name), getattr(expected, name)
        if a.dtype == np.float64:
            np.testing.assert_allclose(a, b, rtol=0.0, atol=ATOL, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
    for name in ("dt", "n_samples", "settle_band", "lane_half_width"):
        assert getattr(got, name) == getattr(expected, name)


def test_metrics_cover_every_branch():
    """The cases above exercise settling, lane exits and fallbacks."""
    road = ROADS["circle-ccw"]
    got, _ = _metrics_case(road, CONTROLLERS["pp"], "paper", NOISE, 0.5, 0.1, (7.0, -3.0, 1.0))
    assert np.all(got.fallback_count > 0)
    assert np.all(got.time_outside_lane > 0)
    assert np.all(got.settling_time > 0)


# ----------------------------------------------------------------------------- independence


def _big_case(**kw):
    road = ROADS["circle-ccw"]
    return engine.simulate_fast(
        road,
        CONTROLLERS["utpp-0.001"],
        Vehicle(),
        start=_start(road),
        dt=0.1,
        steps=20,
        seed=99,
        noise=NOISE,
        **kw,
    )


def test_run_independent_of_batch_chunk_and_threads():
    runs = engine._LANES + 7  # two blocks, the second one partial
    whole = _big_case(runs=runs)
    chunked = _big_case(runs=runs, chunk_runs=9)
    part = _big_case(runs=5, first_run=runs - 6)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = _big_case(runs=runs)
    finally:
        numba.set_num_threads(threads)
    for name in ("poses", "steer", "fallback"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
        np.testing.assert_array_equal(getattr(single, name), getattr(whole, name))
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[runs - 6 : -1])
    ref = simulate(
        ROADS["circle-ccw"],
        CONTROLLERS["utpp-0.001"],
        Vehicle(),
        start=_start(ROADS["circle-ccw"]),
        dt=0.1,
        steps=20,
        seed=99,
        noise=NOISE,
        runs=3,
        first_run=runs - 3,
    )
    np.testing.assert_allclose(whole.steer[-3:], ref.steer, rtol=0.0, atol=ATOL)


def test_metrics_independent_of_batch_and_threads():
    runs = engine._LANES + 3
    whole = _big_case(runs=runs, keep_trajectories=False)
    chunked = _big_case(runs=runs, keep_trajectories=False, chunk_runs=10)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = _big_case(runs=runs, keep_trajectories=False)
    finally:
        numba.set_num_threads(threads)
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
        np.testing.assert_array_equal(getattr(single, name), getattr(whole, name))


# ----------------------------------------------------------------------------- pieces


@pytest.mark.parametrize(
    ("seed", "runs", "steps", "first_run"),
    [(0, 3, 4, 0), (12345, 70, 5, 3), (2**64 + 5, 2, 3, 2**32 - 1), (7, 1, 1, 10**12)],
)
def test_run_normals_fast_equals_run_normals(seed, runs, steps, first_run):
    expected = run_normals(seed, runs, steps, first_run)
    np.testing.assert_array_equal(engine.run_normals_fast(seed, runs, steps, first_run), expected)
    keys = np.arange(first_run, first_run + runs, dtype=np.int64)
    out = np.empty((runs, steps, 3))
    engine._fill_normals(engine._pcg64_states(seed, keys), out)  # the Python fallback
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize("controller", CONTROLLERS.values(), ids=CONTROLLERS.keys())
@pytest.mark.parametrize("road", [ROADS["line-0.7"], ROADS["circle-cw"]], ids=["line", "circle"])
def test_steer_one_equals_controller(road, controller):
    args = engine.steer_one_args(road, controller, 1.0)
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-3, 3, 20), rng.uniform(-6, 3, 20), rng.uniform(-4, 4, 20)]
    )
    ref = controller.steer(road, poses, 1.0)
    for pose, angle, fallback in zip(poses, ref.angle, ref.fallback, strict=True):
        got_angle, got_fallback = engine.utpp_steer_one(*args, *pose)
        assert abs(got_angle - angle) <= ATOL
        assert got_fallback == fallback


def test_math_backend_is_exact():
    backend = engine.math_backend()
    assert backend["exact"] == "yes"
    assert set(backend) >= {"sin", "cos", "tan", "arctan", "arctan2", "hypot", "normals"}


@dataclasses.dataclass(frozen=True)
class _OtherController:
    def steer(self, road, poses, speed):  # pragma: no cover - never called
        raise AssertionError


class _SubLine(Line):
    pass


@pytest.mark.parametrize(
    ("road", "controller", "vehicle", "noise", "name"),
    [
        (LineSegment(0.0, 0.0, 0.0, 10.0), PurePursuit(), Vehicle(), None, "LineSegment"),
        (_SubLine(0.0, 0.0, 0.0), PurePursuit(), Vehicle(), None, "_SubLine"),
        (Line(0.0, 0.0, 0.0), _OtherController(), Vehicle(), None, "_OtherController"),
    ],
)
def test_unsupported_types_raise(road, controller, vehicle, noise, name):
    with pytest.raises(engine.UnsupportedError, match=name):
        engine.simulate_fast(road, controller, vehicle, start=(0, 0, 0), dt=0.1, steps=2)
    assert issubclass(engine.UnsupportedError, ValueError)


@pytest.mark.parametrize(
    "kw",
    [{"dt": 0.0}, {"steps": 0}, {"runs": 0}, {"seed": -1}, {"chunk_runs": 0}, {"steps": 1.5}],
)
def test_invalid_arguments(kw):
    args = {"start": (0, 0, 0), "dt": 0.1, "steps": 2, **kw}
    with pytest.raises(ValueError):
        engine.simulate_fast(Line(0, 0, 0), PurePursuit(), Vehicle(), **args)
