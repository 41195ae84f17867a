"""The compiled road model against the exact geometry and against brute force.

The road table (:mod:`utpp.roads.table`) approximates every curve by quintic Hermite pieces;
these tests check the interpolation conditions, its distance from the exact curve, and the
compiled projection and exact look-ahead against dense brute-force searches.
"""

import math

import numpy as np
import pytest

from test_curve_roads import CLOTHOID
from utpp.kernels import lookahead as ka
from utpp.kernels import road as kr
from utpp.roads.curve import CurveRoad, LaneCurve, Path, Polyline
from utpp.roads.opendrive import read_opendrive
from utpp.roads.table import TOLERANCE, curve_table, hermite_coefficients
from utpp.sim.examples import MAPS

DATA = MAPS / "opendrive" / "esmini"


def _lane(name: str, road_id: str, lane: int) -> LaneCurve:
    net = read_opendrive(DATA / name, warn=False)
    return LaneCurve(net.road(road_id), lane)


def curves():
    wiggle = np.cumsum(np.random.default_rng(2).uniform(0.3, 2.0, (60, 2)), axis=0)
    return {
        "clothoid path": Path(CLOTHOID),
        "polyline": Polyline(wiggle),
        "curves.xodr lane -1": _lane("curves.xodr", "1", -1),
        "two_plus_one lane -1": _lane("two_plus_one.xodr", "1", -1),
    }


CURVES = curves()


def test_hermite_pieces_meet_their_end_conditions():
    rng = np.random.default_rng(0)
    h = rng.uniform(0.1, 3.0, 50)
    p0, d0, a0, p1, d1, a1 = rng.normal(size=(6, 50))
    c = hermite_coefficients(h, p0, d0, a0, p1, d1, a1)  # in t = u / h
    k = np.arange(6)
    at1 = c.sum(axis=1)
    slope1 = (c * k).sum(axis=1) / h
    bend1 = (c * k * (k - 1)).sum(axis=1) / h**2
    np.testing.assert_allclose(c[:, 0], p0, atol=1e-14)
    np.testing.assert_allclose(c[:, 1] / h, d0, atol=1e-13)
    np.testing.assert_allclose(2 * c[:, 2] / h**2, a0, atol=1e-12)
    np.testing.assert_allclose(at1, p1, atol=1e-12)
    np.testing.assert_allclose(slope1, d1, atol=1e-11)
    np.testing.assert_allclose(bend1, a1, atol=1e-9)


@pytest.mark.parametrize("name", list(CURVES))
def test_table_follows_the_exact_curve(name):
    curve = CURVES[name]
    tab = curve_table(curve)
    scale = np.abs(curve.point(np.linspace(0, curve.length, 100))).max()
    bound = max(TOLERANCE, 16 * np.finfo(float).eps * scale)  # or the coordinates' rounding
    assert tab.error <= bound
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0.0, curve.length, 3000))
    exact, d1, d2 = curve.derivatives(s)
    got = np.array([kr.curve_eval(tab, si) for si in s])
    np.testing.assert_allclose(got[:, :2], exact, rtol=0, atol=5 * bound)
    heading = np.arctan2(got[:, 3], got[:, 2])
    want = np.arctan2(d1[:, 1], d1[:, 0])
    assert np.abs(np.angle(np.exp(1j * (heading - want)))).max() < 1e-8
    kappa = (got[:, 2] * got[:, 5] - got[:, 3] * got[:, 4]) / np.hypot(got[:, 2], got[:, 3]) ** 3
    kappa_exact = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3
    assert np.abs(kappa - kappa_exact).max() < 1e-5


def test_open_road_goes_on_along_its_end_tangents():
    curve = Path(CLOTHOID)
    tab = curve_table(curve)
    (end,), (tangent,), _ = curve.derivatives(np.array([curve.length]))
    (start,), (tangent0,), _ = curve.derivatives(np.array([0.0]))
    for t in (0.5, 3.0, 40.0):
        x, y, *_ = kr.curve_eval(tab, curve.length + t)
        np.testing.assert_allclose([x, y], end + t * tangent, atol=1e-11)
        x, y, *_ = kr.curve_eval(tab, -t)
        np.testing.assert_allclose([x, y], start - t * tangent0, atol=1e-11)
    # a point past the end projects onto the tangent: its station exceeds the length
    beyond = end + 7.0 * tangent + 0.3 * np.array([-tangent[1], tangent[0]])
    assert kr.project(tab, beyond[0], beyond[1], curve.length - 1.0) == pytest.approx(
        curve.length + 7.0, abs=1e-9
    )


@pytest.mark.parametrize("name", list(CURVES))
def test_projection_is_the_nearest_point_nearby(name):
    curve = CURVES[name]
    road = CurveRoad(curve)
    tab = road.table
    rng = np.random.default_rng(5)
    dense = np.linspace(0.0, curve.length, 200_001)
    pts = curve.point(dense)
    for _ in range(60):
        s_true = rng.uniform(5.0, curve.length - 5.0)
        (p,) = curve.point(np.array([s_true]))
        x = p + rng.normal(0.0, 0.3, 2)
        hint = s_true + rng.uniform(-0.5, 0.5)
        s = kr.project(tab, x[0], x[1], hint)
        q = np.array(kr.curve_eval(tab, s)[:2])
        # brute force: the nearest dense sample within 10 m of the hint
        near = np.abs(dense - hint) < 10.0
        best = np.min(np.hypot(*(pts[near] - x).T))
        assert np.hypot(*(q - x)) <= best + 1e-9
        spacing = dense[1] - dense[0]
        assert np.hypot(*(q - x)) >= best - 0.51 * spacing  # the samples' own error


@pytest.mark.parametrize("name", list(CURVES))
def test_exact_lookahead_is_the_first_crossing_ahead(name):
    curve = CURVES[name]
    tab = CurveRoad(curve).table
    rng = np.random.default_rng(9)
    for _ in range(60):
        s_true = rng.uniform(2.0, curve.length - 12.0)
        (p,), (t,), _ = curve.derivatives(np.array([s_true]))
        yaw = math.atan2(t[1], t[0]) + rng.normal(0.0, 0.3)
        x = p + rng.normal(0.0, 0.2, 2)
        d = rng.uniform(0.5, 4.0)
        s0 = kr.project(tab, x[0], x[1], s_true)
        tx, ty, fb, st = ka.plain_target(tab, x[0], x[1], yaw, d, s0)
        if fb:
            continue
        assert abs(math.hypot(tx, ty) - d) < 1e-12 * max(1.0, d)  # on the look-ahead circle
        between = np.linspace(s0, st, 2000)[:-1]
        gaps = np.array([math.hypot(*(np.array(kr.curve_eval(tab, si)[:2]) - x)) for si in between])
        assert np.all(gaps < d + 1e-12)  # no earlier crossing


@pytest.mark.parametrize("name", list(CURVES))
def test_piece_lookup_is_the_last_knot_at_or_below(name):
    tab = curve_table(CURVES[name])
    knots = tab.knots
    rng = np.random.default_rng(4)
    s = np.concatenate(
        [
            rng.uniform(-1.0, tab.length + 1.0, 20_000),
            knots,
            np.nextafter(knots, -np.inf),
            np.nextafter(knots, np.inf),
        ]
    )
    got = np.array([kr.piece_of(tab, si) for si in s])
    want = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, tab.n - 1)
    np.testing.assert_array_equal(got, want)
