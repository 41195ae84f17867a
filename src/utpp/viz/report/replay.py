"""What a replay shows at each step: the runs re-simulated, with the controller's look-ahead.

The result folders keep the trajectories of ``utpp simulate`` (optionally) and only metrics
for ``utpp compare``; neither keeps the look-ahead points. A replay therefore re-runs the
wanted runs from the folder's experiment files (on the folder's copy of its road file,
:mod:`utpp.sim.inputs`): run ``k`` is a pure function of
``(config, seed, k)`` (:mod:`utpp.sim.simulate`), so ``simulate(first_run=k)`` gives the same
bytes as the original command, and :func:`load_replay` checks that it does (against the
stored ``metrics.csv``) before anything is drawn.

The look-ahead of every row is then recomputed from the pose the controller was given (the
true pose, or the perceived / filtered one under the measurement model) by the compiled
steering law's own pieces (:mod:`utpp.kernels.control`, :mod:`utpp.kernels.road`): the
look-ahead distance ``d_l`` (eq. 22 or the adaptive law), the target of the pose on the road
and, for UTPP, the targets of its six other sigma points ``X_0 +- sqrt(L + lambda) S_j``
(paper eq. 3-5) on the mean pose's local road model, exactly as :func:`utpp.kernels.control.
utpp_angle` evaluates them. The UT mean of the pursuit angles of these targets is the
steering of the row (tested).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from utpp.controllers.compiled import controller_vector
from utpp.errors import ResultFolderError
from utpp.kernels import control as kc
from utpp.kernels.lookahead import local_model, model_target, plain_target
from utpp.kernels.road import RoadTable, project
from utpp.kernels.ukf import cholesky_factor
from utpp.roads.base import Road
from utpp.roads.curve import CurveRoad, LaneCurve
from utpp.roads.table import build_table, frames, project_points
from utpp.sim.config import ConfigError, ExperimentConfig, load_config
from utpp.sim.experiment import build_experiment
from utpp.sim.metrics import LANE_HALF_WIDTH, METRIC_NAMES
from utpp.sim.simulate import SimulationResult, result_metrics, simulate

__all__ = [
    "ControllerReplay",
    "ReportError",
    "RoadOutline",
    "lookahead_targets",
    "replay_controller",
    "road_outline",
]

SIGMA_POINTS = 7
"""Sigma points of the 3-dimensional pose (2 L + 1)."""

_STANLEY, _REAR_WHEEL = int(kc.ControlLaw.STANLEY), int(kc.ControlLaw.REAR_WHEEL)
_LQR = int(kc.ControlLaw.LQR)  # the laws without a look-ahead point


class ReportError(ResultFolderError):
    """A result folder that cannot be reported or animated (missing or inconsistent files)."""


@njit(cache=True, parallel=True)
def _targets(tab, ctrl, poses, stations, speed, factors, has_factor, out):
    """Per pose ``i``: ``out[i, 0]`` the look-ahead distance [m] (NaN for Stanley), then the
    world ``(x, y)`` of the 7 sigma points' targets (rows 1..14, sigma point 0 the pose's
    own; NaN beyond the first for non-UT controllers) and their 7 fallback flags (15..21)."""
    kind = int(ctrl[kc.C_TYPE])
    root = math.sqrt(ctrl[kc.C_UT_SCALE]) if kind == kc.ControlLaw.UTPP else 0.0
    for i in prange(poses.shape[0]):
        for c in range(out.shape[1]):
            out[i, c] = np.nan
        x, y, yaw = poses[i, 0], poses[i, 1], poses[i, 2]
        # plain comparisons: numba prunes them for a constant ``kind``
        if np.isnan(x) or kind == _STANLEY or kind == _REAR_WHEEL or kind == _LQR:  # noqa: SIM109
            continue
        s0 = project(tab, x, y, stations[i])
        d = kc.lookahead_distance(tab, ctrl, x, y, s0, speed, factors[i], has_factor)
        out[i, 0] = d
        c0, s0_ = math.cos(yaw), math.sin(yaw)
        if kind == kc.ControlLaw.UTPP:
            tx, ty, fb, model = local_model(tab, x, y, yaw, d, s0)
        else:
            tx, ty, fb, _ = plain_target(tab, x, y, yaw, d, s0)
        out[i, 1], out[i, 2] = x + c0 * tx - s0_ * ty, y + s0_ * tx + c0 * ty
        out[i, 15] = 1.0 if fb else 0.0
        if kind != kc.ControlLaw.UTPP:
            continue
        k = 1
        for j in range(3):
            dx, dy, dyaw = root * factors[i, 0, j], root * factors[i, 1, j], root * factors[i, 2, j]
            cd, sd = (1.0, 0.0) if dyaw == 0.0 else (math.cos(dyaw), math.sin(dyaw))
            for sign in (1.0, -1.0):
                px, py = x + sign * dx, y + sign * dy
                cy, sy = c0 * cd - sign * s0_ * sd, s0_ * cd + sign * c0 * sd
                tx, ty, fbi = model_target(tab, model, px, py, cy, sy, d)
                out[i, 1 + 2 * k], out[i, 2 + 2 * k] = (
                    px + cy * tx - sy * ty,
                    py + sy * tx + cy * ty,
                )
                out[i, 15 + k] = 1.0 if fbi else 0.0
                k += 1


def lookahead_targets(
    table: RoadTable,
    controller: object,
    poses: NDArray[np.float64],
    stations: NDArray[np.float64],
    speed: float,
    factors: NDArray[np.float64] | None = None,
    has_factor: bool | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Look-ahead distances and targets of a batch of poses, as the steering law sees them.

    Parameters
    ----------
    table : RoadTable
        The road's compiled table.
    controller : PurePursuit, UnscentedPurePursuit, MonteCarloPurePursuit,
        ConfidencePurePursuit or Stanley
    poses : ndarray, shape (..., 3)
        The poses the controller was given ``(x, y, yaw)`` [m, m, rad]; NaN rows give NaN.
    stations : ndarray, shape (...)
        Station hints [m] for the projections (NaN: a global search).
    speed : float
        The nominal speed [m/s] of the look-ahead law.
    factors : ndarray, shape (..., 3, 3) or (3, 3), optional
        The pose covariance factors (a filter's); default the controller's own.
    has_factor : bool, optional
        Whether the adaptive law's ``k_sigma`` term sees a covariance (default: the
        simulator's rule, every controller but PP, or a filter).

    Returns
    -------
    distance : ndarray, shape (...)
        ``d_l`` [m]; NaN for Stanley (no look-ahead point).
    targets : ndarray, shape (..., 7, 2)
        World ``(x, y)`` [m] of the sigma points' targets, index 0 the pose's own target
        (the look-ahead point); indices 1..6 ``+S_1, -S_1, +S_2, ...`` for UTPP, NaN else.
    fallback : ndarray of bool, shape (..., 7)
        Where a target is the fallback one (the look-ahead circle missed the road).
    """
    ctrl, own = controller_vector(controller)
    q = np.asarray(poses, dtype=np.float64)
    shape = q.shape[:-1]
    flat = np.ascontiguousarray(q.reshape(-1, 3))
    n = flat.shape[0]
    st = np.ascontiguousarray(np.broadcast_to(stations, shape).reshape(-1), dtype=np.float64)
    f = own if factors is None else np.asarray(factors, dtype=np.float64)
    f = np.ascontiguousarray(np.broadcast_to(f, (*shape, 3, 3)).reshape(n, 3, 3))
    if has_factor is None:
        has_factor = int(ctrl[kc.C_TYPE]) != kc.ControlLaw.PP or factors is not None
    out = np.empty((n, 1 + 2 * SIGMA_POINTS + SIGMA_POINTS))
    _targets(table, ctrl, flat, st, float(speed), f, bool(has_factor), out)
    distance = out[:, 0].reshape(shape)
    targets = out[:, 1 : 1 + 2 * SIGMA_POINTS].reshape(*shape, SIGMA_POINTS, 2)
    fallback = (out[:, 1 + 2 * SIGMA_POINTS :] == 1.0).reshape(*shape, SIGMA_POINTS)
    return distance, targets, fallback


# --- roads ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class RoadOutline:
    """The road as drawn: its centre line and, where known, the lane edges.

    Attributes
    ----------
    center : ndarray, shape (n, 2)
        The tracked line [m].
    left, right : ndarray, shape (n, 2), or None
        The lane's edges [m]: an OpenDRIVE lane's borders (its centre line +- half its
        width along the reference line's normal); None where the file gives no width.
    band : float or None
        Half width [m] of the band drawn instead, when there are no lane edges: the
        metrics' lane half width (``time_outside_lane``).
    closed : bool
    """

    center: NDArray[np.float64]
    left: NDArray[np.float64] | None
    right: NDArray[np.float64] | None
    band: float | None
    closed: bool


def _lane_edges(curve: LaneCurve, u: NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray] | None:
    """Left and right borders of an OpenDRIVE lane at curve stations ``u``, or None."""
    road: Any = curve.road  # an opendrive.Road and its LaneChain (typed object in LaneCurve)
    chain: Any = curve.chain
    if chain.reference or not any(chain.lane_ids):
        return None
    s = np.clip(curve.start + u, chain.s_start, chain.s_end)
    t = road.lane_lateral_offset(s, chain)
    width = np.empty_like(s)
    starts = np.array([road.lane_sections[j].s for j in chain.section_indices])
    which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)
    for k, j in enumerate(chain.section_indices):
        mask = which == k
        if not mask.any():
            continue
        section = road.lane_sections[j]
        lane = section.lane(chain.lane_id_in(j))
        if lane is None or not lane.widths:
            return None
        width[mask] = lane.width(s[mask] - section.s)
    ref = road.reference_point(s)
    heading = road.reference_heading(s)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    left = ref + (t + 0.5 * width)[:, None] * normal
    right = ref + (t - 0.5 * width)[:, None] * normal
    return left, right


def road_outline(
    road: Road,
    *,
    spacing: float | None = None,
    band: float = LANE_HALF_WIDTH,
    near: NDArray[np.float64] | None = None,
) -> RoadOutline:
    """The centre line (and lane edges) of a road, sampled every ``spacing`` metres.

    Parameters
    ----------
    road : Road
    spacing : float, optional
        Sample spacing [m]; default ``length / 2000`` clipped to [0.05, 2] m.
    band : float
        Half width [m] of the band drawn when the lane edges are not known.
    near : ndarray, shape (n, 2), optional
        Points [m] (the runs' paths) that an unbounded road (a line) is drawn around: from
        20 m before the first of their stations to 20 m after the last.
    """
    table = build_table(road)
    length = float(road.length)
    if math.isinf(length):
        if near is None or not np.isfinite(near).any():
            lo, hi = -50.0, 50.0
        else:
            pts = near[np.isfinite(near).all(axis=1)]
            s = project_points(table, pts, None)
            lo, hi = float(s.min()) - 20.0, float(s.max()) + 20.0
        u = np.linspace(lo, hi, 3)
        return RoadOutline(frames(table, u)[:, :2], None, None, band, False)
    step = spacing if spacing is not None else min(max(length / 2000.0, 0.05), 2.0)
    n = max(math.ceil(length / step), 2) + 1
    u = np.linspace(0.0, length, n)
    center = frames(table, u)[:, :2]
    edges = None
    if isinstance(road, CurveRoad) and isinstance(road.curve, LaneCurve):
        edges = _lane_edges(road.curve, u)
    if edges is None:
        return RoadOutline(center, None, None, band, bool(road.closed))
    return RoadOutline(center, edges[0], edges[1], None, bool(road.closed))


# --- runs -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ControllerReplay:
    """Runs of one controller, re-simulated, with their look-ahead targets.

    Attributes
    ----------
    label : str
    kind : str
        Controller type (``pp``, ``utpp``, ...).
    config : ExperimentConfig
    road : Road
    result : SimulationResult
        Runs ``first_run .. first_run + runs - 1``.
    distance : ndarray, shape (runs, steps + 1)
        Look-ahead distance [m] of every row (NaN for Stanley and after a run's end).
    targets : ndarray, shape (runs, steps + 1, 7, 2)
        World targets [m] (see :func:`lookahead_targets`).
    seen : ndarray, shape (runs, steps + 1, 3)
        The pose the controller was given.
    wheelbase : float
        [m].
    """

    label: str
    kind: str
    config: ExperimentConfig
    road: Road
    result: SimulationResult
    distance: NDArray[np.float64]
    targets: NDArray[np.float64]
    seen: NDArray[np.float64]
    wheelbase: float


def _factors(result: SimulationResult) -> NDArray[np.float64] | None:
    """The filter's covariance factors per row (None without a filter), as the loop's."""
    if result.estimate_cov is None:
        return None
    cov = result.estimate_cov.reshape(-1, 3, 3)
    out = np.zeros_like(cov)
    for i in range(cov.shape[0]):
        if np.all(np.isfinite(cov[i])):
            cholesky_factor(np.ascontiguousarray(cov[i]), out[i])
    return out.reshape(result.estimate_cov.shape)


def replay_controller(
    label: str, config: ExperimentConfig, runs: tuple[int, int] | None = None
) -> ControllerReplay:
    """Re-simulate runs ``[first, stop)`` of an experiment and compute their look-ahead.

    Parameters
    ----------
    label : str
        The controller's label.
    config : ExperimentConfig
    runs : (int, int), optional
        First run and stop (exclusive); default all the config's runs.
    """
    experiment = build_experiment(config)
    kwargs = experiment.simulate_kwargs()
    first, stop = (0, experiment.runs) if runs is None else runs
    start = np.asarray(kwargs["start"], dtype=np.float64)
    if start.ndim == 2:
        kwargs["start"] = start[first:stop]
    kwargs.update(runs=stop - first, first_run=first)
    result = simulate(**kwargs)
    seen = result.poses if result.observed is None else result.observed
    station = result.station if result.station is not None else np.full(seen.shape[:2], np.nan)
    table = build_table(experiment.road)
    distance, targets, _ = lookahead_targets(
        table,
        experiment.controller,
        seen,
        station,
        experiment.vehicle.speed,
        _factors(result),
        None if result.estimate_cov is None else True,
    )
    return ControllerReplay(
        label=label,
        kind=str(config.controller["type"]),
        config=config,
        road=experiment.road,
        result=result,
        distance=distance,
        targets=targets,
        seen=seen,
        wheelbase=float(experiment.vehicle.wheelbase),
    )


def read_metrics(path: Path) -> list[dict[str, str]]:
    """The rows of a ``metrics.csv`` as dicts of strings."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except OSError as exc:
        raise ReportError(f"{path}: cannot read ({exc.strerror or exc})") from None


def check_reproduced(replay: ControllerReplay, rows: list[dict[str, str]], where: Path) -> None:
    """Refuse a replay whose metrics differ from the folder's ``metrics.csv`` rows (the same
    runs re-simulated must give the same bytes; a difference means another version of the
    package or an edited folder)."""
    metrics = result_metrics(replay.result).as_columns()
    by_run = {int(r["run"]): r for r in rows}
    first = replay.result.first_run
    for i in range(replay.result.runs):
        row = by_run.get(first + i)
        if row is None:
            raise ReportError(f"{where}: no metrics of run {first + i} for {replay.label!r}")
        for name in METRIC_NAMES:
            if name not in row:
                raise ReportError(f"{where}: column {name!r} missing")
            stored, again = float(row[name]), float(metrics[name][i])
            if not (stored == again or (math.isnan(stored) and math.isnan(again))):
                raise ReportError(
                    f"{where}: run {first + i} of {replay.label!r} does not reproduce "
                    f"({name} = {stored!r} stored, {again!r} re-simulated); the folder was "
                    "written by another version of utpp or edited"
                )


def load_config_file(path: Path) -> ExperimentConfig:
    """An experiment file of a result folder, with a clear error if it is missing.

    Its road file is the folder's own copy (``road/``, named relative to the file with its
    SHA-256, :mod:`utpp.sim.inputs`), so a moved folder replays without the inputs it was
    made from; a copy that is missing or changed is refused naming this file.
    """
    if not path.is_file():
        raise ReportError(f"{path}: not found (the folder is not a complete utpp result)")
    try:
        config = load_config(path)
    except ConfigError as exc:
        message = str(exc)
        if not message.startswith(str(path)):
            message = f"{path}: {message}"
        raise ReportError(message) from None
    if config.road["type"] == "maneuver":
        raise ReportError(
            f"{path}: [road] type = 'maneuver': the replay of a manoeuvre (several segments, "
            "forward and reversing) is not supported; the folder's maneuver.png shows it"
        )
    return config
