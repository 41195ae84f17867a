"""Steering laws as compiled scalar code: PP, UTPP, MC-PP, CI-PP and Stanley.

A controller is a flat parameter vector (:func:`controller_vector` in
:mod:`utpp.controllers`; the layout is the ``C_*`` indices below), so one compiled loop
serves every controller. Each law takes one rear-axle pose ``(x, y, yaw)`` [m, m, rad], its
road station ``s0`` [m] (:func:`utpp.kernels.road.project`), the speed [m/s] for the
look-ahead law and a lower-triangular covariance factor ``S`` (3, 3) of the pose
(``P = S S^T``), and returns the limited steering angle [rad] and the fallback flag.
"""

from __future__ import annotations

import math

from numba import njit

from utpp.kernels.jit import KERNEL
from utpp.kernels.road import (
    CURVE,
    frame_at,
    lateral_at,
    local_model,
    model_target,
    plain_target,
    project,
)

__all__ = ["PP", "STANLEY", "UTPP", "lookahead_distance", "steer"]

PP, UTPP, MCPP, CIPP, STANLEY = 0, 1, 2, 3, 4
# parameter vector layout
C_TYPE, C_WHEELBASE, C_GAIN, C_DMIN, C_DMAX = 0, 1, 2, 3, 4
C_KE, C_KSIGMA, C_KKAPPA, C_LIMIT, C_UT_SCALE = 5, 6, 7, 8, 9
C_SAMPLES, C_QUANTILE, C_ST_GAIN, C_ST_SOFT, C_ADAPTIVE = 10, 11, 12, 13, 14
C_SIZE = 15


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
    (:func:`utpp.kernels.road.local_model`)."""
    wheelbase = ctrl[C_WHEELBASE]
    tx, ty, fb, model = local_model(tab, x, y, yaw, d, s0)
    a0 = pursuit_angle(tx, ty, fb, d, wheelbase)
    root = math.sqrt(ctrl[C_UT_SCALE])
    total = 0.0
    any_fb = fb
    c0, s0_ = math.cos(yaw), math.sin(yaw)
    for j in range(3):
        dx, dy, dyaw = root * factor[0, j], root * factor[1, j], root * factor[2, j]
        # cos and sin of yaw +- dyaw by the addition theorems (exact for dyaw = 0)
        cd, sd = (1.0, 0.0) if dyaw == 0.0 else (math.cos(dyaw), math.sin(dyaw))
        for sign in (1.0, -1.0):
            px, py = x + sign * dx, y + sign * dy
            cy, sy = c0 * cd - sign * s0_ * sd, s0_ * cd + sign * c0 * sd
            tx, ty, fbi = model_target(tab, model, px, py, cy, sy, d)
            total += pursuit_angle(tx, ty, fbi, d, wheelbase) - a0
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
        sk = project(tab, px, py, s0) if tab.kind == CURVE else s0  # closed forms need none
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
        sk = project(tab, px, py, s0) if tab.kind == CURVE else s0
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
    psi_e = (psi_r - yaw + math.pi) % (2.0 * math.pi) - math.pi
    return psi_e + math.atan(ctrl[C_ST_GAIN] * -e_f / (ctrl[C_ST_SOFT] + speed)), False


@njit(**KERNEL)
def steer(tab, ctrl, x, y, yaw, s0, speed, factor, has_factor, z):
    """Limited steering [rad] and fallback flag of the controller ``ctrl`` for one pose.

    ``factor`` is the pose's covariance factor (the controller's own, or a filter's);
    ``has_factor`` False means PP's adaptive ``k_sigma`` term sees no covariance. ``z``
    holds MC-PP's standard normal draws ``(K, 3)`` for this step.
    """
    kind = int(ctrl[C_TYPE])
    limit = ctrl[C_LIMIT]
    if kind == STANLEY:
        a, fb = stanley_angle(tab, ctrl, x, y, yaw, s0, speed)
        return _clip(a, limit), fb
    d = lookahead_distance(tab, ctrl, x, y, s0, speed, factor, has_factor)
    if kind == PP:
        a, fb = _pp(tab, ctrl, x, y, yaw, s0, d)
    elif kind == UTPP:
        a, fb = utpp_angle(tab, ctrl, x, y, yaw, s0, d, factor)
    elif kind == MCPP:
        a, fb = mcpp_angle(tab, ctrl, x, y, yaw, s0, d, factor, z)
    else:
        a, fb = cipp_angle(tab, ctrl, x, y, yaw, s0, d, factor)
    return _clip(a, limit), fb
