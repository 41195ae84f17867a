"""NumPy oracle of the closed loop (utpp's former reference simulator), on the oracle roads
and controllers, with the compiled loop's random numbers (:mod:`utpp.kernels.rng`).

Batched closed-loop simulation: all Monte Carlo runs of an experiment at once.

Random streams
--------------
Every random number of run ``k`` comes from streams of that run only, so a run does not
depend on how many runs are simulated together (nor on how they are split across processes):

``SeedSequence(seed, spawn_key=(k,))``
    ``(steps, 3)`` standard normals drawn up front (:func:`run_normals`): the pose redraw of
    :class:`~utpp.uncertainty.noise.PaperNoise`, or the true-state process noise of
    :class:`~utpp.uncertainty.noise.MeasurementNoise` (the same numbers: common random numbers
    across
    controllers and noise models).
``SeedSequence(seed, spawn_key=(k, 1))``
    Controller sampling: the ``(K, 3)`` standard normals of
    :class:`~utpp.controllers.baselines.MonteCarloPurePursuit` at each step, drawn in step
    order. Independent of the noise, so the noise of run ``k`` is common to every controller.
``SeedSequence(seed, spawn_key=(k, 2))``
    Pose measurement normals ``(steps + 1, 3)`` of the measurement model.
``SeedSequence(seed, spawn_key=(k, 3))``
    Road detection error normals ``(blocks, 3)`` of the measurement model, one per block of
    held steps.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from oracle.numpy_controllers import Steering, is_monte_carlo, oracle_controller, samples_of
from oracle.numpy_roads import oracle_road
from oracle.numpy_ukf import ukf_predict, ukf_update
from oracle.numpy_vehicle import actuator_steering, exact_arc_update, paper_update, regulated_speed
from utpp.controllers.trackers import LqrSteering
from utpp.frames import as_poses, wrap_angle
from utpp.kernels.rng import normals as philox_normals
from utpp.roads.base import Road
from utpp.sim.simulate import SimulationResult
from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters, UkfState
from utpp.vehicles.kinematic import Actuator, Vehicle

__all__ = ["Controller", "SimulationResult", "run_normals", "run_stream", "simulate"]

CONTROLLER_STREAM, MEASUREMENT_STREAM, ROAD_ERROR_STREAM = 1, 2, 3
"""Second spawn-key entries of the per-run streams (see the module docstring)."""


class Controller(Protocol):
    """Anything that steers a batch of rear-axle poses: PurePursuit, UnscentedPurePursuit."""

    def steer(
        self, road: Road, poses: ArrayLike, speed: float, station: ArrayLike | None = None
    ) -> Steering: ...


def run_normals(seed: int, runs: int, steps: int, first_run: int = 0) -> NDArray[np.float64]:
    return philox_normals(seed, runs, steps, 3, 0, first_run)


def _old_run_normals(seed: int, runs: int, steps: int, first_run: int = 0) -> NDArray[np.float64]:
    """Standard normal draws ``(runs, steps, 3)`` for runs ``first_run ..``.

    Run ``k`` has its own stream ``SeedSequence(seed, spawn_key=(k,))`` (the ``k``-th child
    of ``SeedSequence(seed).spawn``), so its numbers do not depend on how many runs are
    simulated together or on how runs are split across processes.
    """
    out = np.empty((runs, steps, 3))
    for i in range(runs):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(first_run + i,)))
        out[i] = rng.standard_normal((steps, 3))
    return out


def run_stream(seed: int, run: int, stream: int) -> np.random.Generator:
    """The generator of run ``run``'s stream ``SeedSequence(seed, spawn_key=(run, stream))``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, stream)))


def _streams(seed: int, runs: int, first_run: int, stream: int) -> list[np.random.Generator]:
    return [run_stream(seed, first_run + i, stream) for i in range(runs)]


def _road_end(road: Road) -> float | None:
    """Station [m] at which runs stop: the end of an open road of finite length, else None."""
    length = getattr(road, "length", None)
    if length is None or getattr(road, "closed", True):
        return None
    return float(length) - 1e-9


def _cholesky(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-run Cholesky factors; a singular covariance (e.g. a prior with a zero variance)
    gets a relative jitter of 1e-12 of its trace."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        jitter = 1e-12 * np.trace(cov, axis1=-2, axis2=-1)[..., None, None] + 1e-300
        return np.linalg.cholesky(cov + jitter * np.eye(3))


def _command(
    controller: Controller,
    road: Road,
    pose: NDArray[np.float64],
    speed: float,
    station: NDArray[np.float64],
    factor: NDArray[np.float64] | None,
    sampler: list[np.random.Generator] | None,
    applied: NDArray[np.float64],
) -> Steering:
    if isinstance(getattr(controller, "controller", None), LqrSteering):
        return controller.steer(road, pose, speed, station=station, applied=applied)  # type: ignore[call-arg]
    if is_monte_carlo(controller):
        assert sampler is not None
        return controller.steer(road, pose, speed, station=station, factor=factor, normals=sampler)
    if factor is None:
        return controller.steer(road, pose, speed, station=station)
    return controller.steer(road, pose, speed, station=station, factor=factor)  # type: ignore[call-arg]


def simulate(
    road: Road,
    controller: Controller,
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
    localization_delay: int = 0,
) -> SimulationResult:
    """Simulate the closed loop for a batch of runs.

    Each period: steer from the pose, apply the actuator limits (``actuator``), move by the
    vehicle model, then (with :class:`~utpp.uncertainty.noise.PaperNoise`) redraw the pose by eq.
    46. The
    road station of every run is tracked from step to step
    (:meth:`utpp.roads.Road.project` warm-started at the previous station), so the search for
    the nearest road point is local. On an open road of finite length (a ``length`` attribute
    and ``closed`` false) the batch stops at the first step at which a run reaches the end of
    the road: all runs keep the same number of rows (they drive at the same speed, so the
    others are at most a few steps from the end then).

    With :class:`~utpp.uncertainty.noise.MeasurementNoise` the true pose moves by the vehicle model
    plus
    process noise, and the controller is given the perceived measurement (see that class)
    or, with ``estimator``, the mean of a pose UKF (:mod:`utpp.uncertainty.ukf`) that predicts
    with the applied steering and speed and updates with the perceived measurements
    (measurement covariance ``Sigma_V + Sigma_R``, process covariance ``Q``; prior at step 0:
    the first measurement with covariance ``Sigma_V + Sigma_R + Q``, ``Q`` added so that a
    zero measurement variance, such as the paper's ``sigma_x = 0``, still gives a positive
    definite prior). Controllers that take a
    covariance factor (UTPP, MC-PP, CI-PP, the ``k_sigma`` look-ahead term) then get the
    filter's per-run factor. The metrics (``lateral``, ``heading_error``) are always those of
    the true pose. The controllers' look-ahead law uses the vehicle's constant speed even
    when the speed is regulated.

    Parameters
    ----------
    road : Road
    controller : Controller
        ``steer(road, poses, speed, station=...) -> Steering`` on a batch ``(runs, 3)``;
        :class:`~utpp.controllers.baselines.MonteCarloPurePursuit` draws its samples from the
        per-run stream ``(k, 1)`` (module docstring).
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
        Root seed, >= 0.
    noise : PaperNoise or MeasurementNoise, optional
        None: no noise (then all runs are identical, MC-PP aside).
    first_run : int
        Index of the first run (to simulate a slice of a larger experiment).
    actuator : Actuator, optional
        Steering, steering-rate and speed limits applied after the controller.
    estimator : UkfParameters, optional
        A pose UKF in the loop; needs ``noise`` to be a MeasurementNoise.
    localization_delay : int
        Dead time [periods] of what the controller sees: the pose and station it would have
        seen that many periods before (the start pose and its station before the start);
        with ``estimator`` the filter is updated with the perceived measurement of that many
        periods before instead.

    Returns
    -------
    SimulationResult
    """
    road = oracle_road(road)
    controller = oracle_controller(controller)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    for name, value, low in (("steps", steps, 1), ("runs", runs, 1), ("seed", seed, 0)):
        if int(value) != value or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    measured = isinstance(noise, MeasurementNoise)
    if estimator is not None and not measured:
        raise ValueError("an estimator needs noise=MeasurementNoise(...) (a measured pose)")
    pose = np.broadcast_to(as_poses(start, "start"), (runs, 3)).copy()
    normals = run_normals(seed, runs, steps, first_run) if noise is not None else None
    sampler = None
    if is_monte_carlo(controller):
        ks = samples_of(controller)
        sampler = philox_normals(seed, runs, steps + 1, 3 * ks, 1, first_run).reshape(
            runs, steps + 1, ks, 3
        )
    if measured:
        assert isinstance(noise, MeasurementNoise)
        hold = noise.hold_steps(dt)
        blocks = steps // hold + 1
        m_draws = philox_normals(seed, runs, steps + 1, 3, 2, first_run)
        r_draws = philox_normals(seed, runs, blocks, 3, 3, first_run)
        meas_noise = m_draws @ noise.vehicle.factor.T  # (runs, steps + 1, 3)
        road_error = r_draws @ noise.road.factor.T  # (runs, blocks, 3)
        obs_cov = noise.vehicle.matrix + noise.road.matrix
    regulated = actuator is not None and actuator.regulates_speed

    poses = np.empty((runs, steps + 1, 3))
    steer = np.empty((runs, steps + 1))
    fallback = np.empty((runs, steps + 1), dtype=bool)
    stations = np.empty((runs, steps + 1))
    commands = np.empty((runs, steps + 1)) if actuator is not None else None
    speeds = np.empty((runs, steps + 1)) if regulated else None
    observed = np.empty((runs, steps + 1, 3)) if measured else None
    covs = np.empty((runs, steps + 1, 3, 3)) if estimator is not None else None
    end = _road_end(road)
    station = road.project(pose[:, :2])
    rows = steps + 1
    applied = np.zeros(runs)
    state: UkfState | None = None
    obs_station = station
    # what the controller saw in the last localization_delay periods, oldest first
    history = [(pose.copy(), station.copy()) for _ in range(localization_delay)]

    def late(view: NDArray[np.float64], at: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        if not history:
            return view, at
        history.append((view.copy(), at.copy()))
        return history.pop(0)

    for k in range(steps + 1):
        factor = None
        if measured:
            z = pose + meas_noise[:, k]
            z_station = road.project(z[:, :2], hint=obs_station)
            seen = perceived_pose(road, z, road_error[:, k // hold], z_station)
            if estimator is not None:
                seen, _ = late(seen, z_station)
                if state is None:
                    state = UkfState.from_prior(seen, obs_cov + estimator.process_cov, runs)
                else:
                    state = ukf_update(state, seen, estimator)
                seen = np.array(state.mean)
                factor = _cholesky(state.cov)
                covs[:, k] = state.cov
            obs_station = road.project(seen[:, :2], hint=z_station)
            view, view_station = seen, obs_station
            if estimator is None:
                view, view_station = late(seen, obs_station)
            observed[:, k] = view
            command = _command(
                controller,
                road,
                view,
                vehicle.speed,
                view_station,
                factor,
                None if sampler is None else sampler[:, k],
                applied,
            )
        else:
            view, view_station = late(pose, station)
            command = _command(
                controller,
                road,
                view,
                vehicle.speed,
                view_station,
                None,
                None if sampler is None else sampler[:, k],
                applied,
            )
        if actuator is not None:
            commands[:, k] = command.angle
            applied = actuator_steering(
                command.angle, applied, dt, actuator.max_steer, actuator.max_steer_rate
            )
        else:
            applied = command.angle
        poses[:, k], steer[:, k], fallback[:, k] = pose, applied, command.fallback
        stations[:, k] = station
        speed = None
        if regulated:
            speed = regulated_speed(
                applied,
                vehicle.speed,
                vehicle.wheelbase,
                actuator.regulated_min_radius,
                actuator.regulated_min_speed,
            )
            speeds[:, k] = speed
        if k == steps or (end is not None and np.any(station >= end)):
            rows = k + 1
            break
        move = exact_arc_update if vehicle.model == "exact" else paper_update
        pose = move(pose, applied, vehicle.speed if speed is None else speed, vehicle.wheelbase, dt)
        if measured:
            pose = pose + normals[:, k] @ noise.process.factor.T
            if state is not None:
                v = vehicle.speed if speed is None else speed
                state = ukf_predict(state, applied, v, vehicle.wheelbase, dt, estimator)
        elif noise is not None:
            pose = noise.apply(road, pose, normals[:, k], station=station)
        station = road.project(pose[:, :2], hint=station)
    poses, steer, fallback, stations = (a[:, :rows] for a in (poses, steer, fallback, stations))
    commands, speeds, observed, covs = (
        None if a is None else a[:, :rows] for a in (commands, speeds, observed, covs)
    )
    xy = poses[..., :2]
    heading_error = wrap_angle(poses[..., 2] - road.heading_at(xy, stations))
    return SimulationResult(
        poses=poses,
        steer=steer,
        lateral=road.lateral_offset(xy, stations),
        heading_error=heading_error,
        fallback=fallback,
        dt=float(dt),
        seed=int(seed),
        first_run=int(first_run),
        command=commands,
        speed=speeds,
        observed=observed,
        estimate_cov=covs,
    )


def perceived_pose(
    road, measured: ArrayLike, error: ArrayLike, station: ArrayLike | None = None
) -> NDArray[np.float64]:
    """The measured pose moved by the inverse of the road detection error (see
    :class:`MeasurementNoise`): ``p' = P + R(-phi) (z - P - a t - b n)``, ``psi' = psi - phi``.

    Parameters
    ----------
    road : Road
    measured : array_like, shape (..., 3)
        Measured rear-axle poses [m, m, rad].
    error : array_like, shape (..., 3)
        Road detection errors ``(a, b, phi)`` [m, m, rad].
    station : array_like, optional
        Road station [m] of each measured pose (where the road's searches start).
    """
    z = as_poses(measured)
    r = np.asarray(error, dtype=np.float64)
    p = road.nearest_point(z[..., :2], station)
    psi = road.heading_at(z[..., :2], station)
    c, s = np.cos(psi), np.sin(psi)
    a, b, phi = r[..., 0], r[..., 1], r[..., 2]
    dx = z[..., 0] - p[..., 0] - a * c + b * s
    dy = z[..., 1] - p[..., 1] - a * s - b * c
    cp, sp = np.cos(phi), np.sin(phi)
    return np.stack(
        (p[..., 0] + cp * dx + sp * dy, p[..., 1] - sp * dx + cp * dy, z[..., 2] - phi), axis=-1
    )
