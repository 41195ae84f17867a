"""CommonRoad's vehicle models ``ks``, ``st`` and ``std``, compiled, and their fixed-step RK4.

Transcriptions of the right-hand sides of the ``vehiclemodels`` package
(commonroad-vehicle-models 3.0.2: ``vehicle_dynamics_ks``, ``vehicle_dynamics_st``,
``vehicle_dynamics_std``, ``vehicle_dynamics_ks_cog``, ``utils/steering_constraints``,
``utils/acceleration_constraints``, ``utils/tire_model``; M. Althoff and G. Wuersching,
"CommonRoad: Vehicle Models", 2020, sections 4, 5 and 7). The state ``q`` is CommonRoad's
state vector, ``(x, y, delta, v, psi, psi_dot, beta, omega_f, omega_r)`` [m, m, rad, m/s,
rad, rad/s, rad, rad/s, rad/s]: ``ks`` reads the first five (reference point: the rear
axle), ``st`` seven and ``std`` nine (reference point: the centre of gravity). The inputs
are the steering velocity ``u_0`` [rad/s] and the longitudinal acceleration ``u_1``
[m/s^2], held constant over a period and bounded by the package's constraints (steering
angle and rate, acceleration and speed) at every evaluation.

Integration (:func:`integrate`): classical RK4 with ``n`` equal sub-steps per period, ``n =
ceil(dt / h)``, ``h = min(H_MAX, H_LAMBDA / lambda)``, ``lambda`` [1/s] a bound of the
model's fastest mode at the period's initial speed (:func:`fastest_mode`): 0 for ``ks``,
the linear single track's yaw and slip eigenvalues ``mu C_S g max(1, m a b / I_z) / v`` for
``st``, and for ``std`` the larger of that and the wheel-spin mode ``R_w^2 p_kx1 m g /
(I_y_w v)`` (``v`` not below 0.1 m/s). The tests compare it with ``scipy``'s ``solve_ivp``
(rtol 1e-10) on the package's own functions.

The parameter vector ``p`` is laid out as :data:`utpp.kernels.codes.VEHICLE_PARAMETERS`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from utpp.kernels.codes import VEHICLE_PARAMETERS, VehicleModel
from utpp.kernels.jit import KERNEL

__all__ = [
    "DYNAMIC_STATES",
    "H_LAMBDA",
    "H_MAX",
    "SCRATCH_ROWS",
    "G",
    "acceleration_constraints",
    "cg_to_rear",
    "dynamic_step",
    "fastest_mode",
    "integrate",
    "rear_to_cg",
    "rhs",
    "steering_constraints",
]

G = 9.81
"""Gravity [m/s^2], as the vehiclemodels package."""
H_MAX = 0.008
"""Largest RK4 sub-step [s]."""
H_LAMBDA = 0.5
"""RK4 sub-step times the fastest mode's rate, ``h lambda`` [-] (stable below 2.78)."""
SCRATCH_ROWS = 18
"""Rows of 3 of :func:`dynamic_step`'s scratch: the state (9) and RK4's stages (5 x 9)."""
DYNAMIC_STATES = 6
"""The states a run keeps beside its rear-axle pose: ``delta, v, psi_dot, beta, omega_f,
omega_r`` (:func:`dynamic_step`)."""

_KS, _ST, _STD = int(VehicleModel.KS), int(VehicleModel.ST), int(VehicleModel.STD)
_N_STATES = (0, 0, 5, 7, 9)  # CommonRoad states per model code

(_A, _B, _M, _IZ, _HS, _RW, _IYW, _TSB, _TSE, _SMIN, _SMAX, _SVMIN, _SVMAX, _AMAX, _VSW,
 _VMIN, _VMAX, _MU) = (VEHICLE_PARAMETERS.index(n) for n in (
    "a", "b", "m", "I_z", "h_s", "R_w", "I_y_w", "T_sb", "T_se", "steering_min",
    "steering_max", "steering_v_min", "steering_v_max", "a_max", "v_switch", "v_min",
    "v_max", "mu"))  # fmt: skip
(_PCX1, _PDX1, _PDX3, _PEX1, _PKX1, _PHX1, _PVX1, _RBX1, _RBX2, _RCX1, _REX1, _RHX1, _PCY1,
 _PDY1, _PDY3, _PEY1, _PKY1, _RBY1, _RBY2, _RBY3, _RCY1, _REY1, _RHY1, _RVY1, _RVY3, _RVY4,
 _RVY5, _RVY6) = (VEHICLE_PARAMETERS.index(n) for n in (
    "p_cx1", "p_dx1", "p_dx3", "p_ex1", "p_kx1", "p_hx1", "p_vx1", "r_bx1", "r_bx2", "r_cx1",
    "r_ex1", "r_hx1", "p_cy1", "p_dy1", "p_dy3", "p_ey1", "p_ky1", "r_by1", "r_by2", "r_by3",
    "r_cy1", "r_ey1", "r_hy1", "r_vy1", "r_vy3", "r_vy4", "r_vy5", "r_vy6"))  # fmt: skip

# std's blend of the kinematic model at low speed (vehicle_dynamics_std)
_V_S, _V_B = 0.2, 0.05
_V_LOW = _V_S / 2.0


@njit(**KERNEL)
def steering_constraints(delta: float, rate: float, p: np.ndarray) -> float:
    """The steering velocity [rad/s] allowed at steering angle ``delta`` [rad]: 0 at an angle
    limit when pushing beyond it, else ``rate`` clipped to ``[steering_v_min,
    steering_v_max]`` (CommonRoad ``steering_constraints``)."""
    if (delta <= p[_SMIN] and rate <= 0.0) or (delta >= p[_SMAX] and rate >= 0.0):
        return 0.0
    if rate <= p[_SVMIN]:
        return p[_SVMIN]
    if rate >= p[_SVMAX]:
        return p[_SVMAX]
    return rate


@njit(**KERNEL)
def acceleration_constraints(v: float, acc: float, p: np.ndarray) -> float:
    """The acceleration [m/s^2] allowed at speed ``v`` [m/s]: 0 at a speed limit when
    pushing beyond it, else ``acc`` within ``-a_max`` and ``a_max`` (``a_max v_switch / v``
    above ``v_switch``, the engine's power limit) (CommonRoad ``acceleration_constraints``)."""
    pos = p[_AMAX] * p[_VSW] / v if v > p[_VSW] else p[_AMAX]
    if (v <= p[_VMIN] and acc <= 0.0) or (v >= p[_VMAX] and acc >= 0.0):
        return 0.0
    if acc <= -p[_AMAX]:
        return -p[_AMAX]
    if acc >= pos:
        return pos
    return acc


@njit(**KERNEL)
def rear_to_cg(x: float, y: float, yaw: float, lr: float) -> tuple[float, float]:
    """The centre of gravity ``(x, y)`` [m] of a rear-axle pose, ``lr`` [m] ahead of it
    along the yaw (``b`` of the parameters)."""
    return x + lr * math.cos(yaw), y + lr * math.sin(yaw)


@njit(**KERNEL)
def cg_to_rear(x: float, y: float, yaw: float, lr: float) -> tuple[float, float]:
    """The rear axle ``(x, y)`` [m] of a centre of gravity, ``lr`` [m] behind it along the
    yaw: the inverse of :func:`rear_to_cg`."""
    return x - lr * math.cos(yaw), y - lr * math.sin(yaw)


@njit(**KERNEL)
def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(**KERNEL)
def _magic(b: float, c: float, d: float, e: float, x: float) -> float:
    """``d sin(c atan(b x - e (b x - atan(b x))))``: Pacejka's magic formula."""
    bx = b * x
    return d * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@njit(**KERNEL)
def _longitudinal(kappa: float, fz: float, p: np.ndarray, scale: float) -> float:
    """Pure longitudinal tyre force [N] at slip ``kappa`` (``formula_longitudinal``, camber
    0; ``scale`` multiplies the friction ``p_dx1``)."""
    kappa = -kappa
    kx = kappa + p[_PHX1]
    d = p[_PDX1] * scale * fz
    c = p[_PCX1]
    b = fz * p[_PKX1] / (c * d)
    e = p[_PEX1]
    bx = b * kx
    # the package adds S_vx = F_z p_vx1 inside the sine; kept as it is
    return d * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))) + fz * p[_PVX1])


@njit(**KERNEL)
def _lateral(alpha: float, fz: float, p: np.ndarray, scale: float) -> tuple[float, float]:
    """Pure lateral tyre force [N] at slip angle ``alpha`` and its friction ``mu_y``
    (``formula_lateral``, camber 0, so no shifts)."""
    mu_y = p[_PDY1] * scale
    c = p[_PCY1]
    d = mu_y * fz
    b = fz * p[_PKY1] / (c * d)
    return _magic(b, c, d, p[_PEY1], alpha), mu_y


@njit(**KERNEL)
def _longitudinal_comb(kappa: float, alpha: float, f0: float, p: np.ndarray) -> float:
    """Combined-slip longitudinal force [N] (``formula_longitudinal_comb``)."""
    sh = p[_RHX1]
    alpha_s = alpha + sh
    b = p[_RBX1] * math.cos(math.atan(p[_RBX2] * kappa))
    c = p[_RCX1]
    e = p[_REX1]
    d = f0 / math.cos(c * math.atan(b * sh - e * (b * sh - math.atan(b * sh))))
    return d * math.cos(c * math.atan(b * alpha_s - e * (b * alpha_s - math.atan(b * alpha_s))))


@njit(**KERNEL)
def _lateral_comb(
    kappa: float, alpha: float, mu_y: float, fz: float, f0: float, p: np.ndarray
) -> float:
    """Combined-slip lateral force [N] (``formula_lateral_comb``, camber 0)."""
    sh = p[_RHY1]
    kappa_s = kappa + sh
    b = p[_RBY1] * math.cos(math.atan(p[_RBY2] * (alpha - p[_RBY3])))
    c = p[_RCY1]
    e = p[_REY1]
    d = f0 / math.cos(c * math.atan(b * sh - e * (b * sh - math.atan(b * sh))))
    dv = mu_y * fz * p[_RVY1] * math.cos(math.atan(p[_RVY4] * alpha))
    sv = dv * math.sin(p[_RVY5] * math.atan(p[_RVY6] * kappa))
    return (
        d * math.cos(c * math.atan(b * kappa_s - e * (b * kappa_s - math.atan(b * kappa_s)))) + sv
    )


@njit(**KERNEL)
def _ks_cog(q: np.ndarray, u0: float, u1: float, p: np.ndarray, out: np.ndarray) -> None:
    """The kinematic single track at the centre of gravity (``vehicle_dynamics_ks_cog``)
    into ``out[:5]``, for constrained inputs."""
    lwb = p[_A] + p[_B]
    beta = math.atan(math.tan(q[2]) * p[_B] / lwb)
    out[0] = q[3] * math.cos(beta + q[4])
    out[1] = q[3] * math.sin(beta + q[4])
    out[2] = u0
    out[3] = u1
    out[4] = q[3] * math.cos(beta) * math.tan(q[2]) / lwb


@njit(**KERNEL)
def _ks_terms(q: np.ndarray, u0: float, u1: float, p: np.ndarray) -> tuple[float, float]:
    """The kinematic model's ``(d beta, dd psi)`` at the centre of gravity, as the ``st`` and
    ``std`` models use below their switching speed."""
    lwb = p[_A] + p[_B]
    c2 = math.cos(q[2]) ** 2
    t = math.tan(q[2])
    d_beta = (p[_B] * u0) / (lwb * c2 * (1.0 + (t**2 * p[_B] / lwb) ** 2))
    dd_psi = (
        1.0
        / lwb
        * (
            u1 * math.cos(q[6]) * t
            - q[3] * math.sin(q[6]) * d_beta * t
            + q[3] * math.cos(q[6]) * u0 / c2
        )
    )
    return d_beta, dd_psi


@njit(**KERNEL)
def _st(q: np.ndarray, u0: float, u1: float, p: np.ndarray, out: np.ndarray) -> None:
    """``vehicle_dynamics_st`` into ``out[:7]`` for constrained inputs; the kinematic model
    below ``|v| < 0.1`` m/s."""
    if abs(q[3]) < 0.1:
        _ks_cog(q, u0, u1, p, out)
        d_beta, dd_psi = _ks_terms(q, u0, u1, p)
        out[5] = dd_psi
        out[6] = d_beta
        return
    mu = p[_MU]
    cs = -p[_PKY1] / p[_PDY1]  # C_Sf = C_Sr
    lf, lr, h, m, inertia = p[_A], p[_B], p[_HS], p[_M], p[_IZ]
    v, r, beta = q[3], q[5], q[6]
    front = cs * (G * lr - u1 * h)
    rear = cs * (G * lf + u1 * h)
    out[0] = v * math.cos(beta + q[4])
    out[1] = v * math.sin(beta + q[4])
    out[2] = u0
    out[3] = u1
    out[4] = r
    out[5] = (
        -mu * m / (v * inertia * (lr + lf)) * (lf**2 * front + lr**2 * rear) * r
        + mu * m / (inertia * (lr + lf)) * (lr * rear - lf * front) * beta
        + mu * m / (inertia * (lr + lf)) * lf * front * q[2]
    )
    out[6] = (
        (mu / (v**2 * (lr + lf)) * (rear * lr - front * lf) - 1.0) * r
        - mu / (v * (lr + lf)) * (rear + front) * beta
        + mu / (v * (lr + lf)) * front * q[2]
    )


@njit(**KERNEL)
def _std(q: np.ndarray, u0: float, u1: float, p: np.ndarray, out: np.ndarray) -> None:
    """``vehicle_dynamics_std`` into ``out[:9]`` for constrained inputs; friction ``mu``
    scales the tyres' peak factors ``p_dx1``, ``p_dy1`` by ``mu / p_dy1`` (1 by default)."""
    lf, lr, m, inertia = p[_A], p[_B], p[_M], p[_IZ]
    lwb = lf + lr
    scale = p[_MU] / p[_PDY1]
    delta, v, r, beta = q[2], q[3], q[5], q[6]
    fast = v > _V_LOW
    alpha_f = (
        math.atan((v * math.sin(beta) + r * lf) / (v * math.cos(beta))) - delta if fast else 0.0
    )
    alpha_r = math.atan((v * math.sin(beta) - r * lr) / (v * math.cos(beta))) if fast else 0.0
    fzf = m * (-u1 * p[_HS] + G * lr) / lwb
    fzr = m * (u1 * p[_HS] + G * lf) / lwb
    uwf = max(
        0.0, v * math.cos(beta) * math.cos(delta) + (v * math.sin(beta) + lf * r) * math.sin(delta)
    )
    uwr = max(0.0, v * math.cos(beta))
    sf = 1.0 - p[_RW] * q[7] / max(uwf, _V_LOW)
    sr = 1.0 - p[_RW] * q[8] / max(uwr, _V_LOW)
    f0xf = _longitudinal(sf, fzf, p, scale)
    f0xr = _longitudinal(sr, fzr, p, scale)
    f0yf, mu_yf = _lateral(alpha_f, fzf, p, scale)
    f0yr, mu_yr = _lateral(alpha_r, fzr, p, scale)
    fxf = _longitudinal_comb(sf, alpha_f, f0xf, p)
    fxr = _longitudinal_comb(sr, alpha_r, f0xr, p)
    fyf = _lateral_comb(sf, alpha_f, mu_yf, fzf, f0yf, p)
    fyr = _lateral_comb(sr, alpha_r, mu_yr, fzr, f0yr, p)
    if u1 > 0.0:
        tb, te = 0.0, m * p[_RW] * u1
    else:
        tb, te = m * p[_RW] * u1, 0.0
    d_v = (
        1.0
        / m
        * (-fyf * math.sin(delta - beta) + fyr * math.sin(beta) + fxr * math.cos(beta)
           + fxf * math.cos(delta - beta))
    )  # fmt: skip
    dd_psi = 1.0 / inertia * (fyf * math.cos(delta) * lf - fyr * lr + fxf * math.sin(delta) * lf)
    d_beta = 0.0
    if fast:
        d_beta = -r + 1.0 / (m * v) * (
            fyf * math.cos(delta - beta) + fyr * math.cos(beta) - fxr * math.sin(beta)
            + fxf * math.sin(delta - beta)
        )  # fmt: skip
    d_wf = 0.0
    if q[7] >= 0.0:
        d_wf = 1.0 / p[_IYW] * (-p[_RW] * fxf + p[_TSB] * tb + p[_TSE] * te)
    d_wr = 0.0
    if q[8] >= 0.0:
        d_wr = 1.0 / p[_IYW] * (-p[_RW] * fxr + (1.0 - p[_TSB]) * tb + (1.0 - p[_TSE]) * te)
    wf, wr = max(0.0, q[7]), max(0.0, q[8])  # the package clamps them after the above
    _ks_cog(q, u0, u1, p, out)
    d_beta_ks, dd_psi_ks = _ks_terms(q, u0, u1, p)
    d_wf_ks = (1.0 / 0.02) * (uwf / p[_RW] - wf)
    d_wr_ks = (1.0 / 0.02) * (uwr / p[_RW] - wr)
    w = 0.5 * (math.tanh((v - _V_S) / _V_B) + 1.0)
    wk = 1.0 - w
    out[0] = v * math.cos(beta + q[4])
    out[1] = v * math.sin(beta + q[4])
    out[2] = u0
    out[3] = w * d_v + wk * out[3]
    out[4] = w * r + wk * out[4]
    out[5] = w * dd_psi + wk * dd_psi_ks
    out[6] = w * d_beta + wk * d_beta_ks
    out[7] = w * d_wf + wk * d_wf_ks
    out[8] = w * d_wr + wk * d_wr_ks


@njit(**KERNEL)
def rhs(model: int, q: np.ndarray, rate: float, acc: float, p: np.ndarray, out: np.ndarray) -> None:
    """The time derivative of CommonRoad state ``q`` under the inputs ``rate`` (steering
    velocity [rad/s]) and ``acc`` [m/s^2], bounded by :func:`steering_constraints` and
    :func:`acceleration_constraints` at ``q``, into ``out`` (5, 7 or 9 entries for ``ks``,
    ``st``, ``std``)."""
    u0 = steering_constraints(q[2], rate, p)
    u1 = acceleration_constraints(q[3], acc, p)
    if model == _KS:  # vehicle_dynamics_ks, at the rear axle
        out[0] = q[3] * math.cos(q[4])
        out[1] = q[3] * math.sin(q[4])
        out[2] = u0
        out[3] = u1
        out[4] = q[3] / (p[_A] + p[_B]) * math.tan(q[2])
    elif model == _ST:
        _st(q, u0, u1, p, out)
    else:
        _std(q, u0, u1, p, out)


@njit(**KERNEL)
def fastest_mode(model: int, v: float, p: np.ndarray) -> float:
    """A bound of the rate [1/s] of the model's fastest mode at speed ``v`` [m/s] (module
    docstring): the RK4 sub-step is ``min(H_MAX, H_LAMBDA / lambda)``."""
    if model == _KS:
        return 0.0
    speed = max(abs(v), 0.1)
    lateral = abs(p[_PKY1]) * p[_MU] / p[_PDY1] * G
    lateral *= max(1.0, p[_M] * p[_A] * p[_B] / p[_IZ]) / speed
    if model == _ST:
        return lateral
    spin = p[_RW] ** 2 * abs(p[_PKX1]) * p[_M] * G / (p[_IYW] * max(v, _V_LOW))
    return max(lateral, spin, 1.0 / 0.02)


@njit(**KERNEL)
def integrate(
    model: int, q: np.ndarray, rate: float, acc: float, p: np.ndarray, dt: float,
    work: np.ndarray,
) -> int:  # fmt: skip
    """Advance CommonRoad state ``q`` (in place) by ``dt`` [s] with the inputs held
    constant: classical RK4 on ``ceil(dt / h)`` equal sub-steps (module docstring).
    ``work``: scratch ``(5, 9)``. Returns the number of sub-steps."""
    n_states = _N_STATES[model]
    lam = fastest_mode(model, q[3], p)
    h = H_MAX if lam * H_MAX <= H_LAMBDA else H_LAMBDA / lam
    n = max(1, math.ceil(dt / h - 1e-9))
    h = dt / n
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    for _ in range(n):
        rhs(model, q, rate, acc, p, k1)
        for i in range(n_states):
            tmp[i] = q[i] + 0.5 * h * k1[i]
        rhs(model, tmp, rate, acc, p, k2)
        for i in range(n_states):
            tmp[i] = q[i] + 0.5 * h * k2[i]
        rhs(model, tmp, rate, acc, p, k3)
        for i in range(n_states):
            tmp[i] = q[i] + h * k3[i]
        rhs(model, tmp, rate, acc, p, k4)
        for i in range(n_states):
            q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return n


@njit(**KERNEL)
def dynamic_step(
    model: int, x: float, y: float, yaw: float, state: np.ndarray, steer: float,
    speed: float, p: np.ndarray, dt: float, scratch: np.ndarray,
) -> tuple[float, float, float]:  # fmt: skip
    """Advance one run's rear-axle pose ``(x, y, yaw)`` [m, m, rad] and its velocity states
    ``state`` (:data:`DYNAMIC_STATES`: ``delta, v, psi_dot, beta, omega_f, omega_r``, in
    place) by one period ``dt`` [s] towards the steering angle ``steer`` [rad] and the speed
    ``speed`` [m/s] of the actuator: the steering velocity ``(steer - delta) / dt`` and the
    acceleration ``(speed - v) / dt``, held over the period (so that without the model's
    limits the wheels and the speed reach them at its end). ``st`` and ``std`` run at the
    centre of gravity, ``b`` ahead of the rear axle (:func:`rear_to_cg`, :func:`cg_to_rear`);
    ``ks`` at the rear axle. Returns the new rear-axle pose (the yaw is not wrapped).
    ``scratch``: a C-contiguous ``(SCRATCH_ROWS, 3)`` array (the loop's work rows)."""
    flat = scratch[:SCRATCH_ROWS].reshape(3 * SCRATCH_ROWS)
    q = flat[:9]
    work = flat[9:].reshape((5, 9))
    lr = 0.0 if model == _KS else p[_B]
    q[0], q[1] = rear_to_cg(x, y, yaw, lr)
    q[2], q[3], q[4] = state[0], state[1], yaw
    for i in range(4):
        q[5 + i] = state[2 + i]
    integrate(model, q, (steer - state[0]) / dt, (speed - state[1]) / dt, p, dt, work)
    state[0], state[1] = q[2], q[3]
    for i in range(4):
        state[2 + i] = q[5 + i]
    rx, ry = cg_to_rear(q[0], q[1], q[4], lr)
    return rx, ry, q[4]
