"""Open-loop replay of a recorded drive: what each controller would have steered.

For every pose message of a bag (:func:`utpp.sim.bag.read_drive`), each controller of a
``--controllers`` list (the specs of ``utpp compare``, :func:`utpp.study.compare.parse_specs`)
steers from that pose with that message's own covariance: the message's ``x, y, yaw``
block replaces ``[uncertainty.vehicle]``, and ``[uncertainty.road]`` still adds to it
(:func:`pose_factors`). The steering is :meth:`utpp.sim.tracker.Tracker.steer_sequence`, the
compiled step of :class:`~utpp.sim.tracker.Tracker` run over the messages in one call: the
station of each pose is searched from the previous one's, as in a real loop, but the poses
are the recorded ones (open loop: the steering does not move the vehicle). The actuator's
rate limit, which would depend on the replayed steering of the previous message, is not
applied; ``steer`` is the controller's command, within its steering limit.

The road is the path message (the first, or the latest before each pose), as a
:class:`~utpp.roads.curve.Polyline` through its points, or the experiment's ``[road]`` when no
path topic is given.

Outputs (:func:`write_replay`)
------------------------------
``steering.csv``
    One row per controller and pose message: ``t`` [s] (header stamp minus the first pose's),
    ``stamp`` [ns], ``controller``, ``steer`` [rad], ``lateral`` [m] (signed offset of the
    pose from the road, left positive), ``station`` [m], ``fallback`` (0/1: the look-ahead
    circle missed the road), ``speed`` [m/s] (the speed the look-ahead law used) and, with
    a command topic, ``recorded`` [rad] (the latest command received before the next pose
    message: the one the vehicle applied from this pose on; NaN where there is none yet, or
    for a ``Twist`` at zero speed).
``summary.json``
    The bag, its format and topics with their types and counts, the topics used, the
    message counts, the time span, the controllers with their steering statistics and
    provenance.
``steering.png``
    The steering of each controller over time, with the recorded command.
``experiment.toml``
    The experiment file the replay used (its resolved configuration).
``drive.npz``
    The poses steered (``stamps`` [ns], ``poses`` (n, 3) [m, m, rad], ``path_index``) and the
    paths used (``path_points`` [m], split at ``path_offsets``), for ``utpp report``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from utpp.controllers.python import PythonController
from utpp.errors import ConfigError, MapError
from utpp.roads.base import Road
from utpp.roads.curve import CurveRoad, Polyline
from utpp.sim.bag import Drive, stamp_text
from utpp.sim.config import ExperimentConfig, dump_config
from utpp.sim.output import atomic_output, provenance, write_json, write_table
from utpp.sim.tracker import Tracker
from utpp.study.compare import ControllerSpec, parse_specs
from utpp.uncertainty.unscented import PoseCovariance, sqrt_covariance
from utpp.viz.plotting import save_figure

__all__ = [
    "Replay",
    "pose_factors",
    "replay",
    "steering_figure",
    "steering_table",
    "summary",
    "write_files",
    "write_replay",
]


@dataclass(frozen=True, eq=False)
class Replay:
    """The steering of each controller on a recorded drive.

    Attributes
    ----------
    drive : Drive
    specs : tuple of ControllerSpec
    rows : ndarray of int64
        The pose messages steered (all but those before the first path).
    steer, lateral, station, speed : dict of str to ndarray
        Per controller label, one value per row [rad, m, m, m/s].
    fallback : dict of str to ndarray of bool
    """

    drive: Drive
    specs: tuple[ControllerSpec, ...]
    rows: NDArray[np.int64]
    steer: dict[str, NDArray[np.float64]]
    lateral: dict[str, NDArray[np.float64]]
    station: dict[str, NDArray[np.float64]]
    speed: dict[str, NDArray[np.float64]]
    fallback: dict[str, NDArray[np.bool_]]

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(s.label for s in self.specs)


def _road_covariance(config: ExperimentConfig) -> NDArray[np.float64]:
    table = config.uncertainty_road
    if "covariance" in table:
        return PoseCovariance.from_matrix(table["covariance"]).matrix
    return PoseCovariance.from_std(
        table["sigma_x"], table["sigma_y"], math.radians(table["sigma_yaw_deg"])
    ).matrix


def pose_factors(
    covariances: NDArray[np.float64],
    road: NDArray[np.float64],
    drive: Drive | None = None,
    rows: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """Lower-triangular factors ``S`` with ``S S^T = C_i + C_road`` (n, 3, 3).

    Positive definite sums by one batched Cholesky factorization; the others one by one
    (:func:`utpp.uncertainty.unscented.sqrt_covariance`: a coordinate of zero variance gets
    a zero row and column).

    Raises
    ------
    ConfigError
        A sum that is singular in another way, naming the message (``drive``, ``rows``).
    """
    total = covariances + road
    n = total.shape[0]
    out = np.zeros_like(total)
    if n == 0:
        return out
    try:
        return np.asarray(np.linalg.cholesky(total), dtype=np.float64)  # the usual case
    except np.linalg.LinAlgError:
        pass
    low = np.linalg.eigvalsh(total)[:, 0]
    scale = np.abs(np.diagonal(total, axis1=1, axis2=2)).max(axis=1)
    pd = low > 1e-12 * scale
    if pd.any():
        out[pd] = np.linalg.cholesky(total[pd])
    for i in np.flatnonzero(~pd):
        try:
            out[i] = sqrt_covariance(0.5 * (total[i] + total[i].T), "covariance")
        except ValueError as exc:
            where = f"pose {i}"
            if drive is not None:
                k = int(rows[i]) if rows is not None else int(i)
                where = (
                    f"{drive.pose_topic} message {k} (stamp {stamp_text(int(drive.stamps[k]))} s)"
                )
            raise ConfigError(
                f"{where}: covariance plus [uncertainty.road] is singular with correlated "
                f"coordinates ({exc}); the unscented transform needs a Cholesky factor"
            ) from None
    return out


def _roads(drive: Drive, config: ExperimentConfig, road: Road) -> list[Road]:
    if drive.path_topic is None:
        return [road]
    point = config.controller["lookahead_point"]
    roads: list[Road] = []
    for p, stamp in zip(drive.paths, drive.path_stamps, strict=True):
        try:
            roads.append(CurveRoad(Polyline(p), point))
        except MapError as exc:  # a path too long or too dense for a road table
            where = f"{drive.path_topic} message of stamp {stamp_text(int(stamp))} s"
            raise ConfigError(f"{where}: {exc}") from None
    return roads


def replay(drive: Drive, config: ExperimentConfig, controllers: str | Sequence[str]) -> Replay:
    """Steer every pose message of ``drive`` with each controller spec (module docstring).

    Raises
    ------
    ConfigError
        A bad spec (as ``utpp compare``), a speed whose look-ahead distance is not > 0.
    """
    runs = max(int(config.simulation["runs"]), 2)  # a comparison's; one pass here
    specs = tuple(parse_specs(config, controllers, runs=runs))
    for spec in specs:
        if isinstance(spec.built().controller, PythonController):  # "python" and "mpc"
            raise ConfigError(
                f"controller spec {spec.label!r}: type = {spec.kind!r} steers from Python in "
                "the closed loop only (utpp simulate, compare); utpp replay steers the "
                "compiled controllers (pp, utpp, mc-pp, ci-pp, stanley, rear-wheel, lqr)"
            )
    rows = np.flatnonzero(drive.path_index >= 0) if drive.path_topic else np.arange(len(drive))
    rows = rows.astype(np.int64)
    if rows.size == 0:
        raise ConfigError(
            f"--path-topic {drive.path_topic}: no pose message of {drive.pose_topic} comes after "
            "the first path message (with --path latest a pose needs an earlier path)"
        )
    poses = drive.poses[rows]
    index = drive.path_index[rows] if drive.path_topic else np.zeros(rows.size, dtype=np.int64)
    cuts = np.flatnonzero(np.diff(index)) + 1
    starts = np.concatenate(([0], cuts))
    ends = np.concatenate((cuts, [rows.size]))
    out: dict[str, dict[str, Any]] = {k: {} for k in ("steer", "lateral", "station", "speed")}
    fallback: dict[str, NDArray[np.bool_]] = {}
    roads_cache: dict[str, list[Road]] = {}
    factor_cache: dict[bytes, NDArray[np.float64]] = {}
    lateral_cache: dict[str, NDArray[np.float64]] = {}
    for spec in specs:
        experiment = spec.built()
        point = str(spec.config.controller["lookahead_point"])
        # the experiment's road when there is no path topic: its own key
        key = point if drive.path_topic else f"{point}:{spec.label}"
        roads = roads_cache.get(key)
        if roads is None:
            roads = roads_cache[key] = _roads(drive, spec.config, experiment.road)
        road_cov = _road_covariance(spec.config)
        factors = factor_cache.get(road_cov.tobytes())
        if factors is None:
            factors = pose_factors(drive.covariances[rows], road_cov, drive, rows)
            factor_cache[road_cov.tobytes()] = factors
        v = drive.speeds[rows]
        v = np.where(np.isnan(v), float(experiment.vehicle.speed), v)
        result = np.empty((rows.size, 4))
        for a, b in zip(starts, ends, strict=True):
            road = roads[int(index[a])]
            tracker = Tracker(
                road, experiment.controller, speed=float(experiment.vehicle.speed),
                dt=experiment.dt, seed=experiment.seed,
            )  # fmt: skip
            try:
                result[a:b] = tracker.steer_sequence(poses[a:b], v[a:b], factors[a:b])
            except ValueError as exc:
                raise ConfigError(f"controller {spec.label!r}: {exc}") from None
        lateral = lateral_cache.get(key)
        if lateral is None:  # the pose's offset from its road, the same for every controller
            lateral = np.empty(rows.size)
            for a, b in zip(starts, ends, strict=True):
                road = roads[int(index[a])]
                lateral[a:b] = road.lateral_offset(poses[a:b, :2], result[a:b, 0])
            lateral_cache[key] = lateral
        label = spec.label
        out["station"][label] = result[:, 0]
        out["steer"][label] = result[:, 2]
        out["lateral"][label] = lateral
        out["speed"][label] = v
        fallback[label] = result[:, 3] != 0.0
    return Replay(
        drive, specs, rows, out["steer"], out["lateral"], out["station"], out["speed"], fallback
    )


def steering_table(result: Replay) -> dict[str, NDArray[Any]]:
    """The columns of ``steering.csv`` (module docstring)."""
    d = result.drive
    stamps = d.stamps[result.rows]
    t = (stamps - d.stamps[0]).astype(np.float64) * 1e-9
    k = len(result.specs)
    cols: dict[str, NDArray[Any]] = {
        "t": np.tile(t, k),
        "stamp": np.tile(stamps, k),
        "controller": np.repeat(np.array(result.labels, dtype=object), result.rows.size),
        "steer": np.concatenate([result.steer[x] for x in result.labels]),
        "lateral": np.concatenate([result.lateral[x] for x in result.labels]),
        "station": np.concatenate([result.station[x] for x in result.labels]),
        "fallback": np.concatenate([result.fallback[x] for x in result.labels]).astype(np.int64),
        "speed": np.concatenate([result.speed[x] for x in result.labels]),
    }
    if d.command_topic is not None:
        cols["recorded"] = np.tile(d.commands[result.rows], k)
    return cols


def _rms(x: NDArray[np.float64]) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def summary(result: Replay, experiment_file: str | None = None) -> dict[str, Any]:
    """The content of ``summary.json`` (module docstring)."""
    d = result.drive
    recorded = d.commands[result.rows]
    controllers = []
    for label in result.labels:
        steer = result.steer[label]
        entry: dict[str, Any] = {
            "label": label,
            "rms_steer": _rms(steer),
            "max_abs_steer": float(np.max(np.abs(steer))) if steer.size else math.nan,
            "fallbacks": int(result.fallback[label].sum()),
            "rms_lateral": _rms(result.lateral[label]),
        }
        if d.command_topic is not None:
            entry["rms_difference_to_recorded"] = _rms(steer - recorded)
        controllers.append(entry)
    return {
        "command": "replay",
        "bag": str(d.bag),
        "storage": d.storage,
        "topics": [{"name": t.name, "type": t.msgtype, "count": t.count} for t in d.topics],
        "pose_topic": d.pose_topic,
        "pose_type": d.pose_type,
        "path_topic": d.path_topic,
        "speed_topic": d.speed_topic,
        "command_topic": d.command_topic,
        "command_type": d.command_type,
        "frame": d.frame,
        "counts": {
            "pose_messages": len(d),
            "poses_steered": int(result.rows.size),
            "poses_before_first_path": len(d) - int(result.rows.size),
            "path_messages": d.path_messages,
            "paths_used": len(d.paths),
        },
        "time_span": {
            "first_stamp": stamp_text(int(d.stamps[0])),
            "last_stamp": stamp_text(int(d.stamps[-1])),
            "duration_s": float(d.stamps[-1] - d.stamps[0]) * 1e-9,
        },
        "controllers": controllers,
        "experiment": experiment_file,
        "provenance": provenance(),
    }


def steering_figure(result: Replay, path: Path) -> None:
    """``steering.png``: each controller's steering [deg] over time [s], and the recorded
    command (at most 20,000 points a line: every k-th message of a longer drive)."""
    d = result.drive
    t = (d.stamps[result.rows] - d.stamps[0]).astype(np.float64) * 1e-9
    step = max(1, t.size // 20_000)
    fig, ax = plt.subplots(figsize=(9, 4))
    for label in result.labels:
        ax.plot(t[::step], np.degrees(result.steer[label][::step]), lw=1.0, label=label)
    if d.command_topic is not None:
        rec = d.commands[result.rows]
        ax.plot(
            t[::step], np.degrees(rec[::step]), "k--", lw=1.0, label=f"recorded {d.command_topic}"
        )
    ax.set_xlabel("t [s] (header stamps)")
    ax.set_ylabel("steering [deg]")
    ax.set_title(f"open-loop replay of {d.bag.name}: {d.pose_topic}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, str(path))


def write_replay(
    out_dir: str | Path,
    result: Replay,
    config: ExperimentConfig,
    experiment_file: str | None = None,
) -> list[Path]:
    """Write the replay folder (module docstring) through :func:`atomic_output`."""
    with atomic_output(out_dir) as stage:
        names = write_files(stage, result, config, experiment_file)
    return [Path(out_dir) / n for n in names]


def write_files(
    folder: Path, result: Replay, config: ExperimentConfig, experiment_file: str | None = None
) -> list[str]:
    """Write the files of the replay folder into ``folder`` (a staging folder); their names."""
    write_table(folder / "steering.csv", steering_table(result))
    write_json(folder / "summary.json", summary(result, experiment_file))
    (folder / "experiment.toml").write_text(dump_config(config), encoding="utf-8")
    steering_figure(result, folder / "steering.png")
    d = result.drive
    paths = d.paths if d.paths else (np.zeros((0, 2)),)
    np.savez_compressed(
        folder / "drive.npz",
        stamps=d.stamps[result.rows],
        poses=d.poses[result.rows],
        path_index=d.path_index[result.rows],
        path_points=np.concatenate(paths),
        path_offsets=np.cumsum([0] + [len(p) for p in paths]),
    )
    return ["drive.npz", "experiment.toml", "steering.csv", "steering.png", "summary.json"]
