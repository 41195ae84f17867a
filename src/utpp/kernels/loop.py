"""The closed loop of one Monte Carlo run, compiled; runs spread over the cores.

Every period of run ``k``: the controller's view of the pose (the truth, a perceived
measurement, or a UKF's mean), the steering law (:func:`utpp.kernels.control.steer`), the
actuator limits and regulated speed, the vehicle model, then the noise (the paper's eq. 46
redraw with its lateral bound, or process noise on the true pose). The actuators: the
steering command through a dead time, a first-order lag and the angle and rate limits; the
commanded (or regulated) speed through a dead time, a lag and the acceleration and braking
limits (:func:`utpp.kernels.vehicle.lagged_steering`, ``lagged_speed``, ``delayed``; each
off unless set). With a speed profile (``vehicle[V_PROFILE] > 0``, its station-speed table
after the fixed slots, :mod:`utpp.kernels.profile`) the commanded speed is the profile's at
the station the controller sees, and the steering law is given the actual speed (the last
period's, or the CommonRoad model's speed state) instead of ``vehicle[V_SPEED]``. With a
localization delay of ``d = noise[N_LOC_DELAY]`` periods the controller sees the view of
``d`` periods ago (the UKF, if on, is corrected with the measurement of ``d`` periods ago),
the start pose before that (:func:`delayed_view`). Row ``j`` of a run holds
the pose at ``t = j dt`` and the steering computed from it; a run on an open road ends at the
first row whose station reaches the road's end (its own end: runs are independent).
The CommonRoad models (``ks``, ``st``, ``std``) keep their velocity states in the run's
scalar state (``S_DYN``..) and move its rear-axle pose: the noise moves the pose only.

One compiled function, :func:`run_periods`, runs any span of periods of a run from a state
kept in arrays, and may pause right after a decision: :func:`run_one` runs a whole run with
it, and the Gymnasium environment (:mod:`utpp.envs`) one period per call for each of its
environments, with the agent's action in place of (or added to) the controller's command
before the actuator limits. There is no second copy of the closed loop.

Random numbers are :func:`utpp.kernels.rng.normal` of ``(seed, run, step, stream, index)``:
stream :data:`NOISE` (the redraw or the process noise, 3 per step), :data:`CONTROLLER`
(MC-PP's ``K x 3`` per step), :data:`MEASUREMENT` (3 per row) and :data:`ROAD_ERROR` (3 per
block of held steps). Run ``k``'s numbers therefore depend only on ``(seed, k)`` and the
configuration, never on the batch, the chunking or the number of threads.
"""

from __future__ import annotations

import itertools
import math
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from numba import njit

from utpp.kernels import dynamics as dyn
from utpp.kernels import vehicle as veh
from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import VEHICLE_PARAMETERS, ControlLaw, VehicleModel
from utpp.kernels.control import C_SAMPLES, C_TYPE, steer_law
from utpp.kernels.jit import KERNEL
from utpp.kernels.metrics import N_METRICS, run_metrics_into
from utpp.kernels.profile import profile_speed
from utpp.kernels.rng import fill_row
from utpp.kernels.road import frame_at, lateral_at, project
from utpp.kernels.ukf import SCRATCH_ROWS, cholesky_factor, ukf_predict_factored, ukf_update_into

__all__ = ["CONTROLLER", "MEASUREMENT", "NOISE", "ROAD_ERROR", "case_block", "simulate_runs"]

NOISE, CONTROLLER, MEASUREMENT, ROAD_ERROR = 0, 1, 2, 3
NO_NOISE, PAPER_NOISE, MEASUREMENT_NOISE = 0, 1, 2
SIMPLE_NOISE = -1
"""The noise code of a case whose noise is none or the paper's (read at run time)."""
KINEMATIC = -1
"""The vehicle-model code of a case whose model is the paper's or the exact arc (read at run
time)."""

# vehicle vector
V_MODEL, V_WHEELBASE, V_SPEED, V_DT, V_MAX_STEER, V_MAX_RATE = 0, 1, 2, 3, 4, 5
V_MIN_RADIUS, V_MIN_SPEED, V_ACTUATOR, V_DYN = 6, 7, 8, 9
# V_DYN..: the CommonRoad models' parameters (utpp.kernels.codes.VEHICLE_PARAMETERS)
V_STEER_TAU = V_DYN + len(VEHICLE_PARAMETERS)  # the actuators' lags [s], dead times [periods]
V_STEER_DELAY, V_SPEED_TAU, V_SPEED_DELAY = V_STEER_TAU + 1, V_STEER_TAU + 2, V_STEER_TAU + 3
V_MAX_ACCEL, V_MAX_BRAKE, V_SPEED_ACTUATOR = V_STEER_TAU + 4, V_STEER_TAU + 5, V_STEER_TAU + 6
# the speed profile (utpp.kernels.profile): its number of stations n (0: none) and their
# step [m]; its speeds [m/s] follow the fixed slots, vehicle[V_SIZE:V_SIZE + n]
V_PROFILE, V_PROFILE_STEP = V_STEER_TAU + 7, V_STEER_TAU + 8
V_SIZE = V_STEER_TAU + 9
MAX_DELAY = 100
"""Longest dead time of an actuator [periods]: the length of its ring in the run's state."""
# the models that keep velocity states (plain ints: a case's block compiles only its model)
_KS, _ST, _STD = int(VehicleModel.KS), int(VehicleModel.ST), int(VehicleModel.STD)
_R_W = V_DYN + VEHICLE_PARAMETERS.index("R_w")
# noise vector
N_KIND, N_LATERAL_LIMIT, N_HOLD, N_UKF, N_UT_ALPHA, N_UT_BETA, N_UT_KAPPA = range(7)
N_MEAS_EVERY, N_LOC_DELAY, N_SIZE = 7, 8, 9  # N_LOC_DELAY: the localization's dead time [periods]
# outputs per row (float), columns of ``rows_out``
R_X, R_Y, R_YAW, R_STEER, R_COMMAND, R_SPEED, R_STATION, R_LATERAL, R_HEADING = range(9)
R_OBS_X, R_OBS_Y, R_OBS_YAW, R_FALLBACK, R_COV, R_SIZE = 9, 10, 11, 12, 13, 22
# scalar state of a run between calls of run_periods: stations of the true and the observed
# pose, applied steering and speed of the last period, the last view and its command and
# fallback flag, the command given to the actuator in the last period
S_STATION, S_OBS_STATION, S_APPLIED, S_SPEED, S_CX, S_CY, S_CYAW, S_CS = range(8)
S_COMMAND, S_FALLBACK, S_USED, S_DYN = 8, 9, 10, 11
# S_DYN..: the CommonRoad models' velocity states (utpp.kernels.dynamics.DYNAMIC_STATES:
# steering angle, speed, yaw rate, slip angle, wheel speeds), which the noise leaves alone
# then the rings of the steering and the speed commands of the actuators' dead times, and
# the ring of the controller's views (x, y, yaw, station) of the localization's dead time
S_STEER_FIFO = S_DYN + dyn.DYNAMIC_STATES
S_SPEED_FIFO = S_STEER_FIFO + MAX_DELAY
S_VIEW_FIFO = S_SPEED_FIFO + MAX_DELAY
S_SIZE = S_VIEW_FIFO + 4 * MAX_DELAY
# rows of the scratch array ``work`` (W_ORIGIN stays zero)
W_Z, W_NEW, W_SEEN, W_MEAS, W_ROAD, W_ORIGIN, W_UKF = range(7)
W_DYN = W_UKF + SCRATCH_ROWS  # the CommonRoad models' RK4 scratch (dyn.SCRATCH_ROWS)
W_SIZE = W_DYN + dyn.SCRATCH_ROWS
_LQR = int(ControlLaw.LQR)
# what the action does to the command of a resumed period
ACT_NONE, ACT_STEER, ACT_RESIDUAL = 0, 1, 2


@njit(**KERNEL)
def _add_factor(x, factor, z, out):
    for i in range(3):
        acc = x[i]
        for j in range(3):
            acc += factor[i, j] * z[j]
        out[i] = acc


@njit(**KERNEL, inline="always")
def _copy3(src, dst):
    for i in range(3):
        dst[i] = src[i]


@njit(**KERNEL, inline="always")
def _copy33(src, dst):
    for i in range(3):
        for j in range(3):
            dst[i, j] = src[i, j]


@njit(**KERNEL)
def paper_redraw(tab, mean, factor, z, lateral_limit, station, out):
    """The paper's eq. 46 redraw ``X ~ N(X', Sigma)`` with the lateral bound: a drawn pose
    farther from the road than ``max(lateral_limit, |e'|)`` (``e'``: offset of the undrawn
    pose) is moved along the road normal to that edge. Returns the drawn pose's station.
    Both projections search from ``station`` (the previous step's), the undrawn pose's only
    where the drawn pose lies beyond ``lateral_limit``."""
    _add_factor(mean, factor, z, out)
    s_drawn = project(tab, out[0], out[1], station)
    e_drawn, _ = lateral_at(tab, out[0], out[1], s_drawn)
    if abs(e_drawn) > lateral_limit:  # only then can the bound apply, and e' matter
        s_mean = project(tab, mean[0], mean[1], station)
        e_mean, _ = lateral_at(tab, mean[0], mean[1], s_mean)
        bound = max(lateral_limit, abs(e_mean))
        if abs(e_drawn) > bound:
            px, py, tx, ty, _ = frame_at(tab, s_drawn)
            e = min(max(e_drawn, -bound), bound)
            out[0], out[1] = px - e * ty, py + e * tx
    return s_drawn


@njit(**KERNEL)
def perceived_pose(tab, z, station, error, out):
    """The measured pose ``z`` moved by the inverse of the road detection error
    ``(a, b, phi)``: ``p' = P + R(-phi) (z - P - a t - b n)``, ``psi' = psi - phi`` with
    ``P`` the nearest road point (station ``station``) and ``t``, ``n`` the road's tangent and
    normal there (:class:`utpp.uncertainty.noise.MeasurementNoise`)."""
    px, py, c, s, _ = frame_at(tab, station)
    a, b, phi = error[0], error[1], error[2]
    dx = z[0] - px - a * c + b * s
    dy = z[1] - py - a * s - b * c
    cp, sp = math.cos(phi), math.sin(phi)
    out[0] = px + cp * dx + sp * dy
    out[1] = py - sp * dx + cp * dy
    out[2] = z[2] - phi


@njit(**KERNEL)
def delayed_view(fifo, n, k, x, y, yaw, s):
    """The localization's dead time of ``n`` periods: the view ``(x, y, yaw, s)`` given
    ``n`` periods before period ``k`` (the start pose before that), with this one stored in
    its place (:func:`utpp.kernels.vehicle.delayed` for four values: slot ``k mod n`` of the
    ring ``fifo``)."""
    i = 4 * (k % n)
    ox, oy, oyaw, os = fifo[i], fifo[i + 1], fifo[i + 2], fifo[i + 3]
    fifo[i], fifo[i + 1], fifo[i + 2], fifo[i + 3] = x, y, yaw, s
    return ox, oy, oyaw, os


@njit(**KERNEL)
def start_speed(vehicle, s_start):
    """The speed [m/s] a run starts with: the profile's at ``s_start`` [m] if the vehicle
    has one, else ``vehicle[V_SPEED]``."""
    n = int(vehicle[V_PROFILE])
    if n == 0:
        return vehicle[V_SPEED]
    return profile_speed(vehicle[V_SIZE : V_SIZE + n], vehicle[V_PROFILE_STEP], s_start, False)


@njit(**KERNEL)
def run_periods(
    tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, first, last, pause, resume,
    mode, action, pose, mean, cov, factor, sv, z_flat, work, keep, out,
):  # fmt: skip
    """Periods ``first .. last`` of run ``run``: the closed loop of the module docstring.

    The law, noise kind, filter and vehicle model are read from ``ctrl``, ``noise`` and
    ``vehicle``: this function is compiled with every one of them (:func:`case_block` is
    compiled with one). Arguments and return value as :func:`periods_of_case`.
    """
    return periods_of_case(
        int(ctrl[C_TYPE]), int(noise[N_KIND]), noise[N_UKF] != 0.0, int(vehicle[V_MODEL]),
        tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, first, last, pause,
        resume, mode, action, pose, mean, cov, factor, sv, z_flat, work, keep, out,
    )  # fmt: skip


@njit(**KERNEL, inline="always")
def periods_of_case(
    law, kind, use_ukf, model, tab, ctrl, vehicle, noise, factors, covs, seed, run, steps,
    first, last, pause, resume, mode, action, pose, mean, cov, factor, sv, z_flat, work,
    keep, out,
):  # fmt: skip
    """Periods ``first .. last`` of run ``run``: the closed loop of the module docstring,
    for the steering law ``law`` (``ctrl``'s :data:`C_TYPE`), the noise kind ``kind``
    (``noise[N_KIND]``, or :data:`SIMPLE_NOISE`: none or the paper's, read from ``noise``),
    with or without the UKF (``use_ukf``) and the vehicle model ``model``
    (``vehicle[V_MODEL]``, or :data:`KINEMATIC`: the paper's or the exact arc, read from
    ``vehicle``): inlined into its caller, so that a caller whose codes are compile-time
    constants compiles only their branches (:func:`case_codes`).

    Each period ``k``: the controller's view of ``pose`` and its steering command (the
    *decision*), the action, the actuator limits and regulated speed, the row ``k`` (into
    ``out[k]`` if ``keep``), and unless the run ends at row ``k`` the vehicle model and the
    noise. :func:`run_one` runs ``0 .. steps`` in one call; the Gymnasium environment
    (:mod:`utpp.envs`) runs one period per call, pausing after the next decision.

    Parameters
    ----------
    first, last : int
        The periods to run.
    pause : int
        Stop right after the decision of period ``pause`` (-1: never).
    resume : bool
        Period ``first`` was decided by the previous call (its view and command are in
        ``sv``): start at its action.
    mode : int
        What the command of period ``first`` becomes when resuming: :data:`ACT_NONE` the
        controller's, :data:`ACT_STEER` ``action`` [rad], :data:`ACT_RESIDUAL` the
        controller's plus ``action``.
    pose, mean, cov, factor : ndarray
        The true pose (3,), the UKF's mean (3,) and covariance (3, 3), and the steering law's
        covariance factor (3, 3): the run's state, updated in place.
    sv : ndarray, shape (S_SIZE,)
        The run's scalar state (``S_*``), read at the start and written at the end.
    z_flat, work : ndarray
        Scratch: MC-PP's normals ``(3 max(K, 1),)`` and ``(W_SIZE, 3)`` (row W_ORIGIN zeros;
        rows W_UKF on the UKF's, rows W_DYN on the CommonRoad models').

    Returns
    -------
    int
        The number of rows of the run if it ended (at row ``steps`` or the road's end), 0 if
        it did not, or ``-(j + 1)`` if the UKF's covariance stopped being positive definite at
        row ``j``.
    """
    has_factor = ctrl[0] != 0.0 or use_ukf  # PP (type 0) sees no covariance without a filter
    samples = int(ctrl[C_SAMPLES])
    z_mc = z_flat.reshape((max(samples, 1), 3))
    z3, new, seen = work[W_Z], work[W_NEW], work[W_SEEN]
    zmeas, road_err, origin = work[W_MEAS], work[W_ROAD], work[W_ORIGIN]
    ukf_work = work[W_UKF:W_DYN]
    hold = int(noise[N_HOLD])
    every = int(noise[N_MEAS_EVERY])  # the UKF's correction period (1 without a filter)
    open_end = (not tab.closed) and math.isfinite(tab.length)
    end = tab.length - 1e-9
    wheelbase, v0, dt = vehicle[V_WHEELBASE], vehicle[V_SPEED], vehicle[V_DT]
    alpha, beta, kappa = noise[N_UT_ALPHA], noise[N_UT_BETA], noise[N_UT_KAPPA]
    n_view = int(noise[N_LOC_DELAY])
    n_profile = int(vehicle[V_PROFILE])
    profile = vehicle[V_SIZE : V_SIZE + n_profile]
    station, obs_station = sv[S_STATION], sv[S_OBS_STATION]
    applied, speed = sv[S_APPLIED], sv[S_SPEED]
    cx, cy, cyaw, cs = sv[S_CX], sv[S_CY], sv[S_CYAW], sv[S_CS]
    command, fb, used = sv[S_COMMAND], sv[S_FALLBACK] != 0.0, sv[S_USED]
    rows = 0
    for k in range(first, last + 1):
        if k > first or not resume:
            if kind == MEASUREMENT_NOISE:
                fill_row(seed, run, k, MEASUREMENT, z3)
                _add_factor(pose, factors[2], z3, zmeas)
                z_station = project(tab, zmeas[0], zmeas[1], obs_station)
                fill_row(seed, run, k // hold, ROAD_ERROR, z3)
                _add_factor(origin, factors[3], z3, road_err)
                perceived_pose(tab, zmeas, z_station, road_err, seen)
                if use_ukf and n_view > 0:  # the filter is corrected with the late view
                    seen[0], seen[1], seen[2], _ = delayed_view(
                        sv[S_VIEW_FIFO:], n_view, k, seen[0], seen[1], seen[2], z_station
                    )
                if use_ukf:
                    if k == 0:
                        _copy3(seen, mean)
                        _copy33(covs[2], cov)
                    elif k % every == 0 and not ukf_update_into(
                        mean, cov, seen, covs[1], alpha, beta, kappa, mean, cov, ukf_work
                    ):
                        rows = -(k + 1)  # not positive definite: the caller raises
                        break
                    _copy3(mean, seen)
                    cholesky_factor(cov, factor)
                obs_station = project(tab, seen[0], seen[1], z_station)
                cx, cy, cyaw, cs = seen[0], seen[1], seen[2], obs_station
            else:
                cx, cy, cyaw, cs = pose[0], pose[1], pose[2], station
            if n_view > 0 and not use_ukf:  # the controller sees the late view
                cx, cy, cyaw, cs = delayed_view(sv[S_VIEW_FIFO:], n_view, k, cx, cy, cyaw, cs)
            v_law = v0
            if n_profile > 0:  # the actual speed: the last period's, or the model's state
                v_law = speed
                if model == _KS or model == _ST or model == _STD:  # noqa: SIM109
                    v_law = sv[S_DYN + 1]
            if samples > 0:
                fill_row(seed, run, k, CONTROLLER, z_flat)
            elif law == _LQR:
                z_mc[0, 0] = applied  # LQR's heading-error rate needs the wheels' steering
            command, fb = steer_law(
                law, tab, ctrl, cx, cy, cyaw, cs, v_law, factor, has_factor, z_mc
            )
            if k == pause:
                break
        used = command
        if k == first and resume:
            if mode == ACT_STEER:
                used = action
            elif mode == ACT_RESIDUAL:
                used = command + action
        if vehicle[V_ACTUATOR] != 0.0:
            target = used
            if vehicle[V_STEER_DELAY] > 0.0:
                n_d = int(vehicle[V_STEER_DELAY])
                target = veh.delayed(sv[S_STEER_FIFO:], n_d, k, used)
            applied = veh.lagged_steering(
                target, applied, dt, vehicle[V_MAX_STEER], vehicle[V_MAX_RATE], vehicle[V_STEER_TAU]
            )
        else:
            applied = used
        previous_speed = speed
        speed = v0
        if n_profile > 0:  # the profile's speed at the station the controller sees
            speed = profile_speed(profile, vehicle[V_PROFILE_STEP], cs, tab.closed)
        if vehicle[V_MIN_RADIUS] > 0.0:
            speed = veh.regulated_speed(
                applied, speed, wheelbase, vehicle[V_MIN_RADIUS], vehicle[V_MIN_SPEED]
            )
        if vehicle[V_SPEED_ACTUATOR] != 0.0:
            if vehicle[V_SPEED_DELAY] > 0.0:
                speed = veh.delayed(sv[S_SPEED_FIFO:], int(vehicle[V_SPEED_DELAY]), k, speed)
            speed = veh.lagged_speed(
                speed, previous_speed, dt, vehicle[V_SPEED_TAU], vehicle[V_MAX_ACCEL],
                vehicle[V_MAX_BRAKE],
            )  # fmt: skip
        if keep:
            row = out[k]
            row[R_X], row[R_Y], row[R_YAW] = pose[0], pose[1], pose[2]
            row[R_STEER], row[R_COMMAND], row[R_SPEED] = applied, used, speed
            row[R_STATION] = station
            e, psi_r = lateral_at(tab, pose[0], pose[1], station)
            row[R_LATERAL] = e
            row[R_HEADING] = wrap_angle(pose[2] - psi_r)
            row[R_OBS_X], row[R_OBS_Y], row[R_OBS_YAW] = cx, cy, cyaw
            row[R_FALLBACK] = 1.0 if fb else 0.0
            if use_ukf:
                for i in range(3):
                    for j in range(3):
                        row[R_COV + 3 * i + j] = cov[i, j]
        if k == steps or (open_end and station >= end):
            rows = k + 1
            break
        # from their own velocity states; == on plain ints, which numba prunes (not `in`)
        if model == _KS or model == _ST or model == _STD:  # noqa: SIM109
            nx, ny, nyaw = dyn.dynamic_step(
                model,
                pose[0],
                pose[1],
                pose[2],
                sv[S_DYN:],
                applied,
                speed,
                vehicle[V_DYN:],
                dt,
                work[W_DYN:],
            )
        else:
            nx, ny, nyaw = veh.step(
                int(vehicle[V_MODEL]), pose[0], pose[1], pose[2], applied, speed, wheelbase, dt
            )
        new[0], new[1], new[2] = nx, ny, nyaw
        if kind == MEASUREMENT_NOISE:
            fill_row(seed, run, k, NOISE, z3)
            _add_factor(new, factors[1], z3, pose)
            if use_ukf and not ukf_predict_factored(  # factor: cov's, made at the decision
                mean, factor, applied, speed, wheelbase, dt, VehicleModel.EXACT.value, covs[0],
                alpha, beta, kappa, mean, cov, ukf_work,
            ):  # fmt: skip
                rows = -(k + 2)
                break
            station = project(tab, pose[0], pose[1], station)
        elif noise[N_KIND] == PAPER_NOISE:
            fill_row(seed, run, k, NOISE, z3)
            # the drawn pose's station (a pose moved back to the lateral bound moves along the
            # road normal there, so its nearest road point stays the same)
            station = paper_redraw(tab, new, factors[1], z3, noise[N_LATERAL_LIMIT], station, pose)
        else:
            _copy3(new, pose)
            station = project(tab, pose[0], pose[1], station)
    sv[S_STATION], sv[S_OBS_STATION] = station, obs_station
    sv[S_APPLIED], sv[S_SPEED] = applied, speed
    sv[S_CX], sv[S_CY], sv[S_CYAW], sv[S_CS] = cx, cy, cyaw, cs
    sv[S_COMMAND], sv[S_FALLBACK], sv[S_USED] = command, 1.0 if fb else 0.0, used
    return rows


@njit(cache=True)
def start_state(vehicle, factors, start, s_start, pose, factor, sv):
    """The state of a run at its start: the pose ``start`` at station ``s_start`` [m], the
    wheels straight, the speed of the vehicle (its speed profile's at ``s_start``, if it has
    one), the controller's own covariance factor, the start pose as the localization's earlier
    views; for the CommonRoad models no yaw rate or slip and the wheels rolling (``v / R_w``,
    as CommonRoad's ``init_std``)."""
    for i in range(3):  # element copies: slice assignment costs seconds of compile time
        pose[i] = start[i]
        for j in range(3):
            factor[i, j] = factors[0, i, j]
    for i in range(sv.shape[0]):
        sv[i] = 0.0
    v = start_speed(vehicle, s_start)
    sv[S_STATION] = s_start
    sv[S_OBS_STATION] = s_start
    sv[S_SPEED] = v
    sv[S_DYN + 1] = v
    for i in range(MAX_DELAY):  # the speed commanded before the start: the start speed
        sv[S_SPEED_FIFO + i] = v
        j = S_VIEW_FIFO + 4 * i  # the views before the start: the start pose
        sv[j], sv[j + 1], sv[j + 2], sv[j + 3] = start[0], start[1], start[2], s_start
    if vehicle[_R_W] > 0.0:
        sv[S_DYN + 4] = sv[S_DYN + 5] = v / vehicle[_R_W]


@njit(cache=True)
def run_one(tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, start, s_start, keep, out):
    """Simulate run ``run`` (module docstring); write ``keep`` rows into ``out`` (``(steps +
    1, R_SIZE)``) and return the number of rows, or ``-(j + 1)`` if the UKF's covariance
    stopped being positive definite at row ``j``.

    ``factors``: ``(4, 3, 3)`` lower-triangular factors: 0 the controller's covariance, 1 the
    paper noise or process noise, 2 the measurement noise ``Sigma_V``, 3 the road detection
    error ``Sigma_R``. ``covs``: ``(3, 3, 3)`` the UKF's process covariance ``Q``, its
    measurement covariance and the prior covariance of row 0.
    """
    samples = int(ctrl[C_SAMPLES])
    z_flat = np.zeros(3 * max(samples, 1))
    work = np.zeros((W_SIZE, 3))
    pose = np.empty(3)
    mean = np.empty(3)
    cov = np.empty((3, 3))
    factor = np.empty((3, 3))
    sv = np.empty(S_SIZE)
    start_state(vehicle, factors, start, s_start, pose, factor, sv)
    return run_periods(
        tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, 0, steps, -1, False,
        ACT_NONE, 0.0, pose, mean, cov, factor, sv, z_flat, work, keep, out,
    )  # fmt: skip


def case_codes(law: int, kind: int, use_ukf: bool, model: int) -> tuple[int, int, bool, int]:
    """The codes a case is compiled with, from its law, noise kind, filter and vehicle model:
    the measurement model and the CommonRoad models keep their own codes; no noise and the
    paper's noise share :data:`SIMPLE_NOISE`, and the paper's and the exact kinematic update
    share :data:`KINEMATIC`. What they share costs a branch a period, read from ``noise`` and
    ``vehicle`` at run time, and would otherwise cost a compilation each (a few seconds)."""
    kind = MEASUREMENT_NOISE if int(kind) == MEASUREMENT_NOISE else SIMPLE_NOISE
    model = int(model) if int(model) in (_KS, _ST, _STD) else KINEMATIC
    return int(law), kind, bool(use_ukf), model


def case_block(law: int, kind: int, use_ukf: bool, model: int):
    """The compiled block of runs of one case: the steering law, the noise kind, with or
    without the UKF, the vehicle model (the codes of :func:`periods_of_case`, as
    :func:`case_codes` makes them), made once per process and cached on disk by numba like
    every kernel.

    A case's codes are constants of its block (a closure), and the closed loop is inlined
    into it, so numba compiles only the branches the case runs: the first run of a case
    compiles its own law, noise and model, not every law of every case.

    The block, ``block(tab, ctrl, vehicle, noise, factors, covs, seed, first_run, steps,
    starts, s_starts, rows_out, n_rows, metrics_out, metric_params, lo, hi)``, simulates runs
    ``first_run + i`` for ``i`` in ``lo .. hi - 1``, one after the other, without the GIL
    (:func:`simulate_runs` spreads blocks over threads). ``starts`` ``(runs, 3)`` and
    ``s_starts`` ``(runs,)`` are the start poses and their stations; the rows of runs ``i <
    len(rows_out)`` go to ``rows_out[i]`` ``(steps + 1, R_SIZE)`` (rows after a run's end
    NaN), those of the others to a scratch array of the block; ``metrics_out[i]``
    (``N_METRICS``) receives each run's metrics as the run ends
    (:func:`utpp.kernels.metrics.run_metrics_into` with ``metric_params = (dt, settle_band,
    lane_half_width)``); ``n_rows[i]`` its number of rows, or ``-(j + 1)`` if the UKF's
    covariance stopped being positive definite at row ``j``.
    """
    key = case_codes(law, kind, use_ukf, model)
    block = _BLOCKS.get(key)
    if block is None:
        block = _BLOCKS[key] = _make_block(*key)
    return block


_BLOCKS: dict[tuple[int, int, bool, int], object] = {}


def _make_block(law: int, kind: int, use_ukf: bool, model: int):
    @njit(cache=True, nogil=True)
    def block(
        tab, ctrl, vehicle, noise, factors, covs, seed, first_run, steps, starts, s_starts,
        rows_out, n_rows, metrics_out, metric_params, lo, hi,
    ):  # fmt: skip
        keep = rows_out.shape[0]
        samples = int(ctrl[C_SAMPLES])
        z_flat = np.empty(3 * max(samples, 1))
        work = np.empty((W_SIZE, 3))
        pose, mean, cov = np.empty(3), np.empty(3), np.empty((3, 3))
        factor, sv = np.empty((3, 3)), np.empty(S_SIZE)
        scratch = np.empty((steps + 1, R_SIZE))
        for i in range(lo, hi):
            kept = i < keep
            buf = rows_out[i] if kept else scratch
            for j in range(z_flat.shape[0]):  # each run starts from zeros, as if allocated
                z_flat[j] = 0.0
            for j in range(W_SIZE):
                for c in range(3):
                    work[j, c] = 0.0
            start_state(vehicle, factors, starts[i], s_starts[i], pose, factor, sv)
            n = periods_of_case(
                law, kind, use_ukf, model, tab, ctrl, vehicle, noise, factors, covs, seed,
                first_run + i, steps, 0, steps, -1, False, ACT_NONE, 0.0, pose, mean, cov,
                factor, sv, z_flat, work, True, buf,
            )  # fmt: skip
            n_rows[i] = n
            if n < 1:  # the filter failed at row -n - 1
                continue
            run_metrics_into(
                buf[:n, R_LATERAL], buf[:n, R_HEADING], buf[:n, R_STEER], buf[:n, R_FALLBACK],
                metric_params[0], metric_params[1], metric_params[2], metrics_out[i],
            )  # fmt: skip
            if kept:
                for j in range(n, steps + 1):
                    for c in range(R_SIZE):
                        buf[j, c] = np.nan

    return block


def simulate_runs(
    tab, ctrl, vehicle, noise, factors, covs, seed, first_run, steps, starts, s_starts,
    keep, rows_out, n_rows, metrics_out, metric_params,
):  # fmt: skip
    """Simulate runs ``first_run .. first_run + len(n_rows) - 1`` on
    :func:`numba.get_num_threads` threads (the :func:`case_block` of the case, on blocks of
    runs; ``rows_out`` holds the first ``keep`` runs' rows)."""
    runs = n_rows.shape[0]
    rows = rows_out[:keep]
    # one array type whatever the caller's, a fresh writable C-ordered copy: numba types a
    # Fortran-ordered or read-only array apart (a copy of a broadcast start pose is
    # Fortran-ordered from two runs on) and would compile the case's block again for it
    starts, s_starts = np.array(starts, order="C"), np.array(s_starts, order="C")
    block = case_block(ctrl[C_TYPE], noise[N_KIND], noise[N_UKF] != 0.0, vehicle[V_MODEL])
    threads = min(int(numba.get_num_threads()), runs)
    args = (tab, ctrl, vehicle, noise, factors, covs, seed, first_run, steps, starts,
            s_starts, rows, n_rows, metrics_out, metric_params)  # fmt: skip
    if threads <= 1:
        block(*args, 0, runs)
        return
    pieces = min(runs, 4 * threads)  # blocks of about equal size, taken as threads free up
    bounds = [runs * b // pieces for b in range(pieces + 1)]
    pool = ThreadPoolExecutor(threads, thread_name_prefix="utpp-runs")
    try:
        jobs = [pool.submit(block, *args, lo, hi) for lo, hi in itertools.pairwise(bounds)]
        for job in jobs:
            job.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


__all__ += ["N_METRICS", "R_SIZE", "case_codes", "run_one", "run_periods", "start_state"]
