"""Error-model steering laws, compiled: rear-wheel feedback and LQR steering.

Both take the rear-axle pose ``(x, y, yaw)`` [m, m, rad] with its road station ``s0`` [m] and
work on the path errors there: the lateral offset ``e`` [m] (left positive), the heading
error ``theta_e = wrap(yaw - psi_r)`` [rad] and the road curvature ``kappa`` [1/m] (left
turns positive). For the kinematic bicycle with the rear axle as reference point these
evolve as ``e' = v sin(theta_e)`` and ``theta_e' = v tan(delta) / L - kappa s'`` with
``s' = v cos(theta_e) / (1 - kappa e)``. Each returns the *unlimited* angle [rad] and the
fallback flag (True where ``1 - kappa e <= 0``: the pose at or beyond the road's centre of
curvature, where the error model has no meaning; the curvature terms are then dropped).
"""

from __future__ import annotations

import math

from numba import njit

from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import C_LQR_K, C_RW_HEADING, C_RW_LATERAL, C_WHEELBASE
from utpp.kernels.jit import KERNEL
from utpp.kernels.road import frame_at

__all__ = ["lqr_angle", "path_errors", "rear_wheel_angle"]


@njit(**KERNEL)
def path_errors(tab, x, y, yaw, s0):
    """``(e, theta_e, kappa, scale)`` at station ``s0``: lateral offset [m] (left positive),
    ``wrap(yaw - psi_r)`` [rad], curvature [1/m] and ``1 - kappa e`` [-]."""
    px, py, tx, ty, kappa = frame_at(tab, s0)
    e = tx * (y - py) - ty * (x - px)
    theta = wrap_angle(yaw - math.atan2(ty, tx))
    return e, theta, kappa, 1.0 - kappa * e


@njit(**KERNEL)
def rear_wheel_angle(tab, ctrl, x, y, yaw, s0, speed):
    """Rear-wheel feedback (Samson 1992; PythonRobotics ``rear_wheel_feedback_control``):
    the yaw rate ``omega = v kappa cos(theta_e) / (1 - kappa e) - k_theta |v| theta_e -
    k_e v e sin(theta_e) / theta_e`` and ``delta = atan(L omega / v)``.

    ``sin(theta_e) / theta_e`` is taken as its limit 1 at ``theta_e = 0``; at ``v = 0`` the
    angle is 0 (no yaw rate can be commanded)."""
    e, theta, kappa, scale = path_errors(tab, x, y, yaw, s0)
    if speed == 0.0:
        return 0.0, False
    fallback = scale <= 0.0
    sinc = 1.0 if theta == 0.0 else math.sin(theta) / theta
    omega = -ctrl[C_RW_HEADING] * abs(speed) * theta - ctrl[C_RW_LATERAL] * speed * sinc * e
    if not fallback:
        omega += speed * kappa * math.cos(theta) / scale
    return math.atan(ctrl[C_WHEELBASE] * omega / speed), fallback


@njit(**KERNEL)
def lqr_angle(tab, ctrl, x, y, yaw, s0, speed, applied):
    """LQR steering on the kinematic error model (PythonRobotics ``lqr_steer_control``):
    ``delta = atan(L kappa) + wrap(-K x)`` with the state ``x = (e, e', theta_e,
    theta_e')``, the gains ``K`` of the discrete Riccati equation (packed in ``ctrl``) and
    the rates of the module docstring, ``theta_e'`` with the steering ``applied`` [rad] that
    is on the wheels when the decision is taken."""
    e, theta, kappa, scale = path_errors(tab, x, y, yaw, s0)
    wheelbase = ctrl[C_WHEELBASE]
    fallback = scale <= 0.0
    rate = speed * math.tan(applied) / wheelbase
    if not fallback:
        rate -= speed * kappa * math.cos(theta) / scale
    u = (
        ctrl[C_LQR_K] * e
        + ctrl[C_LQR_K + 1] * speed * math.sin(theta)
        + ctrl[C_LQR_K + 2] * theta
        + ctrl[C_LQR_K + 3] * rate
    )
    return math.atan(wheelbase * kappa) + wrap_angle(-u), fallback
