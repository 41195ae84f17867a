"""One compiled call that steps (or resets) N path-tracking environments.

Every environment is one run of the closed loop of :mod:`utpp.kernels.loop`, advanced one
period per call by the function :func:`~utpp.kernels.loop.run_one` runs whole runs with,
:func:`~utpp.kernels.loop.periods_of_case`: the rest of row ``k``'s period with the agent's
action (actuator limits, vehicle model, noise), then the decision of row ``k + 1`` (the
next observation and reference steering). As :func:`utpp.sim.simulate`'s blocks, the step
is compiled per case (steering law, noise kind, filter, vehicle model), with only that
case's branches. The random numbers of environment ``i`` are those of run ``runs[i]`` of
seed ``seeds[i]``, addressed by ``(seed, run, step, stream, index)`` exactly as in
:func:`utpp.sim.simulate`.

State of environment ``i`` (arrays with a leading axis of N, read and written in place by
the compiled step): the run's state of :func:`~utpp.kernels.loop.run_periods` (true pose,
scalars ``S_*``, the UKF's mean and covariance, the steering law's covariance factor) and
``extra[i, X_*]``. The step is compiled without numba's reference counting
(:data:`utpp.kernels.jit.KERNEL`), so that its views of these rows cost no atomic count
contended between the threads, and allocates nothing: its scratch is the caller's
(:func:`scratch`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from utpp.kernels import loop as kl
from utpp.kernels.angles import wrap_angle
from utpp.kernels.codes import RoadKind
from utpp.kernels.jit import KERNEL, BatchKernel
from utpp.kernels.road import frame_at, lateral_at

__all__ = ["OBS_FIXED", "X_SIZE", "actions_within", "scratch", "step_kernels"]

# per-environment scalars besides the run's state (utpp.kernels.loop.S_*): the step (row)
# the environment is at, and the steering applied in the period before the last one
X_STEP, X_PREV_APPLIED, X_SIZE = 0, 1, 2
# rows of ``columns``, the info's per-environment values (utpp.envs.core.EnvBatch.info): the
# true lateral offset, and copies of the state's station, reference steering, applied
# steering, command, fallback flag and step, contiguous so that the info is one copy
I_LATERAL, I_STATION, I_REFERENCE, I_STEER, I_COMMAND, I_FALLBACK, I_STEP, I_SIZE = range(8)
# observation layout: lateral offset, heading error, speed, std of x, y, yaw, then curvatures
O_LATERAL, O_HEADING, O_SPEED, O_STD, OBS_FIXED = 0, 1, 2, 3, 6
# params: steps, lane half width, rate weight, action mode (utpp.kernels.loop.ACT_*)
P_STEPS, P_LANE, P_RATE_WEIGHT, P_MODE, P_SIZE = range(5)
# outcome codes per environment
OK, UKF_FAILED = 0, 1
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
def actions_within(actions, limit):
    """Whether every action [rad] is within ``[-limit, limit]`` (and so finite): the check
    of a step's actions in one pass, without the temporary arrays of NumPy's."""
    for i in range(actions.shape[0]):  # noqa: SIM110 (numba compiles no generator in all())
        if not abs(actions[i]) <= limit:
            return False
    return True


@njit(**KERNEL)
def _columns(sv_i, extra, i, columns):
    """Environment ``i``'s values of the info from its state (column ``i`` of ``columns``,
    rows ``I_STATION .. I_STEP``)."""
    columns[I_STATION, i] = sv_i[kl.S_STATION]
    columns[I_REFERENCE, i] = sv_i[kl.S_COMMAND]
    columns[I_STEER, i] = sv_i[kl.S_APPLIED]
    columns[I_COMMAND, i] = sv_i[kl.S_USED]
    columns[I_FALLBACK, i] = sv_i[kl.S_FALLBACK]
    columns[I_STEP, i] = extra[i, X_STEP]


def _step_function(key: tuple[int, int, bool, int]) -> Any:
    """The step of the case ``key = (law, kind, use_ukf, model)``
    (:func:`utpp.kernels.loop.case_codes`) as a Python closure, for
    :class:`~utpp.kernels.jit.BatchKernel` to compile (:func:`step_kernels`): the codes of
    :func:`utpp.kernels.loop.periods_of_case` are constants of the closure (as in
    :func:`utpp.kernels.loop.case_block`), so numba compiles only the case's branches, and
    its on-disk cache keys each case apart (closures by their cells' values)."""

    def step_envs(tab, ctrl, vehicle, noise, factors, covs, seeds, runs, resets, holds, actions,
                  params, start, s_start, std0, ahead, pose, sv, extra, mean, cov, factor,
                  obs, reward, terminated, truncated, columns, code, z, work, no_rows):  # fmt: skip
        law, kind, use_ukf, model = key[0], key[1], key[2], key[3]
        n = pose.shape[0]
        steps = int(params[P_STEPS])
        mode = int(params[P_MODE])
        dt = vehicle[kl.V_DT]
        open_end = (not tab.closed) and math.isfinite(tab.length)
        end = tab.length - 1e-9
        chunks = min(n, z.shape[0])
        for c in prange(chunks):
            z_c, work_c = z[c], work[c]
            for j in range(z_c.shape[0]):  # the scratch starts from zeros, as if allocated
                z_c[j] = 0.0
            for j in range(work_c.shape[0]):
                for m in range(3):
                    work_c[j, m] = 0.0
            for i in range(c * n // chunks, (c + 1) * n // chunks):
                reset = resets[i]
                if holds[i] and not reset:
                    continue
                # the environment's own rows, in place: without reference counting (this
                # function is compiled without it) a view costs nothing
                pose_i, sv_i, mean_i, cov_i = pose[i], sv[i], mean[i], cov[i]
                factor_i = factor[i]
                code[i] = OK
                prev = 0.0
                if reset:
                    kl.start_state(vehicle, factors, start, s_start, pose_i, factor_i, sv_i)
                    extra[i, X_STEP] = 0.0
                    first, resume = 0, False
                else:
                    first, resume = int(extra[i, X_STEP]), True
                    prev = sv_i[kl.S_APPLIED]
                    extra[i, X_STEP] = first + 1
                extra[i, X_PREV_APPLIED] = prev
                pause = first + 1 if resume else 0
                r = kl.periods_of_case(
                    law, kind, use_ukf, model, tab, ctrl, vehicle, noise, factors, covs,
                    seeds[i], runs[i], steps, first, pause, pause, resume, mode, actions[i],
                    pose_i, mean_i, cov_i, factor_i, sv_i, z_c, work_c, False, no_rows,
                )  # fmt: skip
                _columns(sv_i, extra, i, columns)
                if r < 0:
                    code[i] = UKF_FAILED
                    continue
                station = sv_i[kl.S_STATION]
                e, psi_r = lateral_at(tab, pose_i[0], pose_i[1], station)
                columns[I_LATERAL, i] = e
                if reset:
                    reward[i] = 0.0
                    terminated[i] = False
                    truncated[i] = False
                else:
                    rate = (sv_i[kl.S_APPLIED] - prev) / dt
                    reward[i] = -(e * e + params[P_RATE_WEIGHT] * rate * rate)
                    term = abs(e) > params[P_LANE] or (open_end and station >= end)
                    terminated[i] = term
                    truncated[i] = (not term) and first + 1 >= steps
                _observe(tab, noise, sv_i, cov_i, std0, ahead, e, psi_r, obs, i)

    return step_envs


_KERNELS: dict[tuple[int, int, bool, int], BatchKernel] = {}


def step_kernels(ctrl: np.ndarray, noise: np.ndarray, vehicle: np.ndarray) -> BatchKernel:
    """The compiled steps of the case of ``ctrl``, ``noise`` and ``vehicle`` (the arrays of
    :func:`utpp.sim.simulate.loop_data`), made once per process: on one core
    (:attr:`~utpp.kernels.jit.BatchKernel.serial`) and on all (``parallel``, ``prange`` over
    chunks of environments), compiled without reference counting.

    Each is called as ``kernel(tab, ctrl, vehicle, noise, factors, covs, seeds, runs, resets,
    holds, actions, params, start, s_start, std0, ahead, pose, sv, extra, mean, cov, factor, obs,
    reward, terminated, truncated, columns, code, z, work, no_rows)`` and steps environment
    ``i`` by ``actions[i]`` [rad], or resets it where ``resets[i]``, or else leaves it (all
    its outputs too) where ``holds[i]``. The state of environment ``i`` (``pose[i]``,
    ``sv[i]``, ``mean[i]``, ``cov[i]``, ``factor[i]``, ``extra[i]``) is read and written in
    place. ``z`` ``(chunks, 3 max(K, 1))``, ``work`` ``(chunks, W_SIZE, 3)`` and ``no_rows``
    ``(1, R_SIZE)`` are scratch (:func:`scratch`): the environments are processed in
    ``min(N, chunks)`` chunks, each with its own scratch rows.

    A reset puts environment ``i`` at the start pose ``start`` (station ``s_start``) with the
    wheels straight and runs the decision of row 0 (:func:`utpp.kernels.loop.run_periods`).
    A step runs the rest of the period of the environment's row ``k`` with the action in
    place of (``params[P_MODE] == ACT_STEER``) or added to (ACT_RESIDUAL) the controller's
    command, and the decision of row ``k + 1``. Writes the observation, the reward ``-(e^2 +
    w_rate ((delta_k - delta_{k-1}) / dt)^2)`` on the true lateral offset ``e`` of the new
    pose (0 on a reset), ``terminated`` (``|e|`` beyond the lane half width, or the road's
    end reached), ``truncated`` (row ``steps`` reached), ``columns`` ``(I_SIZE, N)`` (the
    true lateral offset, and the info's values from the state) and ``code`` (OK, or
    UKF_FAILED when the filter's covariance stopped being positive definite).
    """
    key = kl.case_codes(
        ctrl[kl.C_TYPE], noise[kl.N_KIND], noise[kl.N_UKF] != 0.0, vehicle[kl.V_MODEL]
    )
    kernels = _KERNELS.get(key)
    if kernels is None:
        kernels = _KERNELS[key] = BatchKernel(_step_function(key), _nrt=False)
    return kernels


def scratch(ctrl: np.ndarray, num_envs: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scratch arrays ``(z, work, no_rows)`` of :func:`step_kernels` for ``num_envs``
    environments: one row of ``z`` and ``work`` per chunk (at most :data:`CHUNKS`)."""
    chunks = max(1, min(int(num_envs), CHUNKS))
    samples = max(int(ctrl[kl.C_SAMPLES]), 1)
    return (
        np.zeros((chunks, 3 * samples)),
        np.zeros((chunks, kl.W_SIZE, 3)),
        np.empty((1, kl.R_SIZE)),
    )
