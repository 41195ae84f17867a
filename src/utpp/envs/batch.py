"""One compiled call that steps (or resets) N path-tracking environments.

Every environment is one run of the closed loop of :mod:`utpp.kernels.loop`, advanced one
period per call by the function :func:`~utpp.kernels.loop.run_one` runs whole runs with,
:func:`~utpp.kernels.loop.run_periods`: the rest of row ``k``'s period with the agent's
action (actuator limits, vehicle model, noise), then the decision of row ``k + 1`` (the
next observation and reference steering). The random numbers of environment ``i``
are those of run ``runs[i]`` of seed ``seeds[i]``, addressed by ``(seed, run, step, stream,
index)`` exactly as in :func:`utpp.sim.simulate`.

State of environment ``i`` (arrays with a leading axis of N): the run's state of
:func:`~utpp.kernels.loop.run_periods` (true pose, scalars ``S_*``, the UKF's mean and
covariance, the steering law's covariance factor) and ``extra[i, X_*]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from utpp.kernels import loop as kl
from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import RoadKind
from utpp.kernels.jit import KERNEL, BatchKernel
from utpp.kernels.road import frame_at, lateral_at

__all__ = ["OBS_FIXED", "X_SIZE", "step_parallel", "step_serial"]

# per-environment scalars besides the run's state (utpp.kernels.loop.S_*): the step (row)
# the environment is at, and the steering applied in the period before the last one
X_STEP, X_PREV_APPLIED, X_SIZE = 0, 1, 2
# observation layout: lateral offset, heading error, speed, std of x, y, yaw, then curvatures
O_LATERAL, O_HEADING, O_SPEED, O_STD, OBS_FIXED = 0, 1, 2, 3, 6
# params: steps, lane half width, rate weight, action mode (utpp.kernels.loop.ACT_*)
P_STEPS, P_LANE, P_RATE_WEIGHT, P_MODE, P_SIZE = range(5)
# outcome codes per environment
OK, UKF_FAILED = 0, 1
# what a call does to each environment
STEP, RESET, HOLD = 0, 1, 2
CHUNKS = 64
"""Largest number of chunks of environments per call (each chunk: one task of the thread
pool, with its own state and scratch arrays)."""


@njit(**KERNEL)
def _curvature(tab, s):
    """Road curvature [1/m] at station ``s`` (closed forms for lines and circles)."""
    if tab.kind == RoadKind.LINE:
        return 0.0
    if tab.kind == RoadKind.CIRCLE:
        return tab.data[3] / tab.data[2]  # sense / R
    return frame_at(tab, s)[4]


@njit(**KERNEL)
def _observe(tab, noise, sv_i, cov_i, std0, ahead, e_true, psi_true, obs, i):
    """Row ``i`` of ``obs``: the observation of one environment from its last view
    (``S_CX .. S_CS`` of ``sv_i``) and the UKF's covariance ``cov_i``; without the
    measurement model the view is the true pose, whose offset ``e_true`` [m] and road
    heading ``psi_true`` [rad] are given."""
    cs = sv_i[kl.S_CS]
    if int(noise[kl.N_KIND]) == kl.MEASUREMENT_NOISE:
        e, psi_r = lateral_at(tab, sv_i[kl.S_CX], sv_i[kl.S_CY], cs)
    else:
        e, psi_r = e_true, psi_true
    obs[i, O_LATERAL] = e
    obs[i, O_HEADING] = wrap_angle(sv_i[kl.S_CYAW] - psi_r)
    obs[i, O_SPEED] = sv_i[kl.S_SPEED]
    if noise[kl.N_UKF] != 0.0:
        for j in range(3):
            obs[i, O_STD + j] = math.sqrt(max(cov_i[j, j], 0.0))
    else:
        for j in range(3):
            obs[i, O_STD + j] = std0[j]
    for j in range(ahead.shape[0]):
        obs[i, OBS_FIXED + j] = _curvature(tab, cs + ahead[j])


@njit(**KERNEL)
def _spans(vehicle, noise):
    """The parts of a run's state ``sv`` (``utpp.kernels.loop.S_*``) that a period reads or
    writes: ``(a, b, c, d, e, f)`` for ``[0, a)``, ``[b, c)``, ``[d, e)`` and ``[f,
    S_SIZE)``. The dead-time rings of the steering and the speed take ``MAX_DELAY`` slots
    each and that of the localization's views ``4 MAX_DELAY``, of which a delay of ``n``
    periods uses the first ``n`` (four values each for the views;
    :func:`utpp.kernels.vehicle.delayed`, slot ``k mod n``); the unused slots are left out
    of the copies between calls, which took more than half of a step without a delay."""
    n_steer = int(vehicle[kl.V_STEER_DELAY]) if vehicle[kl.V_STEER_DELAY] > 0.0 else 0
    n_speed = int(vehicle[kl.V_SPEED_DELAY]) if vehicle[kl.V_SPEED_DELAY] > 0.0 else 0
    n_view = int(noise[kl.N_LOC_DELAY]) if noise[kl.N_LOC_DELAY] > 0.0 else 0
    return (
        kl.S_STEER_FIFO + n_steer,
        kl.S_SPEED_FIFO,
        kl.S_SPEED_FIFO + n_speed,
        kl.S_VIEW_FIFO,
        kl.S_VIEW_FIFO + 4 * n_view,
        kl.S_VIEW_FIFO + 4 * kl.MAX_DELAY,
    )


@njit(**KERNEL)
def _load(pose, sv, mean, cov, factor, i, spans, pose_l, sv_l, mean_l, cov_l, factor_l):
    """Copy environment ``i``'s state into the chunk's own arrays (element by element: a
    view of the shared arrays would cost an atomic reference count per use, contended
    between the threads); of ``sv``, the parts in use (:func:`_spans`)."""
    for j in range(3):
        pose_l[j] = pose[i, j]
        mean_l[j] = mean[i, j]
        for m in range(3):
            cov_l[j, m] = cov[i, j, m]
            factor_l[j, m] = factor[i, j, m]
    a, b, c, d, e, f = spans
    for j in range(a):
        sv_l[j] = sv[i, j]
    for j in range(b, c):
        sv_l[j] = sv[i, j]
    for j in range(d, e):
        sv_l[j] = sv[i, j]
    for j in range(f, sv_l.shape[0]):
        sv_l[j] = sv[i, j]


@njit(**KERNEL)
def _store(pose, sv, mean, cov, factor, i, spans, pose_l, sv_l, mean_l, cov_l, factor_l):
    """Copy the chunk's arrays back into environment ``i``'s state (the parts of ``sv`` in
    use, :func:`_spans`)."""
    for j in range(3):
        pose[i, j] = pose_l[j]
        mean[i, j] = mean_l[j]
        for m in range(3):
            cov[i, j, m] = cov_l[j, m]
            factor[i, j, m] = factor_l[j, m]
    a, b, c, d, e, f = spans
    for j in range(a):
        sv[i, j] = sv_l[j]
    for j in range(b, c):
        sv[i, j] = sv_l[j]
    for j in range(d, e):
        sv[i, j] = sv_l[j]
    for j in range(f, sv_l.shape[0]):
        sv[i, j] = sv_l[j]


def _step_envs(tab, ctrl, vehicle, noise, factors, covs, seeds, runs, what, actions, params,
               start, s_start, std0, ahead, pose, sv, extra, mean, cov, factor, obs, reward,
               terminated, truncated, lateral, code):  # fmt: skip
    """Step environment ``i`` by ``actions[i]`` [rad] where ``what[i]`` is STEP, reset it
    where RESET, leave it (all its outputs too) where HOLD.

    A reset puts environment ``i`` at the start pose ``start`` (station ``s_start``) with the
    wheels straight and runs the decision of row 0 (:func:`utpp.kernels.loop.run_periods`).
    A step runs the rest of the period of the environment's row ``k`` with the action in
    place of (``params[P_MODE] == ACT_STEER``) or added to (ACT_RESIDUAL) the controller's
    command, and the decision of row ``k + 1``. Writes the observation, the reward ``-(e^2 +
    w_rate ((delta_k - delta_{k-1}) / dt)^2)`` on the true lateral offset ``e`` of the new
    pose (0 on a reset), ``terminated`` (``|e|`` beyond the lane half width, or the road's
    end reached), ``truncated`` (row ``steps`` reached), the true lateral offset and
    ``code`` (OK, or UKF_FAILED when the filter's covariance stopped being positive
    definite). The environments are processed in chunks, each with its own state arrays.
    """
    n = pose.shape[0]
    steps = int(params[P_STEPS])
    mode = int(params[P_MODE])
    dt = vehicle[kl.V_DT]
    open_end = (not tab.closed) and math.isfinite(tab.length)
    end = tab.length - 1e-9
    samples = max(int(ctrl[kl.C_SAMPLES]), 1)
    chunks = min(n, CHUNKS)
    spans = _spans(vehicle, noise)
    for c in prange(chunks):
        z = np.zeros(3 * samples)
        work = np.zeros((kl.W_SIZE, 3))
        no_rows = np.empty((1, kl.R_SIZE))
        pose_l, sv_l, mean_l = np.empty(3), np.empty(kl.S_SIZE), np.empty(3)
        cov_l, factor_l = np.empty((3, 3)), np.empty((3, 3))
        for i in range(c * n // chunks, (c + 1) * n // chunks):
            if what[i] == HOLD:
                continue
            reset = what[i] == RESET
            code[i] = OK
            prev = 0.0
            if reset:
                kl.start_state(vehicle, factors, start, s_start, pose_l, factor_l, sv_l)
                extra[i, X_STEP] = 0.0
                first, resume = 0, False
            else:
                _load(pose, sv, mean, cov, factor, i, spans, pose_l, sv_l, mean_l, cov_l, factor_l)
                first, resume = int(extra[i, X_STEP]), True
                prev = sv_l[kl.S_APPLIED]
                extra[i, X_STEP] = first + 1
            extra[i, X_PREV_APPLIED] = prev
            pause = first + 1 if resume else 0
            r = kl.run_periods(
                tab, ctrl, vehicle, noise, factors, covs, seeds[i], runs[i], steps, first,
                pause, pause, resume, mode, actions[i], pose_l, mean_l, cov_l, factor_l, sv_l,
                z, work, False, no_rows,
            )  # fmt: skip
            _store(pose, sv, mean, cov, factor, i, spans, pose_l, sv_l, mean_l, cov_l, factor_l)
            if r < 0:
                code[i] = UKF_FAILED
                continue
            station = sv_l[kl.S_STATION]
            e, psi_r = lateral_at(tab, pose_l[0], pose_l[1], station)
            lateral[i] = e
            if reset:
                reward[i] = 0.0
                terminated[i] = False
                truncated[i] = False
            else:
                rate = (sv_l[kl.S_APPLIED] - prev) / dt
                reward[i] = -(e * e + params[P_RATE_WEIGHT] * rate * rate)
                term = abs(e) > params[P_LANE] or (open_end and station >= end)
                terminated[i] = term
                truncated[i] = (not term) and first + 1 >= steps
            _observe(tab, noise, sv_l, cov_l, std0, ahead, e, psi_r, obs, i)


_STEP = BatchKernel(_step_envs)
step_parallel = _STEP.parallel
""":func:`_step_envs` spread over the cores (``prange`` over chunks of environments)."""
step_serial = _STEP.serial
""":func:`_step_envs` on one core, for small batches."""
