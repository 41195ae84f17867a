"""Batched closed-loop simulation: all Monte Carlo runs of an experiment, compiled.

:func:`simulate` validates its arguments, turns the road, controller, vehicle and noise into
the flat data of the compiled loop (:mod:`utpp.kernels.loop`) and runs it over the runs in
chunks, on all cores. The loop computes every run's metrics (:class:`utpp.sim.metrics.RunMetrics`)
as the run ends, once, from a scratch array of that run. It returns the trajectories with
those metrics (:class:`SimulationResult`; with ``keep_runs=K`` the trajectories of the first
``K`` runs only, the metrics of all) or, with ``trajectories=False``, only the metrics: the
memory then grows with the runs kept, not with the runs simulated times the steps.

Reproducibility
---------------
Every random number of run ``k`` is a pure function of ``(seed, k, step, stream, index)``
(Philox4x64-10, :mod:`utpp.kernels.rng`): the noise (stream 0, three normals per step: the
paper's redraw, or the true pose's process noise, the same numbers, so controllers and noise
models share common random numbers), MC-PP's samples (stream 1), the pose measurements
(stream 2) and the road detection errors (stream 3, one triple per block of held steps).
Run ``k``'s numbers, and so its trajectory, are the same bytes whatever the number of runs
simulated with it, the chunk size, the number of threads or processes.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers import Steering
from utpp.controllers.compiled import controller_vector
from utpp.controllers.python import PythonController
from utpp.errors import ParameterError, TooLargeError
from utpp.frames import as_poses
from utpp.kernels import control as kc
from utpp.kernels import loop as kl
from utpp.kernels.codes import VehicleModel
from utpp.kernels.road import RoadTable
from utpp.roads.base import Road
from utpp.roads.table import build_table, start_stations
from utpp.sim.metrics import (
    LANE_HALF_WIDTH,
    SETTLE_BAND,
    RunMetrics,
    metrics_from_columns,
    run_metrics,
)
from utpp.sim.pausing import simulate_paused
from utpp.sim.progress import compile_notice, runs_done
from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters
from utpp.vehicles.kinematic import Actuator, Vehicle
from utpp.vehicles.speed_profile import SpeedProfile

__all__ = [
    "Controller",
    "SimulationResult",
    "TooLargeError",
    "available_memory",
    "result_metrics",
    "simulate",
]

"""Default settling band [m] and lane half width [m] of the streamed metrics."""


class Controller(Protocol):
    """Anything that steers a batch of rear-axle poses."""

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering: ...


@dataclass(frozen=True)
class SimulationResult:
    """Trajectories of Monte Carlo runs of up to ``steps`` periods each, and their metrics.

    The arrays hold the first :attr:`kept_runs` runs: all :attr:`runs` runs unless
    :func:`simulate` was given ``keep_runs``; :attr:`metrics` covers every run. Row ``j`` of
    every array belongs to ``t = j dt``: the pose then (after the noise redraw,
    when noise is on) and the steering computed from it. A run on an open road ends at the
    first row whose station reaches the road's end; its later rows are NaN (False for
    ``fallback``) and :attr:`rows` holds the number of valid rows of each run.

    Attributes
    ----------
    poses : ndarray, shape (kept_runs, steps + 1, 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad]; yaw is not wrapped.
    steer : ndarray, shape (kept_runs, steps + 1)
        Steering angle [rad] applied from each pose.
    lateral : ndarray, shape (kept_runs, steps + 1)
        Signed lateral offset [m] of each pose from the road, left positive.
    heading_error : ndarray, shape (kept_runs, steps + 1)
        Yaw minus the road heading at the nearest road point, wrapped to [-pi, pi) [rad].
    fallback : ndarray of bool, shape (kept_runs, steps + 1)
        Where the controller used the look-ahead fallback.
    dt : float
        Period ``T`` [s].
    seed : int
        Root seed.
    first_run : int
        Index of the first run of this batch.
    command : ndarray, shape (kept_runs, steps + 1), or None
        The controller's command [rad] where an actuator changed it into :attr:`steer`.
    speed : ndarray, shape (kept_runs, steps + 1), or None
        The speed [m/s] applied after each row (regulated, the speed profile's, or through
        the speed actuator); None at constant speed.
    observed : ndarray, shape (kept_runs, steps + 1, 3), or None
        The pose the controller was given (measurement model: the perceived measurement, or
        the filter's mean with an estimator); None when it saw the true pose.
    estimate_cov : ndarray, shape (kept_runs, steps + 1, 3, 3), or None
        The filter's covariance [m^2, m^2, rad^2] with an estimator, else None.
    station : ndarray, shape (kept_runs, steps + 1), or None
        Road station [m] of each pose.
    rows : ndarray of int64, shape (kept_runs,), or None
        Valid rows of each kept run (None: all).
    metrics : RunMetrics or None
        The per-run metrics of all :attr:`runs` runs, computed by the loop as each run ended
        (:func:`simulate` always sets them; None in a result built by hand).
    """

    poses: NDArray[np.float64]
    steer: NDArray[np.float64]
    lateral: NDArray[np.float64]
    heading_error: NDArray[np.float64]
    fallback: NDArray[np.bool_]
    dt: float
    seed: int
    first_run: int = 0
    command: NDArray[np.float64] | None = None
    speed: NDArray[np.float64] | None = None
    observed: NDArray[np.float64] | None = None
    estimate_cov: NDArray[np.float64] | None = None
    station: NDArray[np.float64] | None = None
    rows: NDArray[np.int64] | None = None
    metrics: RunMetrics | None = None

    @property
    def runs(self) -> int:
        """Number of runs simulated (those of :attr:`metrics`, else those of the arrays)."""
        return self.poses.shape[0] if self.metrics is None else self.metrics.runs

    @property
    def kept_runs(self) -> int:
        """Number of runs whose rows the arrays hold: runs ``0 .. kept_runs - 1`` of the
        batch."""
        return self.poses.shape[0]

    @property
    def steps(self) -> int:
        """Number of periods of the longest run."""
        return self.poses.shape[1] - 1

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times ``j dt`` [s], shape (steps + 1,)."""
        return np.arange(self.steps + 1, dtype=np.float64) * self.dt

    @property
    def row_counts(self) -> NDArray[np.int64]:
        """Valid rows of each kept run, shape (kept_runs,)."""
        if self.rows is None:
            return np.full(self.kept_runs, self.steps + 1, dtype=np.int64)
        return self.rows

    @property
    def fallback_count(self) -> NDArray[np.int64]:
        """Number of rows per kept run that used the look-ahead fallback, shape
        (kept_runs,)."""
        return self.fallback.sum(axis=1)


def available_memory() -> int:
    """Bytes of memory available to new allocations (``MemAvailable`` of /proc/meminfo, or
    the free physical pages where that file does not exist)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def check_memory(
    runs: int, steps: int, kept: int, samples: int = 0, every_run: bool = False
) -> None:
    """Refuse, before allocating, a batch whose arrays would not fit in the available memory
    (the ``kept`` runs' trajectories twice: the loop's rows and the result's arrays;
    ``samples``: MC-PP's samples per step, 0 for the other controllers; ``every_run``: a
    user's controller, whose paused loop keeps the rows of every run whatever is kept, so
    that keeping fewer trajectories is no remedy).

    Raises
    ------
    TooLargeError
    """
    import numba

    need = runs * (kl.N_METRICS + 8) * 8
    trajectories = kept > 0
    if trajectories:
        need += 2 * kept * (steps + 1) * kl.R_SIZE * 8
    need += numba.get_num_threads() * ((steps + 1) * kl.R_SIZE + 3 * samples) * 8
    have = available_memory()
    if need > 0.8 * have:
        if every_run:
            what = f"the trajectories of all {runs} runs, which a Python controller's loop keeps"
        elif kept == runs:
            what = f"the trajectories of {runs} runs"
        elif kept:
            what = f"metrics, and the trajectories of {kept} runs"
        else:
            what = "metrics only"
        raise TooLargeError(
            f"runs = {runs}, steps = {steps}"
            + (f", mc-pp samples = {samples}" if samples else "")
            + f": the simulation ({what}) needs about {need / 2**30:.1f} GiB, and "
            f"{have / 2**30:.1f} GiB are available",
            kept,
            fewer_trajectories=not every_run,
        )


def _check(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ParameterError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class LoopData:
    """Everything the compiled loop needs, built once per simulation (see
    :func:`loop_data`)."""

    table: RoadTable
    ctrl: NDArray[np.float64]
    vehicle: NDArray[np.float64]
    noise: NDArray[np.float64]
    factors: NDArray[np.float64]
    covs: NDArray[np.float64]


def delay_periods(name: str, delay: float, dt: float) -> int:
    """A dead time ``delay`` [s] in whole periods of ``dt`` [s] (to 1e-6), at most
    :data:`utpp.kernels.loop.MAX_DELAY`; else :class:`ParameterError` naming ``name``."""
    ok = isinstance(delay, int | float) and not isinstance(delay, bool)
    if not (ok and math.isfinite(delay) and delay >= 0.0):
        raise ParameterError(f"{name} must be a finite number >= 0 s, got {delay!r}")
    periods = delay / dt
    if abs(periods - round(periods)) > 1e-6 or round(periods) > kl.MAX_DELAY:
        raise ParameterError(
            f"{name} = {delay!r}: must be a whole number of periods dt = {dt!r} s, at most "
            f"{kl.MAX_DELAY}"
        )
    return round(periods)


def loop_data(
    road: Road,
    controller: object,
    vehicle: Vehicle,
    dt: float,
    noise: PaperNoise | MeasurementNoise | None = None,
    actuator: Actuator | None = None,
    estimator: UkfParameters | None = None,
    speed_profile: SpeedProfile | None = None,
    localization_delay: float = 0.0,
) -> LoopData:
    """The flat arrays of the compiled loop for this road, controller, vehicle and noise
    (the speed profile's speeds after the vehicle vector's fixed slots, ``kl.V_SIZE``)."""
    table = build_table(road)
    ctrl, own = controller_vector(controller)
    if speed_profile is not None and not isinstance(speed_profile, SpeedProfile):
        raise ParameterError(f"speed_profile must be a SpeedProfile, got {speed_profile!r}")
    view_delay = delay_periods("localization_delay", localization_delay, dt)
    ds, speeds = speed_profile.speeds(table) if speed_profile is not None else (0.0, None)
    v = np.zeros(kl.V_SIZE + (0 if speeds is None else speeds.size))
    if speeds is not None:
        v[kl.V_PROFILE], v[kl.V_PROFILE_STEP] = speeds.size, ds
        v[kl.V_SIZE :] = speeds
    v[kl.V_MODEL] = float(VehicleModel[vehicle.model.upper()])  # "paper" -> PAPER
    v[kl.V_WHEELBASE], v[kl.V_SPEED], v[kl.V_DT] = vehicle.wheelbase, vehicle.speed, dt
    v[kl.V_MAX_STEER] = v[kl.V_MAX_RATE] = math.inf
    v[kl.V_MIN_SPEED] = 0.5
    if vehicle.parameters is not None and vehicle.dynamic:
        v[kl.V_DYN : kl.V_STEER_TAU] = vehicle.parameters.vector()
    if actuator is not None:
        v[kl.V_ACTUATOR] = 1.0
        if actuator.max_steer is not None:
            v[kl.V_MAX_STEER] = actuator.max_steer
        if actuator.max_steer_rate is not None:
            v[kl.V_MAX_RATE] = actuator.max_steer_rate
        v[kl.V_MIN_RADIUS] = actuator.regulated_min_radius
        v[kl.V_MIN_SPEED] = actuator.regulated_min_speed
        steer_delay, speed_delay = actuator.delay_periods(dt)
        v[kl.V_STEER_TAU], v[kl.V_STEER_DELAY] = actuator.steer_time_constant, steer_delay
        v[kl.V_SPEED_TAU], v[kl.V_SPEED_DELAY] = actuator.speed_time_constant, speed_delay
        v[kl.V_MAX_ACCEL] = v[kl.V_MAX_BRAKE] = math.inf
        if actuator.max_acceleration is not None:
            v[kl.V_MAX_ACCEL] = actuator.max_acceleration
        if actuator.max_braking is not None:
            v[kl.V_MAX_BRAKE] = actuator.max_braking
        v[kl.V_SPEED_ACTUATOR] = 1.0 if actuator.shapes_speed else 0.0
    n = np.zeros(kl.N_SIZE)
    n[kl.N_HOLD] = 1.0
    n[kl.N_MEAS_EVERY] = 1.0
    n[kl.N_LOC_DELAY] = view_delay
    factors = np.zeros((4, 3, 3))
    covs = np.zeros((3, 3, 3))
    factors[0] = own
    if isinstance(noise, PaperNoise):
        n[kl.N_KIND] = kl.PAPER_NOISE
        n[kl.N_LATERAL_LIMIT] = noise.lateral_limit
        factors[1] = noise.covariance.factor
    elif isinstance(noise, MeasurementNoise):
        n[kl.N_KIND] = kl.MEASUREMENT_NOISE
        n[kl.N_HOLD] = noise.hold_steps(dt)
        factors[1] = noise.process.factor
        factors[2] = noise.vehicle.factor
        factors[3] = noise.road.factor
    elif noise is not None:
        raise ParameterError(f"noise must be a PaperNoise or a MeasurementNoise, got {noise!r}")
    if estimator is not None:
        if not isinstance(noise, MeasurementNoise):
            raise ParameterError("an estimator needs noise=MeasurementNoise(...) (a measured pose)")
        n[kl.N_UKF] = 1.0
        sp = estimator.sigma_points
        n[kl.N_UT_ALPHA], n[kl.N_UT_BETA], n[kl.N_UT_KAPPA] = sp.alpha, sp.beta, sp.kappa
        n[kl.N_MEAS_EVERY] = estimator.measurement_every
        covs[0] = estimator.process_cov
        covs[1] = estimator.measurement_cov
        # prior at row 0: the first measurement, with Sigma_V + Sigma_R + Q (Q keeps it
        # positive definite when a measurement variance is 0, as the paper's sigma_x)
        covs[2] = noise.vehicle.matrix + noise.road.matrix + estimator.process_cov
    return LoopData(table, ctrl, v, n, factors, covs)


@overload
def simulate(
    road: Road,
    controller: object,
    vehicle: Vehicle,
    *,
    start: ArrayLike,
    dt: float,
    steps: int,
    runs: int = ...,
    seed: int = ...,
    noise: PaperNoise | MeasurementNoise | None = ...,
    first_run: int = ...,
    actuator: Actuator | None = ...,
    estimator: UkfParameters | None = ...,
    speed_profile: SpeedProfile | None = ...,
    localization_delay: float = ...,
    trajectories: Literal[True] = ...,
    keep_runs: int | None = ...,
    settle_band: float = ...,
    lane_half_width: float = ...,
    progress: Callable[[int, int], None] | None = ...,
) -> SimulationResult: ...


@overload
def simulate(
    road: Road,
    controller: object,
    vehicle: Vehicle,
    *,
    start: ArrayLike,
    dt: float,
    steps: int,
    runs: int = ...,
    seed: int = ...,
    noise: PaperNoise | MeasurementNoise | None = ...,
    first_run: int = ...,
    actuator: Actuator | None = ...,
    estimator: UkfParameters | None = ...,
    speed_profile: SpeedProfile | None = ...,
    localization_delay: float = ...,
    trajectories: Literal[False],
    keep_runs: None = ...,
    settle_band: float = ...,
    lane_half_width: float = ...,
    progress: Callable[[int, int], None] | None = ...,
) -> RunMetrics: ...


def simulate(
    road: Road,
    controller: object,
    vehicle: Vehicle,
    *,
    start: ArrayLike,
    dt: float,
    steps: int,
    runs: int = 1,
    seed: int = 0,
    noise: PaperNoise | MeasurementNoise | None = None,
    first_run: int = 0,
    actuator: Actuator | None = None,
    estimator: UkfParameters | None = None,
    speed_profile: SpeedProfile | None = None,
    localization_delay: float = 0.0,
    trajectories: bool = True,
    keep_runs: int | None = None,
    settle_band: float = SETTLE_BAND,
    lane_half_width: float = LANE_HALF_WIDTH,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult | RunMetrics:
    """Simulate the closed loop for a batch of runs (compiled, parallel over runs).

    Each period: steer from the pose (or, with :class:`~utpp.uncertainty.noise.MeasurementNoise`,
    from
    the perceived measurement or the UKF's mean), apply the actuator limits, move by the
    vehicle model, then redraw the pose by eq. 46 (:class:`~utpp.uncertainty.noise.PaperNoise`) or
    add
    process noise to the true pose. The road station of every run is tracked from step to
    step. A run on an open road ends at the road's end (the look-ahead runs on the road's
    tangent extension up to there, so the steering stays continuous).

    Parameters
    ----------
    road : Road
        A :class:`~utpp.roads.Line`, :class:`~utpp.roads.Circle` or
        :class:`~utpp.roads.curve.CurveRoad`.
    controller : PurePursuit, UnscentedPurePursuit, MonteCarloPurePursuit,
        ConfidencePurePursuit or Stanley
    vehicle : Vehicle
    start : array_like, shape (3,) or (runs, 3)
        Start rear-axle pose(s) ``(x, y, yaw)`` [m, m, rad].
    dt : float
        Period ``T`` [s], > 0.
    steps : int
        Number of periods, >= 1.
    runs : int
        Number of Monte Carlo runs, >= 1.
    seed : int
        Root seed, ``0 <= seed < 2**63``.
    noise : PaperNoise or MeasurementNoise, optional
    first_run : int
        Index of the first run (to simulate a slice of a larger experiment).
    actuator : Actuator, optional
        Steering, steering-rate and speed limits applied after the controller.
    estimator : UkfParameters, optional
        A pose UKF in the loop; needs ``noise`` to be a MeasurementNoise. UTPP, MC-PP, CI-PP
        and the adaptive look-ahead's ``k_sigma`` term then use its covariance.
    speed_profile : SpeedProfile, optional
        The speed commanded along the road (:class:`~utpp.vehicles.speed_profile.SpeedProfile`,
        computed once on this road): the profile's speed at the station the controller sees,
        through the actuator's speed dead time, lag and limits; the steering law is given the
        actual speed. Runs start at the profile's speed. Default: ``vehicle.speed`` throughout.
    localization_delay : float
        Dead time [s] of the pose the controller sees (whole periods of ``dt``, at most
        :data:`utpp.kernels.loop.MAX_DELAY`): the view of that many periods ago (with an
        estimator: the filter is corrected with the measurement of that many periods ago),
        the start pose before that.
    trajectories : bool
        False: return only the per-run metrics (memory independent of ``steps``).
    keep_runs : int, optional
        With trajectories: keep the rows of the first ``min(keep_runs, runs)`` runs only
        (>= 1; e.g. the runs a figure draws); the metrics still cover every run. Their arrays
        are those of a full result cut to its first runs (the same ``steps``, the longest run
        of the whole batch). Default: all runs.
    settle_band, lane_half_width : float
        [m], for the metrics (:func:`utpp.sim.metrics.run_metrics`).
    progress : callable, optional
        Called as ``progress(new_runs, runs)`` after each chunk of runs (about 0.5 s);
        default :func:`utpp.sim.progress.runs_done` (a terminal's progress line, if one is
        active).

    Returns
    -------
    SimulationResult (with its :attr:`~SimulationResult.metrics`), or RunMetrics with
    ``trajectories=False``
    """
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt must be a finite number > 0 s, got {dt!r}")
    steps = _check("steps", steps, 1)
    runs = _check("runs", runs, 1)
    seed = _check("seed", seed, 0)
    first_run = _check("first_run", first_run, 0)
    if seed >= 2**63:
        raise ParameterError(f"seed must be < 2**63, got {seed!r}")
    for name, value in (("settle_band", settle_band), ("lane_half_width", lane_half_width)):
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} must be a finite number > 0 m, got {value!r}")
    kept = 0
    if trajectories:
        kept = runs if keep_runs is None else min(_check("keep_runs", keep_runs, 1), runs)
    elif keep_runs is not None:
        raise ParameterError("keep_runs needs trajectories=True (trajectories=False keeps none)")
    data = loop_data(
        road, controller, vehicle, float(dt), noise, actuator, estimator, speed_profile,
        localization_delay,
    )  # fmt: skip
    paused = isinstance(controller, PythonController)  # its loop keeps every run's rows
    check_memory(runs, steps, runs if paused else kept, int(data.ctrl[kc.C_SAMPLES]), paused)
    q = as_poses(start, "start")
    if q.ndim == 1:  # one start for every run: its station found once, not sorted out of runs
        starts = np.broadcast_to(q, (runs, 3))
        s_starts = np.repeat(start_stations(data.table, q[None, :]), runs)
    elif q.shape == (runs, 3):
        starts = q
        s_starts = start_stations(data.table, starts)
    else:
        raise ParameterError(
            f"start must have shape (3,) or (runs, 3) = ({runs}, 3), got {q.shape}"
        )
    rows = np.empty((kept, steps + 1, kl.R_SIZE))
    n_rows = np.empty(runs, dtype=np.int64)
    metrics = np.empty((runs, kl.N_METRICS))
    params = np.array([float(dt), float(settle_band), float(lane_half_width)])
    if isinstance(controller, PythonController):  # a user's: the loop pauses every period
        simulate_paused(
            controller, road, data, seed, first_run, steps, starts, s_starts, rows, n_rows,
            metrics, params,
        )  # fmt: skip
    else:
        _run_chunks(
            data, seed, first_run, steps, starts, s_starts, rows, n_rows, metrics, params,
            runs_done if progress is None else progress,
        )  # fmt: skip
    if np.any(n_rows < 1):
        k = int(np.argmax(n_rows < 1))
        raise ParameterError(
            f"run {first_run + k}: the UKF's covariance is not positive definite at step "
            f"{-int(n_rows[k]) - 1} (even with a jitter of 1e-12 of its trace); check "
            "[estimator] and the measurement covariances"
        )
    per_run = metrics_from_columns(metrics, n_rows, float(dt), settle_band, lane_half_width)
    if not trajectories:
        return per_run
    return _result(rows, n_rows, per_run, data, float(dt), seed, first_run, noise, actuator)


def _run_chunks(
    data: LoopData,
    seed: int,
    first_run: int,
    steps: int,
    starts: NDArray[np.float64],
    s_starts: NDArray[np.float64],
    rows: NDArray[np.float64],
    n_rows: NDArray[np.int64],
    metrics: NDArray[np.float64],
    params: NDArray[np.float64],
    progress: Callable[[int, int], None],
) -> None:
    """The compiled loop over chunks of runs of about half a second each, so that an
    interrupt (Ctrl-C) is served within about a second."""
    runs, kept = n_rows.shape[0], rows.shape[0]
    chunk, done = 16, 0
    while done < runs:
        stop = min(runs, done + chunk)
        keep = max(0, min(stop, kept) - done)  # rows[done:done + keep]: the chunk's kept runs
        began = time.perf_counter()
        with compile_notice() if done == 0 else contextlib.nullcontext():
            kl.simulate_runs(
                data.table, data.ctrl, data.vehicle, data.noise, data.factors, data.covs,
                seed, first_run + done, steps, starts[done:stop], s_starts[done:stop], keep,
                rows[done : done + keep], n_rows[done:stop], metrics[done:stop], params,
            )  # fmt: skip
        elapsed = time.perf_counter() - began
        progress(stop - done, runs)
        done = stop
        chunk = int(min(max(chunk * min(4.0, 0.5 / max(elapsed, 1e-6)), 16), 1 << 20))


def _result(
    rows: NDArray[np.float64],
    n_rows: NDArray[np.int64],
    metrics: RunMetrics,
    data: LoopData,
    dt: float,
    seed: int,
    first_run: int,
    noise: PaperNoise | MeasurementNoise | None,
    actuator: Actuator | None,
) -> SimulationResult:
    longest = int(n_rows.max())  # over all runs, kept or not: the same steps either way
    kept_rows = n_rows[: rows.shape[0]]
    r = rows[:, :longest]
    valid = np.arange(longest)[None, :] < kept_rows[:, None]
    measured = isinstance(noise, MeasurementNoise)
    regulated = actuator is not None and (actuator.regulates_speed or actuator.shapes_speed)
    regulated = regulated or data.vehicle[kl.V_PROFILE] > 0.0
    return SimulationResult(
        poses=np.ascontiguousarray(r[..., kl.R_X : kl.R_YAW + 1]),
        steer=np.ascontiguousarray(r[..., kl.R_STEER]),
        lateral=np.ascontiguousarray(r[..., kl.R_LATERAL]),
        heading_error=np.ascontiguousarray(r[..., kl.R_HEADING]),
        fallback=(r[..., kl.R_FALLBACK] == 1.0) & valid,
        dt=dt,
        seed=seed,
        first_run=first_run,
        command=np.ascontiguousarray(r[..., kl.R_COMMAND]) if actuator is not None else None,
        speed=np.ascontiguousarray(r[..., kl.R_SPEED]) if regulated else None,
        observed=np.ascontiguousarray(r[..., kl.R_OBS_X : kl.R_OBS_YAW + 1]) if measured else None,
        estimate_cov=(
            r[..., kl.R_COV : kl.R_COV + 9].reshape(*r.shape[:2], 3, 3).copy()
            if data.noise[kl.N_UKF]
            else None
        ),
        station=np.ascontiguousarray(r[..., kl.R_STATION]),
        rows=kept_rows.copy(),
        metrics=metrics,
    )


def result_metrics(result: SimulationResult) -> RunMetrics:
    """Per-run metrics (:mod:`utpp.sim.metrics`) of a simulation result: those the loop
    computed as the runs ended (:attr:`SimulationResult.metrics`), computed from the arrays
    only for a result built without :func:`simulate`."""
    if result.metrics is not None:
        return result.metrics
    return run_metrics(
        result.lateral,
        result.heading_error,
        result.steer,
        result.dt,
        fallback=result.fallback_count,
        rows=result.rows,
    )
