"""One compiled call that steps (or resets) N path-tracking environments.

Every environment is one run of the closed loop of :mod:`utpp.kernels.loop`, advanced one
period per call by the function :func:`~utpp.kernels.loop.run_one` runs whole runs with,
:func:`~utpp.kernels.loop.run_periods`: the rest of row ``k``'s period with the agent's
action (actuator limits, vehicle model, noise), then the decision of row ``k + 1`` (the
next observation and reference steering). The random numbers of environment ``i``
are those of run ``runs[i]`` of seed ``seeds[i]``, addressed by ``(seed, run, step, stream,
index)`` exactly as in :func:`utpp.simulate`.

State of environment ``i`` (arrays with a leading axis of N): the run's state of
:func:`~utpp.kernels.loop.run_periods` (true pose, scalars ``S_*``, the UKF's mean and
covariance, the steering law's covariance factor, scratch) and ``extra[i, X_*]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from utpp.kernels import loop as kl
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


@njit(cache=True)
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _observe(tab, noise, sv_i, cov_i, std0, ahead, obs_i):
    """The observation of one environment from its last view (``S_CX .. S_CS``)."""
    cs = sv_i[kl.S_CS]
    e, psi_r = lateral_at(tab, sv_i[kl.S_CX], sv_i[kl.S_CY], cs)
    obs_i[O_LATERAL] = e
    obs_i[O_HEADING] = _wrap(sv_i[kl.S_CYAW] - psi_r)
    obs_i[O_SPEED] = sv_i[kl.S_SPEED]
    if noise[kl.N_UKF] != 0.0:
        for j in range(3):
            obs_i[O_STD + j] = math.sqrt(max(cov_i[j, j], 0.0))
    else:
        for j in range(3):
            obs_i[O_STD + j] = std0[j]
    for j in range(ahead.shape[0]):
        obs_i[OBS_FIXED + j] = frame_at(tab, cs + ahead[j])[4]


def _step_envs(tab, ctrl, vehicle, noise, factors, covs, seeds, runs, what, actions, params,
               start, s_start, std0, ahead, pose, sv, extra, mean, cov, factor, z, work, obs,
               reward, terminated, truncated, lateral, code):  # fmt: skip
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
    definite).
    """
    n = pose.shape[0]
    steps = int(params[P_STEPS])
    mode = int(params[P_MODE])
    dt = vehicle[kl.V_DT]
    open_end = (not tab.closed) and math.isfinite(tab.length)
    end = tab.length - 1e-9
    no_rows = np.empty((1, kl.R_SIZE))
    for i in prange(n):
        if what[i] == HOLD:
            continue
        reset = what[i] == RESET
        pose_i, sv_i, x_i = pose[i], sv[i], extra[i]
        code[i] = OK
        if reset:
            kl.start_state(vehicle, factors, start, s_start, pose_i, factor[i], sv_i)
            x_i[X_STEP], x_i[X_PREV_APPLIED] = 0.0, 0.0
            first, resume = 0, False
        else:
            first, resume = int(x_i[X_STEP]), True
            x_i[X_PREV_APPLIED] = sv_i[kl.S_APPLIED]
            x_i[X_STEP] = first + 1
        pause = first + 1 if resume else 0
        r = kl.run_periods(
            tab, ctrl, vehicle, noise, factors, covs, seeds[i], runs[i], steps, first, pause,
            pause, resume, mode, actions[i], pose_i, mean[i], cov[i], factor[i], sv_i, z[i],
            work[i], False, no_rows,
        )  # fmt: skip
        if r < 0:
            code[i] = UKF_FAILED
            continue
        station = sv_i[kl.S_STATION]
        e = lateral_at(tab, pose_i[0], pose_i[1], station)[0]
        lateral[i] = e
        if reset:
            reward[i] = 0.0
            terminated[i] = False
            truncated[i] = False
        else:
            rate = (sv_i[kl.S_APPLIED] - x_i[X_PREV_APPLIED]) / dt
            reward[i] = -(e * e + params[P_RATE_WEIGHT] * rate * rate)
            term = abs(e) > params[P_LANE] or (open_end and station >= end)
            terminated[i] = term
            truncated[i] = (not term) and first + 1 >= steps
        _observe(tab, noise, sv_i, cov[i], std0, ahead, obs[i])


step_parallel = njit(cache=True, parallel=True)(_step_envs)
""":func:`_step_envs` spread over the cores (``prange`` over the environments)."""
step_serial = njit(cache=True)(_step_envs)
""":func:`_step_envs` on one core, for small batches."""
