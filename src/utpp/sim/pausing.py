"""Simulate with a user's controller: the compiled loop paused once per period for all runs.

:func:`simulate_paused` is what :func:`utpp.sim.simulate.simulate` runs for a
:class:`~utpp.controllers.python.PythonController`: per period one call of the user's
``steer`` on an :class:`~utpp.controllers.python.Observation` of every run, then one
compiled call (:func:`utpp.kernels.pausing.advance_runs`) that applies the commands and
takes every run to its next decision. The runs' random numbers are those of the built-in
controllers' runs (common random numbers) and of no other run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from utpp.controllers.python import ControllerFailed, Observation, PythonController
from utpp.kernels import loop as kl
from utpp.kernels.pausing import advance_runs, finish_runs
from utpp.roads.base import Road

__all__ = ["simulate_paused"]


def _runs_text(runs: NDArray[np.int64]) -> str:
    shown = ", ".join(str(int(r)) for r in runs[:5])
    return f"run {shown}" if runs.size == 1 else f"runs {shown}" + (" ..." if runs.size > 5 else "")


def _check_steering(
    controller: PythonController,
    out: Any,
    runs: int,
    active: NDArray[np.bool_],
    run_ids: NDArray[np.int64],
    k: int,
    dt: float,
) -> NDArray[np.float64]:
    """The user's steering as a float64 ``(runs,)`` array within the limit, or
    :class:`ControllerFailed` naming the controller, the period and the runs."""
    where = f"controller {controller.name} ({controller.entry}), period {k} (t = {k * dt:g} s)"
    expected = f"expected ({runs},) real angles [rad] for {_runs_text(run_ids[active])}"
    if out is None or isinstance(out, str | bytes | Mapping) or not hasattr(out, "__len__"):
        # None, a number, a string, a dict, a generator: not one angle per run
        raise ControllerFailed(f"{where}: steer returned {type(out).__name__}, {expected}")
    try:
        raw = np.asarray(out)
    except (TypeError, ValueError) as exc:
        raise ControllerFailed(
            f"{where}: steer returned {type(out).__name__}, not numbers ({exc}); {expected}"
        ) from None
    if raw.dtype.kind not in "iuf":  # bools, complex numbers, strings, objects
        raise ControllerFailed(
            f"{where}: steer returned {type(out).__name__} of dtype {raw.dtype}, {expected}"
        )
    angle = raw.astype(np.float64)
    if angle.shape != (runs,):
        raise ControllerFailed(
            f"{where}: steer returned {type(out).__name__} of shape {angle.shape}, {expected}"
        )
    bad = active & ~np.isfinite(angle)
    if np.any(bad):
        raise ControllerFailed(
            f"{where}: steer returned {angle[bad][0]!r} (not finite) for {_runs_text(run_ids[bad])}"
        )
    limit = controller.steer_limit
    return np.where(active, np.clip(angle, -limit, limit), 0.0)


def simulate_paused(
    controller: PythonController,
    road: Road,
    data: Any,
    seed: int,
    first_run: int,
    steps: int,
    starts: NDArray[np.float64],
    s_starts: NDArray[np.float64],
    rows: NDArray[np.float64],
    n_rows: NDArray[np.int64],
    metrics: NDArray[np.float64],
    params: NDArray[np.float64],
) -> None:
    """Run the user's controller over the runs (arguments as the compiled loop's in
    :func:`utpp.sim.simulate.simulate`, ``data`` its :class:`~utpp.sim.simulate.LoopData`);
    fills ``n_rows``, ``metrics`` and the kept runs' ``rows``.

    Raises
    ------
    ControllerFailed
        The user's ``__init__``, ``reset`` or ``steer`` raised, or ``steer`` returned a
        wrong shape or a non-finite angle for a running run: naming the controller, the
        period and the runs. Nothing is returned half.
    """
    runs = n_rows.shape[0]
    dt, v0 = float(data.vehicle[kl.V_DT]), float(data.vehicle[kl.V_SPEED])
    user = controller.instance()
    try:
        user.reset(runs, road, dict(controller.experiment))
    except (Exception, SystemExit) as exc:
        raise ControllerFailed(
            f"controller {controller.name} ({controller.entry}): reset raised "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    full = np.empty((runs, steps + 1, kl.R_SIZE))
    pose, sv = np.zeros((runs, 3)), np.zeros((runs, kl.S_SIZE))
    mean, cov, factor = np.zeros((runs, 3)), np.zeros((runs, 3, 3)), np.zeros((runs, 3, 3))
    z, work = np.zeros(3), np.zeros((kl.W_SIZE, 3))
    active = np.ones(runs, dtype=np.bool_)
    actions = np.zeros(runs)
    run_ids = np.arange(first_run, first_run + runs, dtype=np.int64)
    speed = np.full(runs, v0)
    profiled = data.vehicle[kl.V_PROFILE] > 0.0  # the actual speed, as the compiled laws'
    use_ukf = data.noise[kl.N_UKF] != 0.0
    own = np.broadcast_to(controller.covariance.matrix, (runs, 3, 3))
    args = (data.table, data.ctrl, data.vehicle, data.noise, data.factors, data.covs, seed,
            first_run, steps)  # fmt: skip
    advance_runs(*args, -1, starts, s_starts, actions, active, pose, sv, mean, cov, factor, z,
                 work, full, n_rows)  # fmt: skip
    threads = numba.get_num_threads()
    # one period's road queries are too short to pay for the thread pool (on shared cores
    # its threads wait for a core): the user's steer runs the parallel kernels on one
    numba.set_num_threads(1)
    try:
        for k in range(steps + 1):
            if not np.any(active):
                break
            obs = Observation(
                t=k * dt,
                period=k,
                pose=sv[:, kl.S_CX : kl.S_CYAW + 1].copy(),
                covariance=cov.copy() if use_ukf else own.copy(),
                speed=sv[:, kl.S_SPEED].copy() if profiled else speed.copy(),
                steering=sv[:, kl.S_APPLIED].copy(),
                station=sv[:, kl.S_CS].copy(),
                active=active.copy(),
                runs=run_ids.copy(),
            )
            try:
                out = user.steer(obs)
            except (Exception, SystemExit) as exc:
                raise ControllerFailed(
                    f"controller {controller.name} ({controller.entry}), period {k} "
                    f"(t = {k * dt:g} s): steer raised {type(exc).__name__}: {exc} for "
                    f"{_runs_text(run_ids[active])}"
                ) from exc
            actions = _check_steering(controller, out, runs, active, run_ids, k, dt)
            advance_runs(*args, k, starts, s_starts, actions, active, pose, sv, mean, cov, factor,
                         z, work, full, n_rows)  # fmt: skip
    finally:
        numba.set_num_threads(threads)
    finish_runs(full, n_rows, params, metrics)
    rows[:] = full[: rows.shape[0]]
