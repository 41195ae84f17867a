"""UTPP's rounding where the paper's alpha amplifies it: far from the origin, on large circles.

With alpha = 1e-3 the sigma points' weights are about 1.7e5, and the sigma points lie within
about 2e-4 m and 3e-4 rad of the mean pose: each sigma point's rounding is multiplied by the
weights. The kernels therefore take the road's absolute coordinates once per mean pose and
put the sigma offsets on small numbers (:func:`utpp.kernels.lookahead.local_frame`,
:func:`utpp.kernels.lookahead.frame_target`). Checked against an exact computation (mpmath, 50
digits, the paper's eq. 3-5 with the circle-circle intersection) and by moving the whole
scene by up to 100 km.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from utpp import Circle, PoseCovariance, PurePursuit, SigmaPoints, UnscentedPurePursuit
from utpp.roads import Line

WHEELBASE = 1.0
SPEED = 1.0  # look-ahead d = K_d v = 1 m
STD = (0.0, 0.1, math.radians(10.0))  # the paper's covariance
ALPHA = 1e-3


def _utpp():
    cov = PoseCovariance.from_std(*STD)
    return UnscentedPurePursuit(PurePursuit(wheelbase=WHEELBASE, lookahead_gain=1.0), cov,
                                SigmaPoints(ALPHA))  # fmt: skip


def _scene(kind: str, shift: float):
    """A road and poses near it, the whole scene moved by ``shift`` [m] in x and y."""
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-0.3, 0.3, 12), rng.uniform(-0.3, 0.3, 12), rng.uniform(-0.4, 0.4, 12)]
    )
    if kind == "line":
        heading = 0.3
        poses[:, 2] += heading
        road = Line(shift, shift, heading)
    else:
        radius = {"circle50": 50.0, "circle5k": 5000.0}[kind]
        road = Circle(shift, shift + radius, radius, "ccw")  # through (shift, shift), heading 0
    poses[:, :2] += shift
    return road, poses


def _exact_target(road, x, y, yaw, d):
    """The look-ahead point ahead on the road, in the vehicle frame, to 50 digits."""
    if isinstance(road, Line):
        ux, uy = mp.cos(road.heading), mp.sin(road.heading)
        rx, ry = mp.mpf(road.x0) - x, mp.mpf(road.y0) - y
        along = rx * ux + ry * uy
        off2 = rx * rx + ry * ry - along * along
        t = -along + mp.sqrt(d * d - off2)  # the larger root: ahead
        px, py = rx + t * ux, ry + t * uy
    else:
        cx, cy, r = mp.mpf(road.xc), mp.mpf(road.yc), mp.mpf(road.radius)
        qx, qy = cx - x, cy - y
        c = mp.sqrt(qx * qx + qy * qy)
        a = (c * c + d * d - r * r) / (2 * c)
        h = mp.sqrt(d * d - a * a)
        ex, ey = qx / c, qy / c
        cands = [(a * ex + s * h * ey, a * ey - s * h * ex) for s in (1, -1)]
        # ahead on a ccw circle: the smaller counter-clockwise turn from the foot point
        foot = mp.atan2(-qy, -qx)

        def turn(p):
            return (mp.atan2(p[1] - qy, p[0] - qx) - foot) % (2 * mp.pi)

        px, py = min(cands, key=turn)
    c, s = mp.cos(yaw), mp.sin(yaw)
    return c * px + s * py, -s * px + c * py


def _exact_utpp(road, pose):
    """The paper's UT mean (eq. 3-5) of the pure-pursuit angles of the 7 sigma points."""
    with mp.workdps(50):
        n, kappa, beta = 3, 0.0, 2.0
        lam = mp.mpf(ALPHA) ** 2 * (n + kappa) - n
        # the covariance is diagonal: its Cholesky factor is the diagonal of the deviations
        root = mp.diag([mp.sqrt(n + lam) * mp.mpf(s) for s in STD])
        x0 = [mp.mpf(v) for v in pose]
        points = [x0]
        for j in range(n):
            for sign in (1, -1):
                points.append([x0[i] + sign * root[i, j] for i in range(n)])
        d = mp.mpf(SPEED) * 1  # K_d v
        angles = []
        for px, py, pyaw in points:
            _, ty = _exact_target(road, px, py, pyaw, d)
            angles.append(mp.atan(2 * WHEELBASE * ty / (d * d)))
        w0, wi = lam / (n + lam), 1 / (2 * (n + lam))
        del beta  # the covariance weight, not the mean's
        return float(w0 * angles[0] + wi * sum(angles[1:]))


@pytest.mark.parametrize("kind", ["line", "circle50", "circle5k"])
def test_utpp_is_exact_near_the_origin_and_far_from_it(kind):
    ut = _utpp()
    for shift in (0.0, 1e5):
        road, poses = _scene(kind, shift)
        got = ut.steer(road, poses, SPEED).angle
        want = [_exact_utpp(road, p) for p in poses[:4]]
        np.testing.assert_allclose(got[:4], want, rtol=0, atol=2e-10)


@pytest.mark.parametrize("kind", ["line", "circle50", "circle5k"])
@pytest.mark.parametrize("shift", [1e3, 1e4, 1e5])
def test_moving_the_scene_moves_nothing(kind, shift):
    """The bar: within 1e-9 rad of the unmoved scene."""
    ut = _utpp()
    road0, poses0 = _scene(kind, 0.0)
    road, poses = _scene(kind, shift)
    base = ut.steer(road0, poses0, SPEED).angle
    moved = ut.steer(road, poses, SPEED).angle
    assert np.max(np.abs(moved - base)) <= 1e-9
