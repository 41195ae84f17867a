"""UTPP's second-order limit ``[ut] method = "second_order"``: ``delta + 1/2 tr(Sigma H)``.

The Hessian of the compiled law (:func:`utpp.kernels.control.model_hessian`, implicit
differentiation of the look-ahead intersection or of the foot point) is checked against
numerical derivatives, at 40 significant digits (mpmath), of an independent high-precision
transcription of the exact steering law: closed-form look-ahead points on lines, a root of
the two circles' equation on circles, and a root of the span polynomial's equation on curves
(the coefficients read from the road table). The whole law is then checked against UTPP's
sigma points at alpha = 1e-3 .. 1e-6 where that is well conditioned, and in closed loop.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from utpp import Circle, PoseCovariance, PurePursuit, SigmaPoints, UnscentedPurePursuit
from utpp.kernels import control as kc
from utpp.kernels import lookahead as ka
from utpp.kernels import road as kr
from utpp.roads import Line
from utpp.roads.table import build_table
from utpp.sim.config import ConfigError, parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate

mp.mp.dps = 40
WHEELBASE = 1.0
PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _path_road(mode="exact"):
    """A clothoid-line-arc path (a CURVE road of quintic pieces)."""
    config = parse_config(
        {
            "road": {
                "type": "path",
                "point_x": 0.0,
                "point_y": 0.0,
                "heading_deg": 0.0,
                "segments": [
                    {"type": "line", "length": 5.0},
                    {"type": "spiral", "length": 8.0, "curv_start": 0.0, "curv_end": 0.25},
                    {"type": "arc", "length": 6.0, "curvature": 0.25},
                    {"type": "line", "length": 10.0},
                ],
            },
            "controller": {"type": "utpp", "lookahead_gain": 1.0, "lookahead_point": mode},
            "simulation": {"start_lateral": 0.2},
        }
    )
    return build_experiment(config).road


def _compiled(table, pose, d, s0):
    """The compiled law's angle, branch and Hessian (6 entries) at ``pose``."""
    x, y, yaw = pose
    tx, ty, fb, model = ka.local_model(table, x, y, yaw, d, s0)
    a, _, _, _, h = kc.model_hessian(
        table, model, fb, x, y, math.cos(yaw), math.sin(yaw), tx, ty, s0, d, WHEELBASE
    )
    return a, fb, np.array(h), (tx, ty, model)


def _mp_angle(qx, qy, yaw, d, fallback):
    ty = -mp.sin(yaw) * qx + mp.cos(yaw) * qy
    r2 = qx * qx + qy * qy if fallback else mp.mpf(d) ** 2
    return mp.atan(2 * WHEELBASE * ty / r2)


def _mp_line_law(line_geo, d, fallback):
    x0, y0, ux, uy = (mp.mpf(float(v)) for v in line_geo)

    def law(x, y, yaw):
        px, py = x0 - x, y0 - y
        a = px * ux + py * uy  # station of the foot point relative to (x0, y0), negated
        s = -a if fallback else -a + mp.sqrt(a * a - (px * px + py * py) + mp.mpf(d) ** 2)
        return _mp_angle(px + s * ux, py + s * uy, yaw, d, fallback)

    return law


def _mp_circle_law(geo, d, fallback, theta0):
    xc, yc, r, _ = (mp.mpf(float(v)) for v in geo)

    def law(x, y, yaw):
        if fallback:  # the road point on the line through the centre, closest to d
            ex, ey = xc - x, yc - y
            c = mp.sqrt(ex * ex + ey * ey)
            a = c + r if d > c + r else c - r
            qx, qy = a * ex / c, a * ey / c
        else:
            theta = mp.findroot(
                lambda t: (xc + r * mp.cos(t) - x) ** 2 + (yc + r * mp.sin(t) - y) ** 2 - d**2,
                mp.mpf(theta0),
            )
            qx, qy = xc + r * mp.cos(theta) - x, yc + r * mp.sin(theta) - y
        return _mp_angle(qx, qy, yaw, d, fallback)

    return law


def _mp_span_law(table, s_star, d, fallback):
    """The exact law on the piece holding ``s_star`` (the polynomial of the road table)."""
    i = int(np.searchsorted(table.knots, s_star, side="right") - 1)
    knot, ih = mp.mpf(float(table.knots[i])), mp.mpf(float(table.inv_h[i]))
    cx = [mp.mpf(float(v)) for v in table.coef[i, :6]]
    cy = [mp.mpf(float(v)) for v in table.coef[i, 6:]]

    def point(s):
        t = (s - knot) * ih
        return sum(cx[k] * t**k for k in range(6)), sum(cy[k] * t**k for k in range(6))

    def tangent(s):
        t = (s - knot) * ih
        dx = sum(k * cx[k] * t ** (k - 1) for k in range(1, 6)) * ih
        dy = sum(k * cy[k] * t ** (k - 1) for k in range(1, 6)) * ih
        return dx, dy

    def law(x, y, yaw):
        if fallback:

            def foot(s):
                px, py = point(s)
                dx, dy = tangent(s)
                return (px - x) * dx + (py - y) * dy

            s = mp.findroot(foot, mp.mpf(s_star))
        else:
            s = mp.findroot(
                lambda s: (point(s)[0] - x) ** 2 + (point(s)[1] - y) ** 2 - d**2,
                mp.mpf(s_star),
            )
        px, py = point(s)
        return _mp_angle(px - x, py - y, yaw, d, fallback)

    return law


def _mp_hessian(law, pose):
    p = [mp.mpf(float(v)) for v in pose]
    out = []
    for a, b in PAIRS:
        order = [0, 0, 0]
        order[a] += 1
        order[b] += 1
        out.append(float(mp.diff(law, p, tuple(order))))
    return np.array(out)


def _check(law, table, pose, d, s0, expect_fb):
    a, fb, h, _ = _compiled(table, pose, d, s0)
    assert fb == expect_fb
    assert a == pytest.approx(float(law(*(mp.mpf(float(v)) for v in pose))), abs=1e-14)
    ref = _mp_hessian(law, pose)
    scale = max(1.0, float(np.max(np.abs(ref))))
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-9 * scale)
    return h


LINE_POSES = [(0.0, 0.5, 0.0), (1.0, -0.3, 0.4), (-2.0, -0.6, -1.0), (3.0, 1.0, 2.5)]


@pytest.mark.parametrize("pose", LINE_POSES)
def test_line_hessian_matches_high_precision_derivatives(pose):
    line = Line(0.5, -0.2, math.radians(20.0))
    table = build_table(line)
    s0 = kr.project(table, pose[0], pose[1], np.nan)
    _check(_mp_line_law(table.geo, 1.0, False), table, pose, 1.0, s0, False)


def test_line_hessian_on_the_fallback_branch():
    table = build_table(Line(0.0, 0.0, 0.0))
    pose = (0.0, 2.0, 0.3)  # 2 m from the road, d = 1 m: the nearest road point
    _check(_mp_line_law(table.geo, 1.0, True), table, pose, 1.0, 0.0, True)


def test_line_closed_form_in_offset_and_heading():
    """On a line the law is ``atan(-(2L/d^2)(sqrt(d^2 - e^2) sin phi + e cos phi))`` (offset
    ``e`` left positive, heading error ``phi``): its second derivatives in ``(e, phi)``, by
    hand, against the compiled Hessian (road along x, so ``e = y`` and ``phi = yaw``)."""
    table = build_table(Line(0.0, 0.0, 0.0))
    d, e, phi = 2.0, 0.7, 0.3
    _, _, h, _ = _compiled(table, (0.0, e, phi), d, 0.0)
    k = 2.0 * WHEELBASE / d**2
    r = math.sqrt(d * d - e * e)
    g = -k * (r * math.sin(phi) + e * math.cos(phi))
    g_e = -k * (-e / r * math.sin(phi) + math.cos(phi))
    g_p = -k * (r * math.cos(phi) - e * math.sin(phi))
    g_ee = -k * (-(d * d) / r**3 * math.sin(phi))
    g_ep = -k * (-e / r * math.cos(phi) - math.sin(phi))
    g_pp = k * (r * math.sin(phi) + e * math.cos(phi))
    w = 1.0 / (1.0 + g * g)
    want = [
        g_ee * w - 2 * g * g_e**2 * w * w,
        g_ep * w - 2 * g * g_e * g_p * w * w,
        g_pp * w - 2 * g * g_p**2 * w * w,
    ]
    np.testing.assert_allclose([h[3], h[4], h[5]], want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose([h[0], h[1], h[2]], 0.0, atol=1e-14)  # no dependence on x


CIRCLE_POSES = [(0.0, 0.5, 0.0), (0.3, -0.2, 0.3), (-1.0, 1.0, -0.6), (4.7, 5.3, 1.9)]


@pytest.mark.parametrize("pose", CIRCLE_POSES)
@pytest.mark.parametrize("sense", ["ccw", "cw"])
def test_circle_hessian_matches_high_precision_derivatives(pose, sense):
    circle = Circle(0.0, 5.0 if sense == "ccw" else -5.0, 5.0, sense)
    table = build_table(circle)
    pose = pose if sense == "ccw" else (pose[0], -pose[1], -pose[2])
    s0 = kr.project(table, pose[0], pose[1], np.nan)
    _, _, _, (tx, ty, _) = _compiled(table, pose, 1.5, s0)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    wx, wy = pose[0] + c * tx - s * ty, pose[1] + s * tx + c * ty
    theta0 = math.atan2(wy - table.geo[1], wx - table.geo[0])
    _check(_mp_circle_law(table.geo, 1.5, False, theta0), table, pose, 1.5, s0, False)


@pytest.mark.parametrize("pose", [(0.0, -2.0, 0.2), (0.0, 4.6, 1.0)])
def test_circle_hessian_on_the_fallback_branch(pose):
    """Outside the circle (nearest point) and near the centre with d > c + R (farthest)."""
    table = build_table(Circle(0.0, 5.0, 5.0, "ccw"))
    d = 1.0 if pose[1] < 0 else 10.0
    s0 = kr.project(table, pose[0], pose[1], np.nan)
    _check(_mp_circle_law(table.geo, d, True, 0.0), table, pose, d, s0, True)


CURVE_POSES = [(3.0, 0.3, 0.05), (8.0, -0.4, 0.2), (15.0, 0.5, -0.3), (21.0, -0.2, 0.4)]
"""(station [m], lateral offset [m], heading error [rad]): on the line, the spiral, the arc,
and on the arc with the target on the last line."""


def _road_pose(table, s, e, phi):
    px, py, tx, ty, _ = kr.frame_at(table, s)
    return (px - e * ty, py + e * tx, math.atan2(ty, tx) + phi)


@pytest.mark.parametrize("where", CURVE_POSES)
def test_curve_hessian_matches_high_precision_derivatives(where):
    road = _path_road()
    table = road.table
    pose = _road_pose(table, *where)
    s0 = kr.project(table, pose[0], pose[1], np.nan)
    _, fb, _, (_, _, model) = _compiled(table, pose, 3.0, s0)
    assert not fb
    _check(_mp_span_law(table, model[1], 3.0, False), table, pose, 3.0, s0, False)


def test_curve_hessian_on_the_fallback_branch():
    road = _path_road()
    table = road.table
    pose = (9.0, -1.5, 0.3)  # about 2 m right of the spiral, d = 1 m
    s0 = kr.project(table, pose[0], pose[1], np.nan)
    _, fb, _, (_, _, model) = _compiled(table, pose, 1.0, s0)
    assert fb
    _check(_mp_span_law(table, model[1], 1.0, True), table, pose, 1.0, s0, True)


def _pair(alpha, factor_std, method="sigma_points"):
    cov = PoseCovariance.from_std(*factor_std)
    pursuit = PurePursuit(wheelbase=WHEELBASE, lookahead_gain=1.0)
    return UnscentedPurePursuit(pursuit, cov, SigmaPoints(alpha), method)


@pytest.mark.parametrize(
    "road",
    [Line(0.0, 0.0, 0.1), Circle(0.0, 5.0, 5.0, "ccw"), Circle(0.0, -2.0, 2.0, "cw")],
    ids=["line", "circle", "tight-circle"],
)
def test_second_order_is_the_small_alpha_limit_of_utpp(road):
    """UTPP - second order = O(alpha^2) down to 1e-5; at 1e-6 the weights' amplification of
    rounding (about 1e-16 / alpha^2 rad) is the bound."""
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-0.5, 0.5, 20), rng.uniform(-0.4, 0.4, 20), rng.uniform(-0.4, 0.4, 20)]
    )
    std = (0.05, 0.1, math.radians(10.0))
    limit = _pair(1e-3, std, "second_order").steer(road, poses, 1.0).angle
    pp = PurePursuit(wheelbase=WHEELBASE, lookahead_gain=1.0).steer(road, poses, 1.0).angle
    assert np.max(np.abs(limit - pp)) > 1e-3  # the correction is not negligible here
    gaps = {}
    for alpha in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
        ut = _pair(alpha, std).steer(road, poses, 1.0).angle
        gaps[alpha] = float(np.max(np.abs(ut - limit)))
    assert gaps[1e-2] < 0.05 * gaps[1e-1]  # the O(alpha^2) term: 100x per decade
    assert gaps[1e-3] < 3e-8
    for alpha in (1e-4, 1e-5, 1e-6):
        assert gaps[alpha] < 1e-9 + 30.0 * 2.2e-16 / alpha**2


@pytest.mark.parametrize("mode", ["exact", "osculating"])
def test_second_order_on_a_curve_matches_utpp_at_small_alpha(mode):
    """On the span model (exact) and on the osculating line or circle; at 1e-4 the weights
    (1.7e7) amplify the root finder's rounding to about 1e-7 rad."""
    road = _path_road(mode)
    poses = np.array([_road_pose(road.table, *where) for where in CURVE_POSES])
    std = (0.05, 0.1, math.radians(10.0))
    limit = _pair(1e-3, std, "second_order").steer(road, poses, 3.0).angle
    pp = PurePursuit(wheelbase=WHEELBASE, lookahead_gain=1.0).steer(road, poses, 3.0).angle
    assert np.max(np.abs(limit - pp)) > 1e-3
    for alpha, tol in ((1e-2, 5e-6), (1e-3, 5e-8), (1e-4, 2e-6)):
        ut = _pair(alpha, std).steer(road, poses, 3.0).angle
        np.testing.assert_allclose(ut, limit, rtol=0, atol=tol)


def test_zero_covariance_is_pp():
    road = Circle(0.0, 5.0, 5.0, "ccw")
    poses = np.array([[0.0, 0.5, 0.0], [0.2, -0.3, 0.4]])
    so = _pair(1e-3, (0.0, 0.0, 0.0), "second_order").steer(road, poses, 1.0).angle
    pp = PurePursuit(wheelbase=WHEELBASE, lookahead_gain=1.0).steer(road, poses, 1.0).angle
    np.testing.assert_array_equal(so, pp)


def test_closed_loop_matches_utpp_at_small_alpha():
    """On the paper's circle with its noise the closed loops of the limit and of UTPP at
    alpha = 1e-3 stay within rounding-driven drift of each other."""
    base = paper_config("circle", "utpp_with_noise", runs=4)
    from utpp.sim.config import apply_overrides

    res = {}
    for method in ("sigma_points", "second_order"):
        cfg = apply_overrides(base, {"ut.method": method, "simulation.steps": 100})
        res[method] = simulate(**build_experiment(cfg).simulate_kwargs())
    gap = np.max(np.abs(res["sigma_points"].poses - res["second_order"].poses))
    assert gap < 1e-5


def test_method_key_is_validated():
    raw = {"road": {"type": "line"}, "ut": {"method": "third_order"}}
    with pytest.raises(ConfigError, match=r"\[ut\] method.*third_order"):
        build_experiment(parse_config(raw))
    with pytest.raises(ValueError, match=r"UnscentedPurePursuit\.method"):
        UnscentedPurePursuit(method="exact")
