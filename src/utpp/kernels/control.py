"""Steering laws as compiled scalar code: PP, UTPP (and its second-order limit), MC-PP, CI-PP
and Stanley.

A controller is a flat parameter vector (each class's ``pack``, collected by
:func:`utpp.controllers.compiled.controller_vector`; the layout is the ``C_*`` slots of
:mod:`utpp.kernels.codes`, the law its :class:`~utpp.kernels.codes.ControlLaw`), so one
compiled loop serves every controller. Each law takes one rear-axle pose ``(x, y, yaw)``
[m, m, rad], its road station ``s0`` [m] (:func:`utpp.kernels.road.project`), the speed
[m/s] for the look-ahead law and a lower-triangular covariance factor ``S`` (3, 3) of the
pose (``P = S S^T``), and returns the limited steering angle [rad] and the fallback flag.
"""

from __future__ import annotations

import math

from numba import njit

from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import (
    C_ADAPTIVE,
    C_DMAX,
    C_DMIN,
    C_GAIN,
    C_KE,
    C_KKAPPA,
    C_KSIGMA,
    C_LIMIT,
    C_QUANTILE,
    C_SAMPLES,
    C_SIZE,
    C_ST_GAIN,
    C_ST_SOFT,
    C_TYPE,
    C_UT_SCALE,
    C_WHEELBASE,
    ControlLaw,
    RoadKind,
)
from utpp.kernels.jit import KERNEL
from utpp.kernels.lookahead import (
    M_CIRCLE,
    M_LINE,
    M_SPAN,
    frame_target,
    local_frame,
    local_model,
    model_target,
    plain_target,
)
from utpp.kernels.road import frame_at, lateral_at, piece_of, project, span_eval
from utpp.kernels.tracking import lqr_angle, rear_wheel_angle

# the layout and the law codes are re-exported for the callers of these kernels
__all__ = [
    "C_ADAPTIVE",
    "C_DMAX",
    "C_DMIN",
    "C_GAIN",
    "C_KE",
    "C_KKAPPA",
    "C_KSIGMA",
    "C_LIMIT",
    "C_QUANTILE",
    "C_SAMPLES",
    "C_SIZE",
    "C_ST_GAIN",
    "C_ST_SOFT",
    "C_TYPE",
    "C_UT_SCALE",
    "C_WHEELBASE",
    "ControlLaw",
    "lookahead_distance",
    "steer",
    "steer_law",
]


@njit(**KERNEL)
def lookahead_distance(tab, ctrl, x, y, s0, speed, factor, has_factor):
    """``d_l`` [m]: the paper's ``min(max(K_d v, d_min), d_max)`` (eq. 22), or the adaptive
    law ``clip(K_d v + k_e |e| + k_sigma sigma_lat + k_kappa |kappa|, d_min, d_max)`` with
    ``e`` and ``kappa`` at the pose's station and ``sigma_lat = |S_xy^T n|`` (0 without a
    factor)."""
    base = ctrl[C_GAIN] * speed
    if ctrl[C_ADAPTIVE] == 0.0:
        return min(max(base, ctrl[C_DMIN]), ctrl[C_DMAX])
    px, py, tx, ty, kappa = frame_at(tab, s0)
    d = base
    if ctrl[C_KE] != 0.0:
        d += ctrl[C_KE] * abs(tx * (y - py) - ty * (x - px))
    if ctrl[C_KSIGMA] != 0.0 and has_factor:
        nx, ny = -ty, tx
        acc = 0.0
        for j in range(3):
            v = factor[0, j] * nx + factor[1, j] * ny
            acc += v * v
        d += ctrl[C_KSIGMA] * math.sqrt(acc)
    if ctrl[C_KKAPPA] != 0.0:
        d += ctrl[C_KKAPPA] * abs(kappa)
    return min(max(d, ctrl[C_DMIN]), ctrl[C_DMAX])


@njit(**KERNEL)
def pursuit_angle(tx, ty, fallback, d, wheelbase):
    """``arctan(2 L_V y_e / d_l^2)`` (paper eq. 18-23); with the fallback target, ``d_l^2``
    is its squared distance ``|q|^2`` (the arc through the target)."""
    r2 = tx * tx + ty * ty if fallback else d * d
    return math.atan(2.0 * wheelbase * ty / r2)


@njit(**KERNEL)
def _clip(angle, limit):
    return min(max(angle, -limit), limit)


@njit(**KERNEL)
def _pp(tab, ctrl, x, y, yaw, s0, d):
    tx, ty, fb, _ = plain_target(tab, x, y, yaw, d, s0)
    return pursuit_angle(tx, ty, fb, d, ctrl[C_WHEELBASE]), fb


@njit(**KERNEL)
def utpp_angle(tab, ctrl, x, y, yaw, s0, d, factor):
    """The unlimited UT mean of the sigma points' pursuit angles (paper eq. 3-5, 38-39):
    ``delta_0 + W_i sum_i (delta_i - delta_0)`` with ``W_i = 1 / (2 (L + lambda))``, every
    sigma point ``X_0 +- sqrt(L + lambda) S_j`` evaluated on the mean pose's local road model
    (:func:`utpp.kernels.lookahead.local_model`).

    Two kinds of columns ``S_j`` need no look-ahead solve: a zero column (its sigma points are
    the mean, their terms zero) and a pure heading column ``(0, 0, s)`` (the last column of
    a lower-triangular factor always is one): the look-ahead point of every road model
    depends on the position only, so its sigma points see the mean's target from their
    turned frames."""
    wheelbase = ctrl[C_WHEELBASE]
    tx0, ty0, fb, model = local_model(tab, x, y, yaw, d, s0)
    c0, s0_ = math.cos(yaw), math.sin(yaw)
    a0 = pursuit_angle(tx0, ty0, fb, d, wheelbase)  # the mean's own: PP's angle
    branch = model[5] != 0.0  # the mean's branch, for every sigma point
    closed_form = model[0] != M_SPAN
    fx = fy = ux = uy = kappa = 0.0
    ref, fb0 = a0, fb  # the angle the sigma points' differences are taken from
    if closed_form:  # the line or circle once in the mean pose's frame (local_frame)
        fx, fy, ux, uy, kappa = local_frame(model, x, y)
        tx0, ty0, fb0 = frame_target(fx, fy, ux, uy, kappa, 0.0, 0.0, c0, s0_, d, branch)
        ref = pursuit_angle(tx0, ty0, fb0, d, wheelbase)  # a0 to rounding, in that frame
    root = math.sqrt(ctrl[C_UT_SCALE])
    total = 0.0
    any_fb = fb
    for j in range(3):
        dx, dy, dyaw = root * factor[0, j], root * factor[1, j], root * factor[2, j]
        if dx == 0.0 and dy == 0.0:
            if dyaw == 0.0:
                continue  # both sigma points are the mean: their terms are zero
            # A pure heading deviation: the same road point (every model's target depends
            # on the position only), seen from the frame turned by +-dyaw.
            cd, sd = math.cos(dyaw), math.sin(dyaw)
            for sign in (1.0, -1.0):
                qx = cd * tx0 + sign * sd * ty0
                qy = cd * ty0 - sign * sd * tx0
                total += pursuit_angle(qx, qy, fb0, d, wheelbase) - ref
            continue
        # cos and sin of yaw +- dyaw by the addition theorems (exact for dyaw = 0)
        cd, sd = (1.0, 0.0) if dyaw == 0.0 else (math.cos(dyaw), math.sin(dyaw))
        for sign in (1.0, -1.0):
            cy, sy = c0 * cd - sign * s0_ * sd, s0_ * cd + sign * c0 * sd
            if closed_form:  # the offsets, not x + dx: rounding of small numbers only
                tx, ty, fbi = frame_target(
                    fx, fy, ux, uy, kappa, sign * dx, sign * dy, cy, sy, d, branch
                )
            else:
                px, py = x + sign * dx, y + sign * dy
                tx, ty, fbi = model_target(tab, model, px, py, cy, sy, d)
            total += pursuit_angle(tx, ty, fbi, d, wheelbase) - ref
            if fbi:
                any_fb = True
    return a0 + total / (2.0 * ctrl[C_UT_SCALE]), any_fb


@njit(**KERNEL)
def mcpp_angle(tab, ctrl, x, y, yaw, s0, d, factor, z):
    """Monte Carlo PP: ``v_0 + mean(v_k - v_0)`` over the PP angles of the samples
    ``X + S z_k`` (rows of ``z``), each projected from the mean's station."""
    wheelbase = ctrl[C_WHEELBASE]
    k_count = z.shape[0]
    total = 0.0
    comp = 0.0  # Neumaier compensation: the mean of up to 1e6 samples to rounding
    first = 0.0
    any_fb = False
    for k in range(k_count):
        px, py, pyaw = x, y, yaw
        for j in range(3):
            px += factor[0, j] * z[k, j]
            py += factor[1, j] * z[k, j]
            pyaw += factor[2, j] * z[k, j]
        # the closed forms need no projection
        sk = project(tab, px, py, s0) if tab.kind == RoadKind.CURVE else s0
        tx, ty, fb, _ = plain_target(tab, px, py, pyaw, d, sk)
        a = pursuit_angle(tx, ty, fb, d, wheelbase)
        if k == 0:
            first = a
        v = a - first
        t = total + v
        comp += (total - t) + v if abs(total) >= abs(v) else (v - t) + total
        total = t
        if fb:
            any_fb = True
    return first + (total + comp) / k_count, any_fb


@njit(**KERNEL)
def cipp_angle(tab, ctrl, x, y, yaw, s0, d, factor):
    """Confidence-band PP (Kim et al. 2023): the mean of the PP angles toward the road
    shifted to ``+-h``, ``h = z_{(1+c)/2} sigma_lat``, along the road normal at the pose."""
    _, _, tx, ty, _ = frame_at(tab, s0)
    nx, ny = -ty, tx
    acc = 0.0
    for j in range(3):
        v = factor[0, j] * nx + factor[1, j] * ny
        acc += v * v
    h = ctrl[C_QUANTILE] * math.sqrt(acc)
    mx, my = h * nx, h * ny
    total = 0.0
    any_fb = False
    for sign in (-1.0, 1.0):  # -: the left boundary (vehicle moved right), +: the right
        px, py = x + sign * mx, y + sign * my
        sk = project(tab, px, py, s0) if tab.kind == RoadKind.CURVE else s0
        tx2, ty2, fb, _ = plain_target(tab, px, py, yaw, d, sk)
        total += pursuit_angle(tx2, ty2, fb, d, ctrl[C_WHEELBASE])
        if fb:
            any_fb = True
    return 0.5 * total, any_fb


@njit(**KERNEL)
def stanley_angle(tab, ctrl, x, y, yaw, s0, speed):
    """Stanley (Thrun et al. 2006) on the front axle ``p + L_V (cos psi, sin psi)``:
    ``wrap(psi_r - psi) + arctan(k (-e_f) / (k_s + v))``, the front axle projected from the
    rear axle's station."""
    wheelbase = ctrl[C_WHEELBASE]
    fx, fy = x + wheelbase * math.cos(yaw), y + wheelbase * math.sin(yaw)
    sf = project(tab, fx, fy, s0 + wheelbase)
    e_f, psi_r = lateral_at(tab, fx, fy, sf)
    psi_e = wrap_angle(psi_r - yaw)
    return psi_e + math.atan(ctrl[C_ST_GAIN] * -e_f / (ctrl[C_ST_SOFT] + speed)), False


_PP, _UTPP, _MCPP = int(ControlLaw.PP), int(ControlLaw.UTPP), int(ControlLaw.MCPP)
_STANLEY, _SECOND_ORDER = int(ControlLaw.STANLEY), int(ControlLaw.UTPP_SECOND_ORDER)
_REAR_WHEEL, _LQR = int(ControlLaw.REAR_WHEEL), int(ControlLaw.LQR)
# plain ints: numba prunes a branch on ``law == _PP`` when ``law`` is a compile-time constant
# (a closure's variable, through calls inlined into the closure); a comparison with the
# enum's attribute (``ControlLaw.PP``) is a constant only once typed, after the pruning


@njit(**KERNEL)
def steer(tab, ctrl, x, y, yaw, s0, speed, factor, has_factor, z):
    """Limited steering [rad] and fallback flag of the controller ``ctrl`` for one pose.

    ``factor`` is the pose's covariance factor (the controller's own, or a filter's);
    ``has_factor`` False means PP's adaptive ``k_sigma`` term sees no covariance. ``z``
    holds MC-PP's standard normal draws ``(K, 3)`` for this step; for LQR, ``z[0, 0]`` is the
    steering [rad] on the wheels when the decision is taken.
    """
    law = int(ctrl[C_TYPE])
    return steer_law(law, tab, ctrl, x, y, yaw, s0, speed, factor, has_factor, z)


@njit(**KERNEL, inline="always")
def steer_law(law, tab, ctrl, x, y, yaw, s0, speed, factor, has_factor, z):
    """:func:`steer` with the law's code ``law`` (a :class:`ControlLaw` value) given: where
    it is a compile-time constant of the caller, only that law is compiled."""
    limit = ctrl[C_LIMIT]
    if law == _STANLEY:
        a, fb = stanley_angle(tab, ctrl, x, y, yaw, s0, speed)
        return _clip(a, limit), fb
    if law == _REAR_WHEEL:
        a, fb = rear_wheel_angle(tab, ctrl, x, y, yaw, s0, speed)
        return _clip(a, limit), fb
    if law == _LQR:
        a, fb = lqr_angle(tab, ctrl, x, y, yaw, s0, speed, z[0, 0])
        return _clip(a, limit), fb
    d = lookahead_distance(tab, ctrl, x, y, s0, speed, factor, has_factor)
    if law == _PP:
        a, fb = _pp(tab, ctrl, x, y, yaw, s0, d)
    elif law == _UTPP:
        a, fb = utpp_angle(tab, ctrl, x, y, yaw, s0, d, factor)
    elif law == _MCPP:
        a, fb = mcpp_angle(tab, ctrl, x, y, yaw, s0, d, factor, z)
    elif law == _SECOND_ORDER:
        a, fb = second_order_angle(tab, ctrl, x, y, yaw, s0, d, factor)
    else:
        a, fb = cipp_angle(tab, ctrl, x, y, yaw, s0, d, factor)
    return _clip(a, limit), fb


# ------------------------------------------------------------------------- second order


@njit(**KERNEL)
def _span_third(tab, s, lo, hi):
    """``x''', y'''`` (d^3/ds^3) of the span model ``lo..hi`` at ``s``, selecting the piece
    as :func:`utpp.kernels.road.span_eval` does (0 on the tangent lines beyond an open road's
    ends)."""
    n = tab.n
    knots = tab.o_knots
    if s > tab.data[knots + hi + 1]:
        if hi == n - 1 and not tab.closed:
            return 0.0, 0.0
        i = hi
    elif s < tab.data[knots + lo]:
        if lo == 0 and not tab.closed:
            return 0.0, 0.0
        i = lo
    else:
        i = min(max(piece_of(tab, s), lo), hi)
    d = tab.data
    ih = d[tab.o_inv_h + i]
    t = (s - d[knots + i]) * ih
    b = tab.o_coef + 12 * i
    x3 = (60.0 * d[b + 5] * t + 24.0 * d[b + 4]) * t + 6.0 * d[b + 3]
    y3 = (60.0 * d[b + 11] * t + 24.0 * d[b + 10]) * t + 6.0 * d[b + 9]
    h3 = ih * ih * ih
    return x3 * h3, y3 * h3


@njit(**KERNEL)
def steering_hessian(qx, qy, c1x, c1y, c2x, c2y, c3x, c3y, cyaw, syaw, d, wheelbase, fallback):
    """Exact value, gradient and Hessian of the pursuit angle in the pose ``(x, y, yaw)``.

    The target is the road point ``c(s*)``, ``q = c(s*) - (x, y)`` (world frame, [m]), with
    the road's first three derivatives ``c', c'', c'''`` at ``s*`` (d/ds). ``s*`` is a
    function of the position ``r = (x, y)``, defined implicitly:

    * intersection branch: ``F = q.q - d^2 = 0``, so ``ds/dr_j = q_j / D``, ``D = q.c'``, and
      ``d2s/dr_i dr_j = (c'_i q_j + q_i c'_j - delta_ij D - q_i q_j A / D) / D^2`` with
      ``A = c'.c' + q.c''``;
    * fallback branch (the nearest road point; on a circle also the farthest point of the
      line through the centre): ``G = q.c' = 0``, so ``ds/dr_j = c'_j / A`` and
      ``d2s/dr_i dr_j = (c''_i s_j + c''_j s_i - s_i s_j (3 c'.c'' + q.c''')) / A``.

    Then ``dq/dr_j = c' s_j - e_j`` and ``d2q/dr_i dr_j = c'' s_i s_j + c' s_ij``; the
    vehicle-frame target ``T = (u.q, n.q)``, ``u = (cos yaw, sin yaw)``, ``n = (-sin yaw,
    cos yaw)``, has ``dT/dyaw = (T_y, -T_x)`` and ``d2T/dyaw2 = -T``; the angle is
    ``atan(f(T))`` with ``f = 2 L T_y / d^2`` (intersection; ``d`` fixed at the mean pose)
    or ``f = 2 L T_y / |T|^2`` (fallback), and ``d2 atan(f) = (d2f - 2 f df df^T / (1 + f^2))
    / (1 + f^2)``.

    Returns
    -------
    delta : float
        The angle [rad].
    gx, gy, gyaw : float
        Its gradient [rad/m, rad/m, rad/rad].
    h : tuple of 6 floats
        The Hessian's entries xx, xy, xyaw, yy, yyaw, yawyaw (a tuple: no allocation).
    """
    tx = cyaw * qx + syaw * qy
    ty = -syaw * qx + cyaw * qy
    big_a = c1x * c1x + c1y * c1y + qx * c2x + qy * c2y
    if fallback:
        sx, sy = c1x / big_a, c1y / big_a
        b3 = 3.0 * (c1x * c2x + c1y * c2y) + qx * c3x + qy * c3y
        sxx = (2.0 * c2x * sx - sx * sx * b3) / big_a
        syy = (2.0 * c2y * sy - sy * sy * b3) / big_a
        sxy = (c2x * sy + c2y * sx - sx * sy * b3) / big_a
    else:
        big_d = qx * c1x + qy * c1y
        sx, sy = qx / big_d, qy / big_d
        d2 = big_d * big_d
        sxx = (2.0 * c1x * qx - big_d - qx * qx * big_a / big_d) / d2
        syy = (2.0 * c1y * qy - big_d - qy * qy * big_a / big_d) / d2
        sxy = (c1x * qy + qx * c1y - qx * qy * big_a / big_d) / d2
    # world-frame derivatives of q in x and y
    qx_x, qy_x = c1x * sx - 1.0, c1y * sx
    qx_y, qy_y = c1x * sy, c1y * sy - 1.0
    qx_xx, qy_xx = c2x * sx * sx + c1x * sxx, c2y * sx * sx + c1y * sxx
    qx_xy, qy_xy = c2x * sx * sy + c1x * sxy, c2y * sx * sy + c1y * sxy
    qx_yy, qy_yy = c2x * sy * sy + c1x * syy, c2y * sy * sy + c1y * syy
    # the vehicle-frame target T: first derivatives in x, y, yaw ...
    ax, ay = cyaw * qx_x + syaw * qy_x, -syaw * qx_x + cyaw * qy_x
    bx, by = cyaw * qx_y + syaw * qy_y, -syaw * qx_y + cyaw * qy_y
    wx, wy = ty, -tx
    # ... and second derivatives in xx, xy, yy (those with yaw follow from dT/dyaw = (T_y, -T_x))
    xx_x, xx_y = cyaw * qx_xx + syaw * qy_xx, -syaw * qx_xx + cyaw * qy_xx
    xy_x, xy_y = cyaw * qx_xy + syaw * qy_xy, -syaw * qx_xy + cyaw * qy_xy
    yy_x, yy_y = cyaw * qx_yy + syaw * qy_yy, -syaw * qx_yy + cyaw * qy_yy
    # f(T) and its derivatives in T
    if fallback:
        m = tx * tx + ty * ty
        f = 2.0 * wheelbase * ty / m
        m2, m3 = m * m, m * m * m
        f_x = -4.0 * wheelbase * tx * ty / m2
        f_y = 2.0 * wheelbase * (tx * tx - ty * ty) / m2
        f_xx = -4.0 * wheelbase * ty * (m - 4.0 * tx * tx) / m3
        f_xy = -4.0 * wheelbase * tx * (tx * tx - 3.0 * ty * ty) / m3
        f_yy = -4.0 * wheelbase * ty * (3.0 * tx * tx - ty * ty) / m3
    else:
        k = 2.0 * wheelbase / (d * d)
        f = k * ty
        f_x, f_y, f_xx, f_xy, f_yy = 0.0, k, 0.0, 0.0, 0.0
    w = 1.0 / (1.0 + f * f)
    g = (f_x * ax + f_y * ay, f_x * bx + f_y * by, f_x * wx + f_y * wy)  # df in x, y, yaw
    h_xx = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[0], g[0], ax, ay, ax, ay, xx_x, xx_y)
    h_xy = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[0], g[1], ax, ay, bx, by, xy_x, xy_y)
    h_xw = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[0], g[2], ax, ay, wx, wy, ay, -ax)
    h_yy = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[1], g[1], bx, by, bx, by, yy_x, yy_y)
    h_yw = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[1], g[2], bx, by, wx, wy, by, -bx)
    h_ww = _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, g[2], g[2], wx, wy, wx, wy, -tx, -ty)
    return (math.atan(f), g[0] * w, g[1] * w, g[2] * w, (h_xx, h_xy, h_xw, h_yy, h_yw, h_ww))


@njit(cache=True, inline="always")
def _second(f, w, f_x, f_y, f_xx, f_xy, f_yy, ga, gb, tax, tay, tbx, tby, tabx, taby):
    """``d2 atan(f(T)) / da db`` from ``T``'s derivatives ``T_a``, ``T_b``, ``T_ab`` and
    ``f``'s in ``T`` (``w = 1 / (1 + f^2)``, ``ga = df/da``)."""
    fab = (
        f_xx * tax * tbx + f_xy * (tax * tby + tay * tbx) + f_yy * tay * tby
        + f_x * tabx + f_y * taby
    )  # fmt: skip
    return fab * w - 2.0 * f * ga * gb * w * w


@njit(**KERNEL)
def model_hessian(tab, model, fb, x, y, cyaw, syaw, tx, ty, s0, d, wheelbase):
    """:func:`steering_hessian` of a pose whose target ``(tx, ty)`` (vehicle frame) and
    branch ``fb`` were found on the local road ``model``
    (:func:`utpp.kernels.lookahead.local_model`): the road's derivatives at the target from
    the model's closed form (line, circle) or from the span's polynomial (curves)."""
    kind, p1, p2, p3, p4 = model[0], model[1], model[2], model[3], model[4]
    qx, qy = cyaw * tx - syaw * ty, syaw * tx + cyaw * ty
    if kind == M_LINE:
        c1x, c1y, c2x, c2y, c3x, c3y = p3, p4, 0.0, 0.0, 0.0, 0.0
    elif kind == M_CIRCLE:
        rx, ry = x + qx - p1, y + qy - p2  # target minus centre (length R)
        r, sense = p3, p4
        c1x, c1y = -sense * ry / r, sense * rx / r  # arc-length parameter, travel direction
        c2x, c2y = -rx / (r * r), -ry / (r * r)
        c3x, c3y = -c1x / (r * r), -c1y / (r * r)
    else:  # the smooth span holding the target, at the target's station
        lo, hi = int(p2), int(p3)
        st = p1  # the root, or on the fallback branch the mean pose's foot station
        cx, cy, c1x, c1y, c2x, c2y = span_eval(tab, st, lo, hi)
        c3x, c3y = _span_third(tab, st, lo, hi)
        qx, qy = cx - x, cy - y
    return steering_hessian(qx, qy, c1x, c1y, c2x, c2y, c3x, c3y, cyaw, syaw, d, wheelbase, fb)


@njit(**KERNEL)
def second_order_angle(tab, ctrl, x, y, yaw, s0, d, factor):
    """UTPP's ``alpha -> 0`` limit, computed directly: ``delta(X) + 1/2 tr(Sigma H)`` with
    ``Sigma = S S^T`` and ``H`` the exact Hessian of the pursuit angle in the pose
    (:func:`model_hessian`), on the same local road model and branch as UTPP's sigma points.
    Unlimited, with the mean pose's fallback flag.

    For a steering law with four continuous derivatives the UT mean is ``delta_0 + 1/2
    sum_j S_j^T H S_j + O(alpha^2 (3 + kappa))``; this is the limit, without the
    ``1/(2 alpha^2 (3 + kappa))`` weights that turn rounding into about 1e-11 rad and a kink
    between the sigma points into a jump of the command.
    """
    wheelbase = ctrl[C_WHEELBASE]
    tx, ty, fb, model = local_model(tab, x, y, yaw, d, s0)
    a0 = pursuit_angle(tx, ty, fb, d, wheelbase)
    if model[0] == M_CIRCLE:
        cyaw, syaw = math.cos(yaw), math.sin(yaw)
        rx = x + cyaw * tx - syaw * ty - model[1]
        ry = y + syaw * tx + cyaw * ty - model[2]
        if rx * rx + ry * ry == 0.0 or (fb and tx * tx + ty * ty == 0.0):
            return a0, fb  # at the centre or on the road (fallback): no curvature defined
    elif fb and tx * tx + ty * ty == 0.0:
        return a0, fb
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    _, _, _, _, h = model_hessian(tab, model, fb, x, y, cyaw, syaw, tx, ty, s0, d, wheelbase)
    corr = 0.0  # 1/2 tr(S^T H S) = 1/2 sum_j S_j^T H S_j
    for j in range(3):
        u0, u1, u2 = factor[0, j], factor[1, j], factor[2, j]
        corr += (
            h[0] * u0 * u0 + h[3] * u1 * u1 + h[5] * u2 * u2
            + 2.0 * (h[1] * u0 * u1 + h[2] * u0 * u2 + h[4] * u1 * u2)
        )  # fmt: skip
    return a0 + 0.5 * corr, fb
