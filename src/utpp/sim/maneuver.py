"""Manoeuvres: paths with cusps, driven forward and reversing segment by segment.

A manoeuvre is a waypoint path in the order of travel that changes its direction of travel
at *cusps* (a parking manoeuvre). It is split at the cusps into :class:`PathSegment` s, each
driven forward (``direction = 1``) or reversing (``direction = -1``) by the same compiled
closed loop as any other road (:func:`utpp.sim.simulate.simulate`); the vehicle stops at each
cusp and the next segment starts from the pose where the previous one ended, run by run.

Cusps
-----
With a ``direction`` column (:func:`utpp.roads.files.read_directed_waypoints`; the direction
of row ``i`` is that of the stretch from waypoint ``i`` to waypoint ``i + 1``, the last row's
is not used) a cusp is a waypoint where the direction changes. Without one, a cusp is a
waypoint where the path *turns back*: the heading of the stretch after it differs from the
heading of the stretch before it by more than ``cusp_deg`` (default :data:`CUSP_DEG` = 120
deg); the first segment is then driven forward and the direction alternates at each cusp.
Both must agree when the column is given: at a change of direction the vehicle's body
heading is continuous while its direction of travel reverses, so the path must turn back
there, and a path that turns back without a change of direction would need the heading to
jump by about 180 deg. A smooth path sampled every ``h`` metres turns by about ``h kappa`` at
a waypoint, so 120 deg is no cusp unless the waypoints are more than about 2 turning radii
apart; a cusp of a sampled path turns by nearly 180 deg (less about ``h kappa``).

The reversal transform
----------------------
The kinematic bicycle referenced at the rear axle (heading ``theta``, speed ``v``, steering
``delta``, wheelbase ``L``) is ::

    x' = v cos(theta),   y' = v sin(theta),   theta' = v tan(delta) / L.

Driving backwards at ``v = -u`` (``u > 0``) and writing ``phi = theta + pi``:
``x' = -u cos(theta) = u cos(phi)``, ``y' = u sin(phi)`` and
``phi' = theta' = -u tan(delta) / L = u tan(-delta) / L``. A reversing vehicle is therefore
*exactly* a vehicle with heading ``phi = theta + pi`` driving forward at ``u`` with steering
``-delta``, whose heading is the direction of travel. The same holds for one period of both
discrete models of :mod:`utpp.kernels.vehicle`, with ``beta = v T tan(delta) / L``:

* the exact arc: ``beta`` is the same for ``(v, delta) = (-u, -delta_f)`` and ``(u,
  delta_f)``; the chord in the vehicle frame, ``v T (sin beta / beta, (1 - cos beta) /
  beta)``, changes sign, and so do the vehicle's axes ``(cos theta, sin theta) = -(cos phi,
  sin phi)`` (and the normal): the displacement in the global frame is the same;
* the paper's update (eq. 30-33): ``x + v T cos(theta + beta) = x + u T cos(phi + beta)``,
  the same for ``y``, and ``theta + beta = phi + beta - pi``.

So a reversing segment runs in the unchanged compiled loop: the segment polyline in its order
of travel is the road, the pose enters with ``phi = theta + pi`` and the loop's steering is
``delta_f = -delta``. The look-ahead point at ``d_l = K_d u`` (the speed's magnitude) ahead of
the rear axle along the direction of travel lies *behind* the vehicle; its pure-pursuit law,
``delta = -arctan(2 L y_f / d_l^2)`` with ``y_f`` the look-ahead point's lateral coordinate in
the frame of ``phi``, is PythonRobotics' reverse pure pursuit
(``delta = direction * arctan(2 L sin(alpha) / d_l)``, ``alpha`` the bearing of the target
from the direction of travel, ``y_f = d_l sin(alpha)``); a target to the left of the
direction of travel (to the right of the body) turns the steering to the right.

Uncertainty is unchanged. The pose covariances (``Sigma_V``, ``Sigma_R`` of the paper's
redraw, the process and measurement noise) are expressed in global ``(x, y, yaw)``; the
Jacobian of ``(x, y, theta) -> (x, y, theta + pi)`` is the identity, so they are the same for
``phi`` (a covariance in a vehicle frame would change the sign of its position-yaw cross terms,
the frame turning by ``pi``). UTPP's sigma points of ``phi`` are those of ``theta`` plus ``pi``
in yaw, and the UT is linear in the steering: the negated UT of the forward law is the UT of
the reversing law. The paper's lateral bound is on ``|e|`` and is symmetric. The road
detection error of :class:`~utpp.uncertainty.noise.MeasurementNoise` is in the frame of the path's
tangent, which points along the direction of travel.

Conventions of the results
--------------------------
:class:`ManeuverResult` holds one :class:`~utpp.sim.simulate.SimulationResult` per segment in the
*body* convention: the yaw is the vehicle's heading ``theta`` (continuous across cusps), the
steering is the physical ``delta``, the lateral offset is positive to the *left of the
vehicle* (of the path's direction of travel on forward segments, of its right on reversing
ones: continuous across a cusp), and the heading error is ``theta`` minus the body reference
heading (the path heading, plus ``pi`` when reversing; the same number as in the loop). The
stations are along each segment in its order of travel, and a regulated ``speed`` is the
speed's magnitude (the segment's ``direction`` gives its sign).

Stops and streams
-----------------
A run ends a segment at the first row whose station reaches the segment's end (its
look-ahead runs on the end tangent until then), so it stops within one step ``u T`` past the
cusp; the next segment starts from that pose at the same time, with no dwell. A run that
does not reach a segment's end within ``steps`` periods starts the next segment from where it
stopped (:attr:`ManeuverResult.reached_end`). The steering angle and the steering-rate
limit restart from 0 at each segment (the loop's actuator state), and a UKF restarts from
its first measurement. Segment ``j`` of run ``k`` draws its random
numbers from the loop's Philox streams with the seed of :func:`segment_seed`: the root seed
for segment 0 (a one-segment manoeuvre is the plain simulation of its road), for ``j >= 1``
the first 63 bits of ``numpy.random.SeedSequence(seed, spawn_key=(j,))``. Run ``k``'s
manoeuvre therefore depends only on ``(seed, k)`` and the configuration, as a single road's
does, and the segments of a run draw from distinct streams.

Stanley is refused on a reversing segment: under the transform its front-axle reference
would become a point one wheelbase *behind* the rear axle, which is no axle of the vehicle
and does not move along the steered wheel as Stanley's law assumes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers import Steering
from utpp.controllers.baselines import Stanley
from utpp.errors import MapError, ParameterError
from utpp.frames import as_poses
from utpp.roads.base import Road
from utpp.roads.curve import CurveRoad, Polyline
from utpp.roads.files import read_directed_waypoints
from utpp.sim.config import ConfigError, ExperimentConfig
from utpp.sim.experiment import build_experiment
from utpp.sim.metrics import RunMetrics, run_metrics
from utpp.sim.simulate import SimulationResult, simulate
from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters
from utpp.vehicles.kinematic import Actuator, Vehicle

__all__ = [
    "CUSP_DEG",
    "ManeuverError",
    "ManeuverResult",
    "PathSegment",
    "body_poses",
    "describe",
    "parallel_parking_waypoints",
    "reversing_steer",
    "run_maneuver",
    "segment_seed",
    "simulate_maneuver",
    "split_at_cusps",
    "travel_poses",
]

CUSP_DEG = 120.0
"""Default turn [deg] beyond which a waypoint is a cusp (module docstring, "Cusps")."""


class ManeuverError(MapError):
    """Waypoints that make no manoeuvre; ``index`` is the row of the waypoint at fault (or
    None), ``reason`` what is wrong."""

    def __init__(self, reason: str, index: int | None = None) -> None:
        where = "" if index is None else f"waypoint {index}: "
        super().__init__(f"{where}{reason}")
        self.reason = reason
        self.index = index


@dataclass(frozen=True)
class PathSegment:
    """One stretch of a manoeuvre between cusps, driven in one direction.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        Waypoints [m] in the order of travel (no consecutive duplicates), N >= 2.
    direction : int
        1: driven forward; -1: reversing.
    rows : tuple of int
        Row (0-based) in the manoeuvre's waypoints of the first and of the last point.
    """

    points: NDArray[np.float64]
    direction: int
    rows: tuple[int, int]

    def __post_init__(self) -> None:
        p = np.array(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2 or not np.all(np.isfinite(p)):
            raise ParameterError(
                f"PathSegment.points must be finite with shape (N >= 2, 2), got {p.shape}"
            )
        if self.direction not in (1, -1):
            raise ParameterError(f"PathSegment.direction must be 1 or -1, got {self.direction!r}")
        p.setflags(write=False)
        object.__setattr__(self, "points", p)

    @property
    def length(self) -> float:
        """Length [m] of the polyline."""
        return float(np.hypot(*np.diff(self.points, axis=0).T).sum())

    def road(self, lookahead_point: str = "exact") -> CurveRoad:
        """The segment as a road in its order of travel (straight pieces between the points,
        :class:`~utpp.roads.curve.Polyline`)."""
        point: Any = lookahead_point  # a config string; CurveRoad refuses another than its two
        return CurveRoad(Polyline(self.points), point)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def split_at_cusps(
    points: ArrayLike, directions: ArrayLike | None = None, cusp_deg: float = CUSP_DEG
) -> tuple[PathSegment, ...]:
    """Split waypoints in the order of travel into the segments between cusps.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Waypoints [m]. Consecutive duplicates are merged (the direction of the last of them
        is kept: the one of the stretch that leaves the point).
    directions : array_like of int, shape (N,), optional
        1 or -1 per waypoint: the direction of travel from it to the next waypoint. Without
        it the first segment is forward and the direction alternates at each cusp.
    cusp_deg : float
        A waypoint where the path turns by more than this [deg], in [90, 179], is a cusp.

    Returns
    -------
    tuple of PathSegment
        In the order of travel; consecutive segments share their cusp point.

    Raises
    ------
    ManeuverError
        Naming the waypoint (its row in ``points``): fewer than 2 distinct waypoints, a
        direction that is not 1 or -1, a change of direction where the path does not turn
        back, or a turn back without a change of direction (module docstring, "Cusps").
    """
    if not (isinstance(cusp_deg, int | float) and 90.0 <= cusp_deg <= 179.0):
        raise ParameterError(f"cusp_deg must be in [90, 179] deg, got {cusp_deg!r}")
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ManeuverError(f"points must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ManeuverError("x, y must be finite", int(np.argmax(~np.all(np.isfinite(p), 1))))
    d = None
    if directions is not None:
        d = np.asarray(directions)
        if d.shape != (len(p),):
            raise ManeuverError(f"directions must have shape ({len(p)},), got {d.shape}")
        bad = ~np.isin(d, (1, -1))
        if np.any(bad):
            first = int(np.argmax(bad))
            raise ManeuverError(f"direction = {d[first].item()!r}: must be 1 or -1", first)
    if len(p) == 0:  # (np.append below would keep a row that does not exist)
        raise ManeuverError("needs at least 2 distinct waypoints, got none")
    # keep the last of each run of equal points
    keep = np.append(np.any(np.diff(p, axis=0) != 0.0, axis=1), True)
    rows = np.flatnonzero(keep)
    q = p[rows]
    if len(q) < 2:
        raise ManeuverError("needs at least 2 distinct waypoints", int(rows[0]) if len(q) else None)
    step = np.diff(q, axis=0)
    heading = np.arctan2(step[:, 1], step[:, 0])
    turn = np.abs(_wrap(np.diff(heading)))  # at kept waypoints 1 .. len(q) - 2
    back = turn > math.radians(cusp_deg)
    if d is None:
        cusps = np.flatnonzero(back) + 1
        sense = np.ones(len(cusps) + 1, dtype=np.int64)
        sense[1::2] = -1
    else:
        leaving = d[rows[:-1]]  # direction of each stretch
        change = leaving[1:] != leaving[:-1]
        for k in np.flatnonzero(change != back):
            row, deg = int(rows[k + 1]), math.degrees(float(turn[k]))
            if change[k]:
                raise ManeuverError(
                    f"the direction changes from {int(leaving[k])} to {int(leaving[k + 1])} but "
                    f"the path turns by only {deg:.3f} deg there, not more than cusp_deg = "
                    f"{cusp_deg:g} deg: at a cusp the path turns back (the heading cannot jump)",
                    row,
                )
            raise ManeuverError(
                f"the path turns back by {deg:.3f} deg (more than cusp_deg = {cusp_deg:g} deg) "
                f"with no change of direction (stays {int(leaving[k])}): a cusp needs one",
                row,
            )
        cusps = np.flatnonzero(change) + 1
        sense = np.concatenate(([leaving[0]], leaving[cusps])).astype(np.int64)
    bounds = np.concatenate(([0], cusps, [len(q) - 1]))
    return tuple(
        PathSegment(q[a : b + 1], int(s), (int(rows[a]), int(rows[b])))
        for a, b, s in zip(bounds[:-1], bounds[1:], sense, strict=True)
    )


def travel_poses(poses: ArrayLike, direction: int) -> NDArray[np.float64]:
    """Body poses ``(..., 3)`` ``(x, y, theta)`` [m, m, rad] as the poses of the equivalent
    forward vehicle: ``phi = theta + pi`` when ``direction = -1`` (module docstring)."""
    out = as_poses(poses).copy()
    if direction < 0:
        out[..., 2] += math.pi
    return out


def body_poses(poses: ArrayLike, direction: int) -> NDArray[np.float64]:
    """The inverse of :func:`travel_poses`: ``theta = phi - pi`` when reversing."""
    out = as_poses(poses).copy()
    if direction < 0:
        out[..., 2] -= math.pi
    return out


def reversing_steer(
    controller: Any,
    road: Road,
    poses: ArrayLike,
    speed: float,
    direction: int = -1,
    *,
    factor: ArrayLike | None = None,
) -> Steering:
    """Steering of a pure-pursuit controller for a vehicle driving along ``road`` in
    ``direction``: the controller's steering of the equivalent forward vehicle
    (:func:`travel_poses`), negated when reversing (module docstring).

    Parameters
    ----------
    controller : PurePursuit, UnscentedPurePursuit, MonteCarloPurePursuit or
        ConfidencePurePursuit
    road : Road
        The path in its order of travel.
    poses : array_like, shape (..., 3)
        Rear-axle body poses ``(x, y, theta)`` [m, m, rad].
    speed : float
        Magnitude ``u`` [m/s] of the speed (the look-ahead distance uses it).
    direction : {1, -1}
    factor : array_like, optional
        Per-pose covariance factors, as for the controller (unchanged by the transform).

    Returns
    -------
    Steering
        The physical steering angle [rad], positive to the left.
    """
    if direction not in (1, -1):
        raise ParameterError(f"direction must be 1 or -1, got {direction!r}")
    _check_controller(controller, direction)
    if factor is None:
        out = controller.steer(road, travel_poses(poses, direction), speed)
    else:
        out = controller.steer(road, travel_poses(poses, direction), speed, factor=factor)
    return Steering(direction * out.angle, out.fallback)


def _check_controller(controller: object, direction: int) -> None:
    if direction < 0 and isinstance(controller, Stanley):
        raise ParameterError(
            "Stanley cannot reverse here: under the reversal transform its front-axle reference "
            "would be a point one wheelbase behind the rear axle (no axle of the vehicle); use "
            "a pure-pursuit controller (pp, utpp, mc-pp, ci-pp)"
        )


def segment_seed(seed: int, segment: int) -> int:
    """The loop seed of segment ``segment`` of a manoeuvre with root seed ``seed``: ``seed``
    for segment 0, else the first 63 bits of ``SeedSequence(seed, spawn_key=(segment,))``."""
    if segment == 0:
        return int(seed)
    state = np.random.SeedSequence(int(seed), spawn_key=(int(segment),)).generate_state(
        1, np.uint64
    )
    return int(state[0] >> np.uint64(1))


@dataclass(frozen=True)
class ManeuverResult:
    """The runs of a manoeuvre, one :class:`~utpp.sim.simulate.SimulationResult` per segment in
    the body convention (module docstring, "Conventions of the results").

    Attributes
    ----------
    segments : tuple of PathSegment
    results : tuple of SimulationResult
        ``results[j]``: segment ``j`` of every run; its row 0 is the pose where the run ended
        segment ``j - 1``.
    seed : int
        Root seed (segment ``j`` used :func:`segment_seed` ``(seed, j)``).
    """

    segments: tuple[PathSegment, ...]
    results: tuple[SimulationResult, ...]
    seed: int

    @property
    def runs(self) -> int:
        """Number of runs."""
        return self.results[0].runs

    @property
    def dt(self) -> float:
        """Period [s]."""
        return self.results[0].dt

    @property
    def directions(self) -> tuple[int, ...]:
        """Direction of each segment."""
        return tuple(s.direction for s in self.segments)

    def final_poses(self, segment: int) -> NDArray[np.float64]:
        """Body pose ``(runs, 3)`` of each run at the end of segment ``segment``."""
        r = self.results[segment]
        return r.poses[np.arange(r.runs), r.row_counts - 1].copy()

    @property
    def reached_end(self) -> NDArray[np.bool_]:
        """``(runs, segments)``: whether each run reached the end of each segment, to within
        1 um of its length (else the segment ran out of ``steps``)."""
        out = np.empty((self.runs, len(self.segments)), dtype=bool)
        for j, (seg, r) in enumerate(zip(self.segments, self.results, strict=True)):
            assert r.station is not None
            last = r.station[np.arange(r.runs), r.row_counts - 1]
            out[:, j] = last >= seg.length - 1e-6
        return out

    @property
    def start_times(self) -> NDArray[np.float64]:
        """``(runs, segments)``: time [s] at which each run starts each segment."""
        durations = np.stack([(r.row_counts - 1) * r.dt for r in self.results], axis=1)
        return np.cumsum(durations, axis=1) - durations

    def metrics(self) -> tuple[RunMetrics, ...]:
        """Per-run metrics (:func:`utpp.sim.metrics.run_metrics`) of each segment."""
        return tuple(
            run_metrics(
                r.lateral, r.heading_error, r.steer, r.dt, fallback=r.fallback_count, rows=r.rows
            )
            for r in self.results
        )

    def track(self, run: int = 0) -> dict[str, NDArray[Any]]:
        """One run's rows of all segments in order: ``t`` [s], ``segment``, ``x``, ``y``,
        ``yaw``, ``steer``, ``lateral`` (the cusp pose appears as the last row of one segment
        and the first of the next)."""
        parts: dict[str, list[NDArray[Any]]] = {k: [] for k in _TRACK}
        starts = self.start_times[run]
        for j, r in enumerate(self.results):
            n = int(r.row_counts[run])
            parts["t"].append(starts[j] + np.arange(n) * r.dt)
            parts["segment"].append(np.full(n, j))
            for i, name in enumerate(("x", "y", "yaw")):
                parts[name].append(r.poses[run, :n, i])
            parts["steer"].append(r.steer[run, :n])
            parts["lateral"].append(r.lateral[run, :n])
        return {k: np.concatenate(v) for k, v in parts.items()}


_TRACK = ("t", "segment", "x", "y", "yaw", "steer", "lateral")


def _body_result(result: SimulationResult, direction: int) -> SimulationResult:
    """A segment's result in the body convention (module docstring)."""
    if direction > 0:
        return result
    poses = result.poses.copy()  # rows after a run's end are NaN and stay NaN
    poses[..., 2] -= math.pi
    observed = None
    if result.observed is not None:
        observed = result.observed.copy()
        observed[..., 2] -= math.pi
    return dataclasses.replace(
        result,
        poses=poses,
        steer=-result.steer,
        lateral=-result.lateral,
        command=None if result.command is None else -result.command,
        observed=observed,
    )


def simulate_maneuver(
    segments: Sequence[PathSegment],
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
    lookahead_point: str = "exact",
) -> ManeuverResult:
    """Drive a manoeuvre segment by segment in the compiled closed loop.

    Segment ``j`` is simulated by :func:`utpp.sim.simulate.simulate` on its polyline in the
    order of travel (``j``'s road), from the pose where each run ended segment ``j - 1``
    (``start`` for segment 0), turned into the equivalent forward vehicle when reversing
    (:func:`travel_poses`), with seed :func:`segment_seed` ``(seed, j)``; its result is
    turned back into the body convention. See the module docstring.

    Parameters
    ----------
    segments : sequence of PathSegment
        From :func:`split_at_cusps`; each at least one step ``speed * dt`` long.
    controller : PurePursuit, UnscentedPurePursuit, MonteCarloPurePursuit or
        ConfidencePurePursuit (Stanley only when no segment reverses)
    vehicle : Vehicle
        Its ``speed`` is the magnitude [m/s] in both directions.
    start : array_like, shape (3,) or (runs, 3)
        Body pose(s) ``(x, y, theta)`` [m, m, rad] at the start of the first segment.
    dt, steps, runs, seed, noise, first_run, actuator, estimator
        As :func:`utpp.sim.simulate.simulate`; ``steps`` is the most periods of each segment.
    lookahead_point : {"exact", "osculating"}

    Returns
    -------
    ManeuverResult
    """
    segments = tuple(segments)
    if not segments or not all(isinstance(s, PathSegment) for s in segments):
        raise ParameterError("segments must be a non-empty sequence of PathSegment")
    for seg in segments:
        _check_controller(controller, seg.direction)
    step = vehicle.speed * float(dt)
    for j, seg in enumerate(segments):
        if seg.length < step:
            raise ParameterError(
                f"segment {j} (waypoints {seg.rows[0]} to {seg.rows[1]}) is {seg.length:.6g} m "
                f"long, shorter than one step speed * dt = {step:.6g} m"
            )
    q = as_poses(start, "start")
    body = np.tile(q, (int(runs), 1)) if q.ndim == 1 else q.copy()
    results = []
    for j, seg in enumerate(segments):
        out = simulate(
            seg.road(lookahead_point),
            controller,
            vehicle,
            start=travel_poses(body, seg.direction),
            dt=dt,
            steps=steps,
            runs=runs,
            seed=segment_seed(seed, j),
            noise=noise,
            first_run=first_run,
            actuator=actuator,
            estimator=estimator,
            trajectories=True,
        )
        results.append(_body_result(out, seg.direction))
        body = results[-1].poses[np.arange(out.runs), out.row_counts - 1].copy()
    return ManeuverResult(segments, tuple(results), int(seed))


# --- an example: parallel parking ----------------------------------------------------------


def parallel_parking_waypoints(
    radius: float = 5.0,
    offset: float = 2.5,
    approach: float = 8.0,
    settle: float = 1.5,
    spacing: float = 0.05,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Waypoints and directions of a parallel-parking manoeuvre with two cusps.

    The kerb runs along ``y = 0``, the slot's centre line is ``y = 0``, the lane's is
    ``y = offset``; all turns are arcs of the rear axle's minimum turning radius ``radius``.

    1. forward from ``(0, offset)`` along ``+x`` for ``approach`` metres to ``A = (approach,
       offset)`` (cusp 1);
    2. reversing, an S of two arcs of radius ``radius`` turning by
       ``a = arccos(1 - offset / (2 radius))`` each, first towards the kerb, then back to the
       lane's direction: each moves the rear axle ``radius (1 - cos a) = offset / 2`` towards
       the kerb and ``radius sin a`` back, to ``B = (approach - 2 radius sin a, 0)`` (cusp 2);
    3. forward along ``+x`` for ``settle`` metres.

    Each straight and arc is sampled at equal steps of at most ``spacing`` metres (the
    waypoints lie on the exact curve); the direction of a waypoint is that of the stretch
    leaving it.

    Parameters
    ----------
    radius : float
        Turning radius [m] of the rear axle, > ``offset / 4``.
    offset : float
        Lateral distance [m] from the lane to the slot, > 0.
    approach, settle : float
        Lengths [m] of the two forward straights, > 0; ``approach > 2 radius sin a``.
    spacing : float
        Largest distance [m] between waypoints, > 0.

    Returns
    -------
    points : ndarray, shape (N, 2)
    directions : ndarray of int, shape (N,)
    """
    for name, value in (
        ("radius", radius),
        ("offset", offset),
        ("approach", approach),
        ("settle", settle),
        ("spacing", spacing),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} must be a finite number > 0 m, got {value!r}")
    if offset >= 4.0 * radius:
        raise ParameterError(f"offset = {offset!r} m must be < 4 radius = {4.0 * radius!r} m")
    a = math.acos(1.0 - offset / (2.0 * radius))
    back = 2.0 * radius * math.sin(a)
    if approach <= back:
        raise ParameterError(f"approach = {approach!r} m must be > 2 radius sin a = {back:.6g} m")

    def fractions(length: float) -> NDArray[np.float64]:
        return np.linspace(0.0, 1.0, max(1, math.ceil(length / spacing)) + 1)

    f = fractions(approach)
    straight1 = np.stack((approach * f, np.full_like(f, offset)), axis=1)
    # arc 1: travel heading pi -> pi + a, counter-clockwise, centre (approach, offset - R)
    h = math.pi + a * fractions(radius * a)
    c1 = np.array([approach, offset - radius])
    arc1 = c1 + radius * np.stack((np.sin(h), -np.cos(h)), axis=1)
    # arc 2: travel heading pi + a -> pi, clockwise, centre arc1[-1] + R (-sin a, cos a)
    h2 = math.pi + a * (1.0 - fractions(radius * a))
    c2 = arc1[-1] + radius * np.array([-math.sin(a), math.cos(a)])
    arc2 = c2 + radius * np.stack((-np.sin(h2), np.cos(h2)), axis=1)
    f = fractions(settle)
    straight2 = np.stack((approach - back + settle * f, np.zeros_like(f)), axis=1)
    points = np.vstack((straight1, arc1[1:], arc2[1:], straight2[1:]))
    directions = np.ones(len(points), dtype=np.int64)
    n1 = len(straight1) - 1  # row of A
    n2 = n1 + len(arc1) - 1 + len(arc2) - 1  # row of B
    directions[n1:n2] = -1
    # exact cusp and end points (no rounding drift from the arcs)
    points[n2] = (approach - back, 0.0)
    return points, directions


# --- experiment files ------------------------------------------------------------------------


def maneuver_segments(table: Mapping[str, Any]) -> tuple[PathSegment, ...]:
    """The segments of a resolved ``[road] type = "maneuver"`` table.

    Raises
    ------
    ConfigError
        Naming the file and its line for a bad waypoint file or a cusp in conflict with the
        direction column.
    """

    path = Path(table["file"])
    where = f"[road] file = {table['file']!r}"
    try:
        points, directions, lines = read_directed_waypoints(path)
        return split_at_cusps(points, directions, table.get("cusp_deg", CUSP_DEG))
    except ManeuverError as exc:
        if exc.index is None:
            if not lines:  # as a waypoint file with a header and no row says it
                raise ConfigError(
                    f"{where}: {path.name}: line 1: a header and no waypoint ({exc.reason})"
                ) from None
            raise ConfigError(f"{where}: {path.name}: {exc.reason}") from None
        line = lines[exc.index]
        raise ConfigError(f"{where}: {path.name}: line {line}: {exc.reason}") from None
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _start_pose(segments: tuple[PathSegment, ...], sim: Mapping[str, Any]) -> np.ndarray:
    """The body start pose: absolute, or relative to the start of the first segment
    (``start_lateral`` left of the vehicle, ``start_heading_deg`` from the body reference
    heading)."""
    if "start_x" in sim:
        return np.array([sim["start_x"], sim["start_y"], math.radians(sim["start_yaw_deg"])])
    first = segments[0]
    road = first.road()
    travel = road.pose_at(
        0.0, first.direction * sim["start_lateral"], math.radians(sim["start_heading_deg"])
    )
    return body_poses(travel, first.direction)


def run_maneuver(config: Any) -> ManeuverResult:
    """Simulate every run of a validated experiment with ``[road] type = "maneuver"``.

    The controller, vehicle, noise, actuator and estimator are built by
    :func:`utpp.sim.experiment.build_experiment` with its checks: none of them depends on the road,
    so they are built for a straight road through the first waypoint (the road itself is
    not used).
    """

    if not isinstance(config, ExperimentConfig) or config.road.get("type") != "maneuver":
        raise ParameterError("run_maneuver needs an ExperimentConfig with [road] type = 'maneuver'")
    segments = maneuver_segments(config.road)
    s = config.simulation
    (x0, y0), (x1, y1) = segments[0].points[:2]
    line = {
        "type": "line",
        "point_x": float(x0),
        "point_y": float(y0),
        "heading_deg": math.degrees(math.atan2(y1 - y0, x1 - x0)),
    }
    sim = {k: v for k, v in s.items() if k not in ("start_lateral", "start_heading_deg")}
    sim.update(start_x=float(x0), start_y=float(y0), start_yaw_deg=0.0)
    parts = build_experiment(dataclasses.replace(config, road=line, simulation=sim))
    if parts.loop_only_key is not None:
        raise ConfigError(
            f"{parts.loop_only_key}: not on a manoeuvre ([road] type = 'maneuver' drives its "
            "segments at [vehicle] speed with the pose seen as it is); remove it"
        )
    if any(seg.direction < 0 for seg in segments) and isinstance(parts.controller, Stanley):
        raise ConfigError(
            "[controller] type = 'stanley': the manoeuvre reverses, and under the reversal "
            "transform Stanley's front-axle reference would be a point one wheelbase behind the "
            "rear axle (no axle of the vehicle); use pp, utpp, mc-pp or ci-pp"
        )
    step = parts.vehicle.speed * parts.dt
    for j, seg in enumerate(segments):
        if seg.length < step:
            raise ConfigError(
                f"[road] file = {config.road['file']!r}: segment {j} (waypoint rows "
                f"{seg.rows[0]} to {seg.rows[1]}) is {seg.length:.6g} m long, shorter than one "
                f"step [vehicle] speed * [simulation] dt = {step:.6g} m"
            )
    return simulate_maneuver(
        segments,
        parts.controller,
        parts.vehicle,
        start=_start_pose(segments, s),
        dt=parts.dt,
        steps=parts.steps,
        runs=parts.runs,
        seed=parts.seed,
        noise=parts.noise,
        actuator=parts.actuator,
        estimator=parts.estimator,
        lookahead_point=config.controller["lookahead_point"],
    )


def describe(result: ManeuverResult) -> str:
    """One line per segment: its direction, length and how many runs reached its end."""
    reached = result.reached_end.sum(axis=0)
    return "\n".join(
        f"segment {j}: {'forward' if seg.direction > 0 else 'reversing'}, {seg.length:.3f} m, "
        f"{int(reached[j])}/{result.runs} runs reached its end"
        + ("" if reached[j] == result.runs else " (the others ran out of [simulation] steps)")
        for j, seg in enumerate(result.segments)
    )


def maneuver_tables(result: ManeuverResult) -> tuple[dict[str, Any], dict[str, Any]]:
    """The long-format trajectory columns ``run, segment, direction, step, t, x, y, yaw,
    steer, lateral`` (``t`` from the start of the manoeuvre) and the metric columns ``run,
    segment, direction, length, reached_end, <metrics>`` (one row per run and segment)."""
    traj: dict[str, list[NDArray[Any]]] = {k: [] for k in _TRAJ}
    rows: dict[str, list[NDArray[Any]]] = {}
    starts, reached = result.start_times, result.reached_end
    for j, (seg, r, m) in enumerate(
        zip(result.segments, result.results, result.metrics(), strict=True)
    ):
        n = r.steps + 1
        valid = (np.arange(n)[None, :] < r.row_counts[:, None]).ravel()
        run = np.repeat(np.arange(r.first_run, r.first_run + r.runs), n)
        cols = {
            "run": run,
            "segment": np.full(run.shape, j),
            "direction": np.full(run.shape, seg.direction),
            "step": np.tile(np.arange(n), r.runs),
            "t": (starts[:, j : j + 1] + np.arange(n)[None, :] * r.dt).ravel(),
            "x": r.poses[..., 0].ravel(),
            "y": r.poses[..., 1].ravel(),
            "yaw": r.poses[..., 2].ravel(),
            "steer": r.steer.ravel(),
            "lateral": r.lateral.ravel(),
        }
        for k in _TRAJ:
            traj[k].append(cols[k][valid])
        per_run = {
            "run": np.arange(r.first_run, r.first_run + r.runs),
            "segment": np.full(r.runs, j),
            "direction": np.full(r.runs, seg.direction),
            "length": np.full(r.runs, seg.length),
            "reached_end": reached[:, j].astype(np.int64),
            **m.as_columns(),
        }
        for k, v in per_run.items():
            rows.setdefault(k, []).append(np.asarray(v))
    return (
        {k: np.concatenate(v) for k, v in traj.items()},
        {k: np.concatenate(v) for k, v in rows.items()},
    )


_TRAJ = ("run", "segment", "direction", "step", "t", "x", "y", "yaw", "steer", "lateral")
