"""The closed loop of :mod:`utpp.kernels.loop` paused once per period for a batch of runs,
with the commands supplied from outside (a user's controller, :mod:`utpp.sim.pausing`).

Every run advances by :func:`~utpp.kernels.loop.run_periods`, the one closed loop, exactly
as the Gymnasium environment's steps (:func:`utpp.envs.batch.step_kernels`) do: a start runs the
decision of row 0 and pauses; each later call runs the rest of period ``k`` with the given
command (``ACT_STEER``: actuator limits, vehicle model, noise, row ``k``) and the decision
of row ``k + 1``. The random numbers of run ``first_run + i`` are those of
:func:`utpp.sim.simulate`, so the runs are on common random numbers with the built-in
controllers and do not depend on the batch.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from utpp.kernels import loop as kl
from utpp.kernels.metrics import run_metrics_into

__all__ = ["advance_runs", "finish_runs"]


@njit(cache=True)
def advance_runs(
    tab, ctrl, vehicle, noise, factors, covs, seed, first_run, steps, k, starts, s_starts,
    actions, active, pose, sv, mean, cov, factor, z, work, rows, n_rows,
):  # fmt: skip
    """Period ``k`` of every active run: ``k = -1`` starts the runs (the decision of row 0);
    else the rest of period ``k`` with the command ``actions[i]`` [rad] and the decision of
    row ``k + 1``. A run that ends (row ``steps``, the road's end, a failed UKF) gets its
    row count (``-(j + 1)``: the UKF failed at row ``j``) in ``n_rows`` and leaves
    ``active``. ``rows[i]`` ``(steps + 1, R_SIZE)`` receives run ``i``'s rows."""
    for i in range(pose.shape[0]):
        if not active[i]:
            continue
        run = first_run + i
        if k < 0:
            kl.start_state(vehicle, factors, starts[i], s_starts[i], pose[i], factor[i], sv[i])
            r = kl.run_periods(
                tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, 0, 0, 0, False,
                kl.ACT_NONE, 0.0, pose[i], mean[i], cov[i], factor[i], sv[i], z, work, True,
                rows[i],
            )  # fmt: skip
        else:
            r = kl.run_periods(
                tab, ctrl, vehicle, noise, factors, covs, seed, run, steps, k, k + 1, k + 1,
                True, kl.ACT_STEER, actions[i], pose[i], mean[i], cov[i], factor[i], sv[i], z,
                work, True, rows[i],
            )  # fmt: skip
        if r != 0:
            n_rows[i] = r
            active[i] = False


@njit(cache=True)
def finish_runs(rows, n_rows, params, metrics):
    """The metrics of every run from its rows (as :func:`utpp.kernels.loop.case_block`),
    and NaN in the rows after each run's end."""
    for i in range(rows.shape[0]):
        n = n_rows[i]
        if n < 1:
            continue
        buf = rows[i]
        run_metrics_into(
            buf[:n, kl.R_LATERAL], buf[:n, kl.R_HEADING], buf[:n, kl.R_STEER],
            buf[:n, kl.R_FALLBACK], params[0], params[1], params[2], metrics[i],
        )  # fmt: skip
        for j in range(n, buf.shape[0]):
            for c in range(buf.shape[1]):
                buf[j, c] = np.nan
