"""Batched closed-loop simulation: all Monte Carlo runs of an experiment at once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers import Steering
from utpp.frames import as_poses, wrap_angle
from utpp.noise import PaperNoise
from utpp.roads.base import Road
from utpp.vehicle import Vehicle

__all__ = ["Controller", "SimulationResult", "run_normals", "simulate"]


class Controller(Protocol):
    """Anything that steers a batch of rear-axle poses: PurePursuit, UnscentedPurePursuit."""

    def steer(
        self, road: Road, poses: ArrayLike, speed: float, station: ArrayLike | None = None
    ) -> Steering: ...


@dataclass(frozen=True)
class SimulationResult:
    """Trajectories of ``runs`` Monte Carlo runs of ``steps`` periods each.

    Row ``k`` of every array belongs to ``t = k dt``: the pose then (after the noise redraw,
    when noise is on) and the steering computed from it, so there are ``steps + 1`` rows.

    Attributes
    ----------
    poses : ndarray, shape (runs, steps + 1, 3)
        Rear-axle poses ``(x, y, yaw)`` [m, m, rad]; yaw is not wrapped.
    steer : ndarray, shape (runs, steps + 1)
        Steering angle [rad] computed from each pose.
    lateral : ndarray, shape (runs, steps + 1)
        Signed lateral offset [m] of each pose from the road, left positive.
    heading_error : ndarray, shape (runs, steps + 1)
        Yaw minus the road heading at the nearest road point, wrapped to [-pi, pi) [rad].
    fallback : ndarray of bool, shape (runs, steps + 1)
        Where the controller used the look-ahead fallback.
    dt : float
        Period ``T`` [s].
    seed : int
        Root seed; run ``k`` draws from ``SeedSequence(seed, spawn_key=(k,))``.
    first_run : int
        Index of the first run of this batch.
    """

    poses: NDArray[np.float64]
    steer: NDArray[np.float64]
    lateral: NDArray[np.float64]
    heading_error: NDArray[np.float64]
    fallback: NDArray[np.bool_]
    dt: float
    seed: int
    first_run: int = 0

    @property
    def runs(self) -> int:
        """Number of runs."""
        return self.poses.shape[0]

    @property
    def steps(self) -> int:
        """Number of periods simulated."""
        return self.poses.shape[1] - 1

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times ``k dt`` [s], shape (steps + 1,)."""
        return np.arange(self.steps + 1) * self.dt

    @property
    def fallback_count(self) -> NDArray[np.int64]:
        """Number of steps per run that used the look-ahead fallback, shape (runs,)."""
        return self.fallback.sum(axis=1)


def run_normals(seed: int, runs: int, steps: int, first_run: int = 0) -> NDArray[np.float64]:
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


def _road_end(road: Road) -> float | None:
    """Station [m] at which runs stop: the end of an open road of finite length, else None."""
    length = getattr(road, "length", None)
    if length is None or getattr(road, "closed", True):
        return None
    return float(length) - 1e-9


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
    noise: PaperNoise | None = None,
    first_run: int = 0,
) -> SimulationResult:
    """Simulate the closed loop for a batch of runs.

    Each period: steer from the pose, move by the vehicle model, then (with ``noise``) redraw
    the pose by eq. 46. The road station of every run is tracked from step to step
    (:meth:`utpp.roads.Road.project` warm-started at the previous station), so the search for
    the nearest road point is local. On an open road of finite length (a ``length`` attribute
    and ``closed`` false) the batch stops at the first step at which a run reaches the end of
    the road: all runs keep the same number of rows (they drive at the same speed, so the
    others are at most a few steps from the end then).

    Parameters
    ----------
    road : Road
    controller : Controller
        ``steer(road, poses, speed) -> Steering`` on a batch ``(runs, 3)``.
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
    noise : PaperNoise, optional
        Noise redraw after each update; none when omitted (then all runs are identical).
    first_run : int
        Index of the first run (to simulate a slice of a larger experiment).

    Returns
    -------
    SimulationResult
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    for name, value, low in (("steps", steps, 1), ("runs", runs, 1), ("seed", seed, 0)):
        if int(value) != value or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    pose = np.broadcast_to(as_poses(start, "start"), (runs, 3)).copy()
    normals = run_normals(seed, runs, steps, first_run) if noise is not None else None

    poses = np.empty((runs, steps + 1, 3))
    steer = np.empty((runs, steps + 1))
    fallback = np.empty((runs, steps + 1), dtype=bool)
    stations = np.empty((runs, steps + 1))
    end = _road_end(road)
    station = road.project(pose[:, :2])
    rows = steps + 1
    for k in range(steps + 1):
        command = controller.steer(road, pose, vehicle.speed, station=station)
        poses[:, k], steer[:, k], fallback[:, k] = pose, command.angle, command.fallback
        stations[:, k] = station
        if k == steps or (end is not None and np.any(station >= end)):
            rows = k + 1
            break
        pose = vehicle.step(pose, command.angle, dt)
        if noise is not None:
            pose = noise.apply(road, pose, normals[:, k], station=station)
        station = road.project(pose[:, :2], hint=station)
    poses, steer, fallback, stations = (a[:, :rows] for a in (poses, steer, fallback, stations))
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
    )
