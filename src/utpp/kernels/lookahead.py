"""The look-ahead point of pure pursuit on a road table, and the local road models of UTPP.

Road semantics of :mod:`utpp.kernels.road` (stations, projection, the extension of open
roads along their end tangents) hold here too. On top of them:

* The look-ahead point is the first intersection of the look-ahead circle with the road
  ahead of the pose's station, solved to rounding (safeguarded Newton, "rtsafe"); where the
  road is farther than ``d_l`` the target is the nearest road point (the documented
  fallback, continuous at tangency).
* A *local model* (:func:`local_model`) is chosen once per mean pose: the line, the circle,
  the osculating line or circle of the paper's reduction, or, for exact look-ahead on a
  curve, the smooth span that holds the mean pose's target, extended polynomially beyond
  its ends; together with the branch (intersection or fallback) taken at the mean. Every
  sigma point (and band edge) is evaluated on that one model, so a kink or gap of the road
  between sigma points cannot turn the unscented transform's 1e5-times weights into a
  1e5-times extrapolation. Where the road is smooth the model *is* the road: the paper's
  behaviour is unchanged.
* On a line or circle model (the paper's roads, the osculating reduction) the sigma points
  are offsets from the mean pose in the model's own frame at the mean's foot point
  (:func:`local_frame`, :func:`frame_target`): the paper's alpha multiplies each sigma
  point's rounding by about 1e5, so their geometry is built from small numbers, whatever the
  map's coordinates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import overload

from utpp.kernels.angles import floor_mod
from utpp.kernels.codes import LookaheadPoint
from utpp.kernels.jit import KERNEL
from utpp.kernels.road import (
    EPS,
    OVERLOAD,
    curve_eval,
    curve_point,
    foot_step,
    for_kind,
    piece_of,
    span_eval,
    span_point,
)

__all__ = [
    "M_CIRCLE",
    "M_LINE",
    "M_SPAN",
    "circle_target",
    "curve_exact",
    "frame_target",
    "line_target",
    "local_frame",
    "local_model",
    "model_target",
    "osculating_model",
    "plain_target",
    "span_exact",
]

# model kinds (the first entry of a local model, see local_model)
M_LINE, M_CIRCLE, M_SPAN = 0.0, 1.0, 2.0

_MARCH_STEPS = 64  # look-ahead search: samples d_l / 8 apart at most, up to 8 d_l ahead
_GUIDED = 2  # its samples placed by a Newton step (curve_exact)


# ------------------------------------------------------------------------- closed forms


@njit(**KERNEL)
def line_target(x, y, cyaw, syaw, d, x0, y0, ux, uy, fallback_branch):
    """Look-ahead point on the line through ``(x0, y0)`` along ``(ux, uy)`` in the vehicle
    frame of the pose (paper eq. 11, 17, 24-26): ``(tx, ty, fallback)``. Where ``|n| > d``
    (or when the ``fallback_branch`` is forced), the foot point ``n``."""
    c, s = cyaw, syaw
    dx, dy = x0 - x, y0 - y
    px, py = c * dx + s * dy, -s * dx + c * dy
    vx, vy = ux * c + uy * s, uy * c - ux * s
    offset = vx * py - vy * px
    disc = d * d - offset * offset
    if fallback_branch or disc < 0.0:
        return -offset * vy, offset * vx, True
    root = math.sqrt(disc)
    return -offset * vy + root * vx, offset * vx + root * vy, False


@njit(**KERNEL)
def circle_target(x, y, cyaw, syaw, d, xc, yc, r, sense, fallback_branch):
    """Look-ahead point on the circle (paper eq. 40-42, 45, without inverse trigonometry) in
    the vehicle frame: ``(tx, ty, fallback)``. The root ahead in the travel direction; where
    the circles do not meet (or with ``fallback_branch``), the road point on the line through
    the centre whose distance is closest to ``d``."""
    cy_, sy_ = cyaw, syaw
    dx, dy = xc - x, yc - y
    cx, cy = cy_ * dx + sy_ * dy, -sy_ * dx + cy_ * dy
    c = math.sqrt(cx * cx + cy * cy)  # coordinates are bounded (1e7 m): no overflow
    if c <= 1e-12 * r:
        return -(c - r), 0.0, True  # at the centre: the road point straight ahead
    ex, ey = cx / c, cy / c
    a = (c * c + d * d - r * r) / (2.0 * c)
    h2 = d * d - a * a
    if fallback_branch or h2 < 0.0:
        a = c + r if d > c + r else c - r
        return a * ex, a * ey, True
    h = math.sqrt(h2)
    return a * ex + sense * h * ey, a * ey - sense * h * ex, False


@njit(**KERNEL)
def local_frame(model, x, y):
    """The line or circle of a local model (M_LINE or M_CIRCLE, :func:`local_model`) as
    seen from ``(x, y)``: its foot point relative to ``(x, y)`` [m], its unit tangent in the
    travel direction and its signed curvature (left positive) [1/m], ``(fx, fy, tx, ty,
    kappa)``. The differences with the road's absolute coordinates are taken here, once per
    mean pose: what :func:`frame_target` computes from them involves small numbers only."""
    kind, p1, p2, p3, p4 = model[0], model[1], model[2], model[3], model[4]
    if kind == M_LINE:
        rx, ry = p1 - x, p2 - y
        along = rx * p3 + ry * p4
        return rx - along * p3, ry - along * p4, p3, p4, 0.0
    qx, qy = p1 - x, p2 - y  # to the centre
    c = math.sqrt(qx * qx + qy * qy)
    ex, ey = (qx / c, qy / c) if c > 0.0 else (1.0, 0.0)
    r, sense = p3, p4
    nx, ny = sense * ex, sense * ey  # the left normal: to the centre on a left turn
    return ex * (c - r), ey * (c - r), ny, -nx, sense / r


@njit(**KERNEL)
def frame_target(fx, fy, tx, ty, kappa, ox, oy, cyaw, syaw, d, fallback_branch):
    """Look-ahead point of a pose, in its vehicle frame, on the line or circle through the
    foot point ``(fx, fy)`` with unit tangent ``(tx, ty)`` and signed curvature ``kappa``
    [1/m] (:func:`local_frame`; ``kappa = 0``: a line): ``(tx, ty, fallback)``. The pose is
    at ``(ox, oy)`` from the frame's origin with heading ``(cos, sin) = (cyaw, syaw)``.

    The same intersection as :func:`line_target` (paper eq. 24-26) and
    :func:`circle_target` (eq. 40-42), in the road's frame at the foot point, with the
    pose's offset ``w = (a, b)`` from it (along the tangent and the left normal ``n``):
    the road circle's centre is ``n / kappa`` there, so with ``g = |n - kappa w|`` the
    look-ahead circle's chord midpoint lies ``m / (2 g)``, ``m = kappa (|w|^2 + d^2) - 2b``,
    along ``u = (n - kappa w) / g``, and the target ``h = sqrt(d^2 - (m / 2g)^2)`` ahead of it
    (``R^2 - c^2`` is never formed, which cancels for large radii). Where the circles do
    not meet (or with ``fallback_branch``), the road point on the line through the centre,
    ``(kappa |w|^2 - 2b) / (g + 1)`` along ``u`` (the foot point for a line), or the far
    point ``(g + 1) / kappa`` when ``d`` reaches past it. Every sigma point of UTPP is one
    offset ``(ox, oy)`` of the mean pose: small numbers, whatever the road's coordinates.
    """
    wx, wy = ox - fx, oy - fy
    wa = wx * tx + wy * ty
    wb = wy * tx - wx * ty
    k = kappa
    ua, ub = -k * wa, 1.0 - k * wb  # n - kappa w in (t, n)
    g = math.sqrt(ua * ua + ub * ub)
    if g <= 1e-12:  # at the circle's centre: the road point straight ahead
        return (1.0 - g) / abs(k), 0.0, True
    ua, ub = ua / g, ub / g
    w2 = wa * wa + wb * wb
    half = (k * (w2 + d * d) - 2.0 * wb) / (2.0 * g)
    h2 = d * d - half * half
    if fallback_branch or h2 < 0.0:
        far = d * abs(k) > g + 1.0  # past the far side of a small circle
        along = (g + 1.0) / k if far else (k * w2 - 2.0 * wb) / (g + 1.0)
        ta, tb, fb = along * ua, along * ub, True
    else:
        h = math.sqrt(h2)
        ta, tb, fb = half * ua + h * ub, half * ub - h * ua, False
    qx, qy = ta * tx - tb * ty, ta * ty + tb * tx  # world axes
    return cyaw * qx + syaw * qy, cyaw * qy - syaw * qx, fb


# ------------------------------------------------------------------------- curves, exact


@njit(**KERNEL, inline="always")
def _excess(tab, s, x, y, d, lo, hi):
    """``h = |c(s) - (x, y)|^2 - d^2``, its derivative ``h' = 2 (c - x) . c'`` and the point
    and first derivative of the road at ``s``: ``(h, h', px, py, dx, dy)`` (the whole curve
    when ``lo < 0``, else the span ``lo..hi``)."""
    if lo < 0:
        px, py, dx, dy = curve_point(tab, s)
    else:
        px, py, dx, dy = span_point(tab, s, lo, hi)
    rx, ry = px - x, py - y
    return rx * rx + ry * ry - d * d, 2.0 * (rx * dx + ry * dy), px, py, dx, dy


@njit(**KERNEL, inline="always")
def _point(tab, s, lo, hi):
    if lo < 0:
        return curve_point(tab, s)
    return span_point(tab, s, lo, hi)


@njit(**KERNEL)
def _rtsafe(tab, a, b, s, h, slope, px, py, dx, dy, x, y, d, lo, hi):
    """Root of ``h(s) = |c(s) - (x, y)|^2 - d^2`` in ``[a, b]`` (``h <= 0`` at a, ``>= 0`` at
    b) from the first guess ``s``, whose :func:`_excess` values ``h, slope, px, py, dx, dy``
    the caller has already evaluated: Newton steps safeguarded by bisection (Press et al.,
    Numerical Recipes, section 9.4), converged to rounding (the step below 4 ulp of the
    station). Returns ``(root, qx, qy, qdx, qdy)``, the root, the road point there and the
    road's first derivative (evaluated at the root, except on the polishing exit below).

    Where the last Newton step is below that tolerance, the root is ``r = s - h / h'`` and
    its point is evaluated there. The first-order Taylor value ``c(s) + c'(s) (r - s)`` from
    the evaluation at ``s`` would save that evaluation, and its remainder is far below the
    coordinates' rounding, but it is not the same double: UTPP's weights (about 1.7e5 at
    alpha = 1e-3) turned those last bits of its sigma points' targets into steering
    differences of up to 1.7e-9 rad from the closed form on a straight road, and into
    differences between two paths to the same target. An exact zero returns the point at
    ``s``; a bracket or step below the tolerance ends with one more Newton step from the last
    point, kept in the bracket, whose point is still that first-order value (a rare exit: it
    is not yet evaluated at the root) and whose derivative is the last evaluation's."""
    step_old = b - a
    step = step_old
    for it in range(200):
        if it > 0:
            h, slope, px, py, dx, dy = _excess(tab, s, x, y, d, lo, hi)
        if h == 0.0:
            return s, px, py, dx, dy
        if h < 0.0:
            a = s
        else:
            b = s
        tol = 4.0 * EPS * max(abs(s), 1.0, abs(x) + abs(y))
        newton = h / slope if slope != 0.0 else np.inf
        target = s - newton
        if math.isfinite(newton) and abs(newton) <= tol:
            qx, qy, qdx, qdy = _point(tab, target, lo, hi)
            return target, qx, qy, qdx, qdy
        if (
            (not math.isfinite(target))
            or target <= a
            or target >= b
            or (abs(2.0 * newton) > abs(step_old))
        ):
            half = 0.5 * (b - a)
            new_step = s - (a + half)
        else:
            new_step = newton
        step_old = step
        step = new_step
        s = s - new_step
        if abs(new_step) <= tol or (b - a) <= tol:
            break
    # the bracket or the step is below the tolerance, the root within it of s: one Newton step
    # from s, kept in the bracket, polishes it to rounding (a bracket narrower than the
    # tolerance would otherwise leave the root up to half its width off)
    h, slope, px, py, dx, dy = _excess(tab, s, x, y, d, lo, hi)
    if h != 0.0 and slope != 0.0:
        newton = h / slope
        if a <= s - newton <= b:
            return s - newton, px - newton * dx, py - newton * dy, dx, dy
    return s, px, py, dx, dy


@njit(**KERNEL, inline="always")
def _to_vehicle(px, py, x, y, c, s):
    dx, dy = px - x, py - y
    return c * dx + s * dy, -s * dx + c * dy


@njit(**KERNEL, inline="always")
def _line_crossing(h0, slope0, dx, dy):
    """Station offset ``t > 0`` [m] at which the tangent line ``c(s0) + c'(s0) t`` of the road
    at ``s0`` meets the look-ahead circle, from ``h0 = |c(s0) - x|^2 - d^2 < 0`` and
    ``slope0 = 2 (c(s0) - x) . c'(s0)``: the positive root of ``|c'|^2 t^2 + slope0 t + h0``
    (its roots have the product ``h0 / |c'|^2 < 0``), in the form without cancellation;
    ``inf`` where ``c'(s0) = 0``."""
    vv = dx * dx + dy * dy
    if not vv > 0.0:
        return np.inf
    q = 0.5 * slope0
    root = math.sqrt(q * q - vv * h0)
    if q > 0.0:
        return -h0 / (q + root)
    return (root - q) / vv


@njit(**KERNEL, inline="always")
def _first_guess(rx, ry, dx, dy, ddx, ddy, h0, slope0, d):
    """Station offset [m] of the look-ahead point past ``s0`` on the road's second-order
    Taylor model ``m(t) = r + c' t + c'' t^2 / 2`` at ``s0`` (``r = c(s0) - x``): one Newton
    step on ``|m(t)|^2 - d^2`` from the tangent line's crossing (:func:`_line_crossing`).
    A first guess only: any value is safe (:func:`curve_exact` clips it into its window);
    ``inf`` where there is none."""
    t = _line_crossing(h0, slope0, dx, dy)
    if not math.isfinite(t):
        return t
    mx, my = rx + t * (dx + 0.5 * t * ddx), ry + t * (dy + 0.5 * t * ddy)
    wx, wy = dx + t * ddx, dy + t * ddy
    dh = 2.0 * (mx * wx + my * wy)
    if dh > 0.0:
        t2 = t - (mx * mx + my * my - d * d) / dh
        if t2 > 0.0:
            return t2
    return t


@njit(**KERNEL)
def curve_exact(tab, x, y, cyaw, syaw, d, s0):
    """Exact look-ahead on a CURVE from the pose's station ``s0``:
    ``(tx, ty, fallback, s_target)`` with the target in the vehicle frame.

    The first crossing of ``|c(s) - x| = d`` ahead of ``s0``, solved by :func:`_rtsafe` in
    the first bracket of a search of samples of ``h(s) = |c(s) - x|^2 - d^2``; where the road
    at ``s0`` is already farther than ``d``, the nearest road point (fallback); where no
    crossing is found up to ``8 d`` past the search's start (only on a loop smaller than
    that), the sample whose distance is closest to ``d``.

    Why no earlier crossing is skipped. No road point is farther than ``e + v_max t`` from
    ``x`` at ``t`` metres of station past a point at distance ``e`` (``v_max`` =
    ``tab.speed_max`` bounds ``|c'|``): past a sample with ``h < 0``, the next
    ``L = (d - e) / v_max`` metres hold no crossing (``h <= 0``). The search starts where the
    circle can first be reached, ``start = s0 + L(s0)``, and places every sample at most
    ``d / 8`` past the stretch so proven free of crossings: the first in
    ``[start, start + d / 8]``, each next one in ``[s + L(s), s + L(s) + d / 8]`` of the
    last sample ``s``, up to ``start + 8 d``. Every stretch not proven free is thus at most
    ``d / 8`` long and sampled at its end, the guarantee of a march of fixed ``d / 8`` steps
    from ``start``. The bracket of the root runs from the last sample with ``h < 0`` (or from
    ``start``, where ``h <= 0``) to the first with ``h >= 0``; the crossings it can hold lie
    in its unproven part, at most ``d / 8`` long like the march's bracket. An earlier
    crossing can be missed only where the road enters and leaves the circle within one such
    stretch between two samples, as with the march.

    Where in those windows the samples go (the cost, not the result). The first sample is
    where the road's second-order Taylor model at ``s0`` meets the circle
    (:func:`_first_guess`: exact on a straight road; off by the model's error, of order
    ``|c'''| d^3 / 6`` across the road, on a curve), the next two a Newton step ``-h / h'``
    ahead of the last sample (from below on a convex ``h``, ``h'' = 2 (|c'|^2 + (c - x) . c'')
    > 0`` where ``|c - x| |c''| < |c'|^2``, e.g. on a road whose radius of curvature exceeds
    ``d``, Newton overshoots the root: ``h >= 0`` there), each clipped into its window; then
    steps of ``d / 8`` past ``s + L(s)``. The root is solved from the bracket's end with
    ``h >= 0`` (its value and slope are known: no evaluation is spent on a first guess), and
    its point is evaluated at the root (:func:`_rtsafe`). On curves.xodr's lane -1 (``d = 5``
    m) a call evaluates the road about 6.4 times, against 8.6 for the march with a
    regula-falsi guess.
    """
    fb, st, px, py, _, _ = _curve_solve(tab, x, y, d, s0)
    tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
    return tx, ty, fb, st


@njit(**KERNEL, inline="always")
def _curve_solve(tab, x, y, d, s0):
    """The search of :func:`curve_exact` in world coordinates: ``(fallback, s_target, px,
    py, dx, dy)``, the target's station, point and the road's first derivative there."""
    px, py, dx, dy, ddx, ddy = curve_eval(tab, s0)
    rx, ry = px - x, py - y  # _excess at s0, with the second derivative for the first guess
    h0, slope0 = rx * rx + ry * ry - d * d, 2.0 * (rx * dx + ry * dy)
    if h0 >= 0.0:
        return True, s0, px, py, dx, dy
    v_max = tab.speed_max
    e0 = math.sqrt(max(h0 + d * d, 0.0))
    start = s0 + (d - e0) / v_max
    step = d / 8.0
    end = start + _MARCH_STEPS * step  # the search's range, 8 d
    t = _first_guess(rx, ry, dx, dy, ddx, ddy, h0, slope0, d)
    s = min(max(s0 + t, start), start + step) if math.isfinite(t) else start + step
    a = start  # proven h <= 0 up to here
    best_s, best_gap = s0, abs(h0)
    for j in range(_MARCH_STEPS + _GUIDED + 1):
        h, slope, px, py, dx, dy = _excess(tab, s, x, y, d, -1, -1)
        if h >= 0.0:
            root, px, py, dx, dy = _rtsafe(tab, a, s, s, h, slope, px, py, dx, dy, x, y, d, -1, -1)
            return False, root, px, py, dx, dy
        if abs(h) < best_gap:
            best_s, best_gap = s, abs(h)
        if s >= end:
            break
        a = s
        free = (d - math.sqrt(max(h + d * d, 0.0))) / v_max  # L(s): no crossing before s + free
        ahead = free + step
        if j < _GUIDED and slope > 0.0:
            ahead = min(max(-h / slope, free), ahead)
        s = min(s + ahead, end)
    px, py, dx, dy = _point(tab, best_s, -1, -1)
    return True, best_s, px, py, dx, dy


@njit(**KERNEL)
def _span_foot(tab, x, y, s, lo, hi):
    """Nearest point of the span model to ``(x, y)`` by Newton iterations from ``s``."""
    for _ in range(30):
        px, py, dx, dy, ddx, ddy = span_eval(tab, s, lo, hi)
        step = foot_step(x, y, px, py, dx, dy, ddx, ddy)
        s += step
        if abs(step) <= 4.0 * EPS * max(abs(s), 1.0, abs(x) + abs(y)):
            break
    return s


@njit(**KERNEL)
def span_exact(
    tab, x, y, cyaw, syaw, d, s_star, lo, hi, s_foot, fallback_branch, px_star, py_star,
    dx_star, dy_star,
):  # fmt: skip
    """The look-ahead point of a pose on the span model ``lo..hi`` (the local model of a
    mean pose whose target is at ``s_star`` and whose nearest road point is at ``s_foot``);
    ``(px_star, py_star)`` and ``(dx_star, dy_star)`` are the road's point and first
    derivative at ``s_star``, as the mean pose's solve found them.

    With ``fallback_branch`` the target is the nearest point of the model; otherwise the root
    of ``|c(s) - x| = d`` next to ``s_star``, bracketed by steps growing from ``d / 64``.
    The first Newton step starts from the mean's values at ``s_star``, not from a new
    evaluation: the span model is the road there (the mean's target lies on the span's
    pieces, :func:`local_model`), so they are what :func:`_excess` would give, to the
    rounding of the mean's point (:func:`_rtsafe`), and they serve only as Newton's start
    and the side of ``s_star`` to search (a root within rounding of ``s_star`` is found from
    either side). Where Newton's last step is below the tolerance, the target point is
    evaluated at the root, as in :func:`_rtsafe`.
    """
    if fallback_branch:
        s = _span_foot(tab, x, y, s_foot, lo, hi)
        px, py, _, _ = _point(tab, s, lo, hi)
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, True
    rx, ry = px_star - x, py_star - y  # _excess at s_star, from the mean's point
    h, slope_star = rx * rx + ry * ry - d * d, 2.0 * (rx * dx_star + ry * dy_star)
    if h == 0.0:
        tx, ty = _to_vehicle(px_star, py_star, x, y, cyaw, syaw)
        return tx, ty, False
    # Newton from s_star: a sigma point near the mean converges in two or three steps; the
    # bracketed search below is the safeguard
    sn, hn, slope = s_star, h, slope_star
    px, py, dx, dy = px_star, py_star, dx_star, dy_star
    for it in range(4):
        if it > 0:  # the first step's value and slope are those at s_star, above
            hn, slope, px, py, dx, dy = _excess(tab, sn, x, y, d, lo, hi)
        if slope <= 0.0:
            break
        newton = hn / slope
        sn -= newton
        if abs(newton) <= 4.0 * EPS * max(abs(sn), 1.0, abs(x) + abs(y)):
            if abs(sn - s_star) <= d / 8.0:
                qx, qy, _, _ = _point(tab, sn, lo, hi)  # evaluated: see _rtsafe
                tx, ty = _to_vehicle(qx, qy, x, y, cyaw, syaw)
                return tx, ty, False
            break
    step = d / 64.0
    found = False
    # the bracket's end next to s_star and its values: the first guess of _rtsafe
    g, hg, slope_g = s_star, h, slope_star
    px, py, dx, dy = px_star, py_star, dx_star, dy_star
    if h < 0.0:
        a = s_star
        for _ in range(40):
            b = a + step
            hb, _, _, _, _, _ = _excess(tab, b, x, y, d, lo, hi)
            if hb >= 0.0:
                found = True
                break
            a = b
            step *= 2.0
    else:
        b = s_star
        for _ in range(40):
            a = b - step
            ha, slope_a, pxa, pya, dxa, dya = _excess(tab, a, x, y, d, lo, hi)
            if ha < 0.0:
                found = True
                break
            b = a
            g, hg, slope_g = a, ha, slope_a
            px, py, dx, dy = pxa, pya, dxa, dya
            step *= 2.0
    if not found:
        s = _span_foot(tab, x, y, s_foot, lo, hi)
        px, py, _, _ = _point(tab, s, lo, hi)
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, True
    # Newton from the end of the bracket next to s_star: a few steps for nearby sigma points
    _, qx, qy, _, _ = _rtsafe(tab, a, b, g, hg, slope_g, px, py, dx, dy, x, y, d, lo, hi)
    tx, ty = _to_vehicle(qx, qy, x, y, cyaw, syaw)
    return tx, ty, False


# ------------------------------------------------------------------------- osculating


@njit(**KERNEL, inline="always")
def _wp_s(tab, j):
    return tab.data[tab.o_wp_s + j]


@njit(**KERNEL)
def _first_at_or_above(tab, st):
    """``np.searchsorted(wp_s, st)``: the first waypoint index with station >= ``st``."""
    lo, hi = 0, tab.m
    while lo < hi:
        mid = (lo + hi) // 2
        if _wp_s(tab, mid) < st:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(**KERNEL)
def _waypoint_near(tab, station):
    """Index of the waypoint nearest to ``station`` (interior ones on open roads)."""
    n = tab.m
    if tab.closed:
        st = floor_mod(station, tab.length)
        j = _first_at_or_above(tab, st)
        if j < 1:
            j = 1
        if j > n:
            j = n
        upper = tab.length if j == n else _wp_s(tab, j)
        if st - _wp_s(tab, j - 1) <= upper - st:
            return j - 1
        return j % n
    st = min(max(station, 0.0), tab.length)
    j = _first_at_or_above(tab, st)
    if j < 1:
        j = 1
    if j > n - 1:
        j = n - 1
    i = j - 1 if st - _wp_s(tab, j - 1) <= _wp_s(tab, j) - st else j
    return min(max(i, 1), n - 2)


@njit(**KERNEL)
def osculating_model(tab, d, anchor):
    """The paper's reduction at ``anchor + d``: the Menger line or circle through the
    waypoint nearest to that station and its neighbours, as ``(kind, p1, p2, p3, p4)``: a
    line ``(M_LINE, x0, y0, ux, uy)`` or a circle ``(M_CIRCLE, xc, yc, R, sense)``."""
    n = tab.m
    i = _waypoint_near(tab, anchor + d)
    w, o = tab.data, tab.o_wp_xy
    ax, ay = w[o + 2 * ((i - 1) % n)], w[o + 2 * ((i - 1) % n) + 1]
    bx, by = w[o + 2 * i], w[o + 2 * i + 1]
    cx, cy = w[o + 2 * ((i + 1) % n)], w[o + 2 * ((i + 1) % n) + 1]
    abx, aby, bcx, bcy, cax, cay = bx - ax, by - ay, cx - bx, cy - by, ax - cx, ay - cy
    cross = abx * bcy - aby * bcx
    norms = math.hypot(abx, aby) * math.hypot(bcx, bcy) * math.hypot(cax, cay)
    kappa = 2.0 * cross / norms
    if abs(kappa) < tab.straight:
        chx, chy = cx - ax, cy - ay
        norm = math.hypot(chx, chy)
        return M_LINE, bx, by, chx / norm, chy / norm
    ux, uy, vx, vy = ax - bx, ay - by, cx - bx, cy - by
    den = 2.0 * (ux * vy - uy * vx)
    uu, vv = ux * ux + uy * uy, vx * vx + vy * vy
    ox = (vy * uu - uy * vv) / den
    oy = (ux * vv - vx * uu) / den
    return M_CIRCLE, bx + ox, by + oy, math.sqrt(ox * ox + oy * oy), 1.0 if kappa > 0.0 else -1.0


# ------------------------------------------------------------------------- public kernels


@njit(**KERNEL)
def plain_target(tab, x, y, yaw, d, s0):
    """Look-ahead point of one pose with station ``s0`` on the road itself:
    ``(tx, ty, fallback, s_target)`` (vehicle frame, [m])."""
    return _plain_for(tab, x, y, yaw, d, s0)


@njit(**KERNEL, inline="always")
def _line_plain(tab, x, y, yaw, d, s0):
    g = tab.data
    tx, ty, fb = line_target(x, y, math.cos(yaw), math.sin(yaw), d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, s0


@njit(**KERNEL, inline="always")
def _circle_plain(tab, x, y, yaw, d, s0):
    g = tab.data
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    tx, ty, fb = circle_target(x, y, cyaw, syaw, d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, s0


@njit(**KERNEL, inline="always")
def _osculating_target(tab, x, y, cyaw, syaw, d, s0):
    """The look-ahead point on the osculating line or circle at ``s0`` (``mode =
    "osculating"``) and that model: ``(tx, ty, fallback, kind, p1, p2, p3, p4)``."""
    kind, p1, p2, p3, p4 = osculating_model(tab, d, s0)
    if kind == M_LINE:
        tx, ty, fb = line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
    else:
        tx, ty, fb = circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
    return tx, ty, fb, kind, p1, p2, p3, p4


@njit(**KERNEL, inline="always")
def _curve_plain(tab, x, y, yaw, d, s0):
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    if tab.mode == LookaheadPoint.OSCULATING:
        tx, ty, fb, _, _, _, _, _ = _osculating_target(tab, x, y, cyaw, syaw, d, s0)
        return tx, ty, fb, s0
    return curve_exact(tab, x, y, cyaw, syaw, d, s0)


def _plain_for(tab, x, y, yaw, d, s0):
    """:func:`plain_target` of the table's kind (compiled code only)."""
    raise TypeError("_plain_for is resolved by numba")


@overload(_plain_for, jit_options=OVERLOAD)
def _plain_overload(tab, x, y, yaw, d, s0):
    return for_kind(tab, _line_plain, _circle_plain, _curve_plain)


@njit(**KERNEL)
def local_model(tab, x, y, yaw, d, s0):
    """Choose the local road model of a mean pose (module docstring): returns the mean
    pose's own target and the model, ``(tx, ty, fallback, model)`` with ``model`` the tuple
    ``(kind, p1, p2, p3, p4, branch, q1, q2, q3, q4)``: kind M_LINE with ``(x0, y0, ux,
    uy)``, M_CIRCLE with ``(xc, yc, R, sense)`` or M_SPAN with ``(s_target, lo, hi,
    s_foot)``; ``branch`` 1.0 on the fallback branch; for M_SPAN, ``(q1, q2)`` and
    ``(q3, q4)`` the road's point and first derivative at ``s_target`` (the first Newton step
    of every sigma point, :func:`span_exact`), zeros otherwise. A tuple, not an array: no
    allocation per call. A line's model is always the line, a circle's the circle.
    """
    return _model_for(tab, x, y, yaw, d, s0)


@njit(**KERNEL, inline="always")
def _line_model(tab, x, y, yaw, d, s0):
    g = tab.data
    tx, ty, fb = line_target(x, y, math.cos(yaw), math.sin(yaw), d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, (M_LINE, g[0], g[1], g[2], g[3], 1.0 if fb else 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(**KERNEL, inline="always")
def _circle_model(tab, x, y, yaw, d, s0):
    g = tab.data
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    tx, ty, fb = circle_target(x, y, cyaw, syaw, d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, (M_CIRCLE, g[0], g[1], g[2], g[3], 1.0 if fb else 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(**KERNEL, inline="always")
def _curve_model(tab, x, y, yaw, d, s0):
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    if tab.mode == LookaheadPoint.OSCULATING:
        tx, ty, fb, kind, p1, p2, p3, p4 = _osculating_target(tab, x, y, cyaw, syaw, d, s0)
        q1 = q2 = q3 = q4 = 0.0
    else:
        fb, st, q1, q2, q3, q4 = _curve_solve(tab, x, y, d, s0)
        tx, ty = _to_vehicle(q1, q2, x, y, cyaw, syaw)
        if tab.closed:
            st = floor_mod(st, tab.length)
        i = piece_of(tab, min(max(st, 0.0), tab.length))
        s_foot = s0
        if tab.closed:  # unwrap the foot station next to the target
            s_foot = st - floor_mod(st - s0, tab.length)
        kind, p1 = M_SPAN, st
        p2, p3, p4 = tab.data[tab.o_span_lo + i], tab.data[tab.o_span_hi + i], s_foot
    return tx, ty, fb, (kind, p1, p2, p3, p4, 1.0 if fb else 0.0, q1, q2, q3, q4)


def _model_for(tab, x, y, yaw, d, s0):
    """:func:`local_model` of the table's kind (compiled code only)."""
    raise TypeError("_model_for is resolved by numba")


@overload(_model_for, jit_options=OVERLOAD)
def _model_overload(tab, x, y, yaw, d, s0):
    return for_kind(tab, _line_model, _circle_model, _curve_model)


@njit(**KERNEL)
def model_target(tab, model, x, y, cyaw, syaw, d):
    """Look-ahead point ``(tx, ty, fallback)`` of a pose near the mean pose that chose
    ``model`` (:func:`local_model`), evaluated on that model and branch; the pose's yaw is
    given by its cosine and sine."""
    return _model_target_for(tab, model, x, y, cyaw, syaw, d)


@njit(**KERNEL, inline="always")
def _line_model_target(tab, model, x, y, cyaw, syaw, d):
    _, p1, p2, p3, p4, b, _, _, _, _ = model
    return line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, b != 0.0)


@njit(**KERNEL, inline="always")
def _circle_model_target(tab, model, x, y, cyaw, syaw, d):
    _, p1, p2, p3, p4, b, _, _, _, _ = model
    return circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, b != 0.0)


@njit(**KERNEL, inline="always")
def _curve_model_target(tab, model, x, y, cyaw, syaw, d):
    kind, p1, p2, p3, p4, b, q1, q2, q3, q4 = model
    branch = b != 0.0
    if kind == M_LINE:
        return line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, branch)
    if kind == M_CIRCLE:
        return circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, branch)
    return span_exact(tab, x, y, cyaw, syaw, d, p1, int(p2), int(p3), p4, branch, q1, q2, q3, q4)


def _model_target_for(tab, model, x, y, cyaw, syaw, d):
    """:func:`model_target` of the table's kind (compiled code only)."""
    raise TypeError("_model_target_for is resolved by numba")


@overload(_model_target_for, jit_options=OVERLOAD)
def _model_target_overload(tab, model, x, y, cyaw, syaw, d):
    return for_kind(tab, _line_model_target, _circle_model_target, _curve_model_target)
