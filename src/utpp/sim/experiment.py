"""The objects an experiment file describes: its road, controller, vehicle, noise and
estimator, built from a validated :class:`~utpp.sim.config.ExperimentConfig`.

Reading and checking an experiment file (:mod:`utpp.sim.config`) imports none of these objects
nor the compiled code (numba) behind them; building them does, and checks what needs them:

Road ends: on an open road the start (``[road] s_start``, or the station the start pose
projects to) must leave at least one step ``speed * dt`` of road before the end of the road,
or of the lane for an OpenDRIVE lane that ends early (:func:`build_experiment`). The other
checks here relate keys of several sections (``[controller] max_lookahead`` and
``min_lookahead``, ``[estimator]`` and ``[noise]``, ``[noise] lateral_limit`` and a circle's
radius, ``[vehicle] regulated_min_speed`` and ``speed``), or a map file's content.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from utpp.controllers import registry
from utpp.errors import ConfigError
from utpp.roads.circle import Circle
from utpp.roads.formats import map_format
from utpp.roads.line import Line
from utpp.sim.config import ExperimentConfig
from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles.kinematic import DYNAMIC_MODELS, MAX_DELAY, Actuator, Vehicle
from utpp.vehicles.parameters import VehicleParameters
from utpp.vehicles.speed_profile import SpeedProfile

if TYPE_CHECKING:  # the controller is built through the registry, by its type
    from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
    from utpp.controllers.pure_pursuit import PurePursuit
    from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit
    from utpp.roads.base import Road
    from utpp.roads.curve import CurveRoad, LaneCurve

__all__ = ["Experiment", "build_experiment", "build_road"]


@dataclass(frozen=True)
class Experiment:
    """The objects an :class:`ExperimentConfig` describes, ready for :func:`utpp.sim.simulate`."""

    road: Road
    controller: (
        PurePursuit | UnscentedPurePursuit | MonteCarloPurePursuit | ConfidencePurePursuit | Stanley
    )
    vehicle: Vehicle
    noise: PaperNoise | MeasurementNoise | None
    start: np.ndarray
    dt: float
    steps: int
    runs: int
    seed: int
    covariance: PoseCovariance
    actuator: Actuator | None = None
    estimator: UkfParameters | None = None
    speed_profile: SpeedProfile | None = None
    localization_delay: float = 0.0

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`utpp.sim.simulate.simulate` (``actuator``,
        ``estimator``, ``speed_profile`` and ``localization_delay`` only when set)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "covariance"}
        for name in ("actuator", "estimator", "speed_profile"):
            if out[name] is None:
                del out[name]
        if not out["localization_delay"]:
            del out["localization_delay"]
        return out

    @property
    def loop_only_key(self) -> str | None:
        """The experiment-file key of a setting that only the closed loop of ``simulate`` (and
        the Gymnasium environment) models, if one is set: ``"[speed_profile]"`` or
        ``"[noise] localization_delay"``; None otherwise. ``Tracker`` and manoeuvres refuse
        such an experiment, naming the key."""
        if self.speed_profile is not None:
            return "[speed_profile]"
        if self.localization_delay:
            return "[noise] localization_delay"
        return None


def _std(table: Mapping[str, Any]) -> PoseCovariance:
    if "covariance" in table:
        return PoseCovariance.from_matrix(table["covariance"])
    return PoseCovariance.from_std(
        table["sigma_x"], table["sigma_y"], math.radians(table["sigma_yaw_deg"])
    )


def build_road(table: Mapping[str, Any], lookahead_point: str = "exact") -> Road:
    """The road of a resolved ``[road]`` table.

    ``lookahead_point`` (``"exact"`` or ``"osculating"``) applies to the road types given by
    stations (opendrive, waypoints, path); lines and circles always use their closed forms.
    """
    kind = table["type"]
    if kind == "circle":
        return Circle(table["center_x"], table["center_y"], table["radius"], table["direction"])
    if kind == "line":
        if "slope" in table:
            return Line.from_slope_intercept(table["slope"], table["intercept"])
        return Line(table["point_x"], table["point_y"], math.radians(table["heading_deg"]))
    fmt = map_format(kind)
    try:
        return fmt.road(table, lookahead_point)
    except ConfigError:
        raise
    except ValueError as exc:  # OpenDriveError included
        what = f"file = {table['file']!r}" if "file" in table else "segments"
        raise ConfigError(f"[road] {what}: {exc}") from None


def _start_pose(
    road: Road, table: Mapping[str, Any], sim: Mapping[str, Any], step: float
) -> np.ndarray:
    """The start pose; on an open curve road it must leave one ``step = speed * dt`` [m] of
    road (of the lane, for an OpenDRIVE lane that ends early) ahead of it."""
    if "start_x" in sim:
        pose = np.array([sim["start_x"], sim["start_y"], math.radians(sim["start_yaw_deg"])])
        where = f"[simulation] start_x = {sim['start_x']!r}, start_y = {sim['start_y']!r}"
    else:
        curve = _curve_road(road)
        pose = curve.pose_at(
            _checked_s_start(curve, table["s_start"], step),
            sim["start_lateral"],
            math.radians(sim["start_heading_deg"]),
        )
        where = f"[simulation] start_lateral = {sim['start_lateral']!r}"
    open_curve = None if isinstance(road, Circle | Line) else _curve_road(road)
    if open_curve is not None and not open_curve.closed:
        # the station the closed loop starts from (a global projection, as utpp.sim.simulate's);
        # 1 um of slack for its rounding, so that s_start one step before the end still runs
        station = float(open_curve.project(pose[:2]))
        if station > open_curve.length - step + 1e-6:
            start = float(getattr(open_curve.curve, "start", 0.0))
            raise ConfigError(
                f"{where}: the start projects onto the road at s = {start + station:.6g} m, "
                + _end_problem(open_curve, start + station, step)
            )
    return pose


def _curve_road(road: Road) -> CurveRoad:
    """``road``, a road of :func:`build_road` that is no line or circle: a map format's
    :class:`~utpp.roads.curve.CurveRoad` (:meth:`utpp.roads.formats.MapFormat.road`)."""
    assert not isinstance(road, Circle | Line), road
    return cast("CurveRoad", road)


def _end_problem(road: CurveRoad, s: float, step: float) -> str:
    """Why road station ``s`` [m] leaves less than one ``step`` [m] of the open ``road``."""
    start = float(getattr(road.curve, "start", 0.0))
    end = start + road.length
    length = float(getattr(getattr(road.curve, "road", None), "length", end))
    if s >= length:
        return f"at or beyond the end of the road (length {length:.6g} m)"
    one_step = f"less than one step (speed * dt = {step:.6g} m) before the end of the"
    if end < length:  # an OpenDRIVE lane that ends before its road does (no successor)
        # only a LaneCurve's road is longer than the curve's end
        chain = cast("LaneCurve", road.curve).chain
        lane = f"lane: {chain} ends at s = {end:.6g} m, before the road's end at {length:.6g} m"
        return f"at or beyond the end of the {lane}" if s >= end else f"{one_step} {lane}"
    return f"{one_step} road at s = {end:.6g} m"


def _checked_s_start(road: CurveRoad, s_start: float, step: float) -> float:
    """The curve station of ``[road] s_start`` (a road station: an OpenDRIVE lane's curve
    starts at its chain's first station, ``LaneCurve.start``, 0 unless the lane begins
    later), refused at or within one ``step`` of the end of an open road or lane."""
    start = float(getattr(road.curve, "start", 0.0))
    where = f"[road] s_start = {s_start!r}"
    if road.closed:
        if s_start > start + road.length:
            raise ConfigError(
                f"{where}: beyond the end of the loop (length {start + road.length:.6g} m)"
            )
    elif s_start > start + road.length - step:
        raise ConfigError(f"{where}: {_end_problem(road, s_start, step)}")
    return s_start - start


def _parameters(v: Mapping[str, Any]) -> VehicleParameters | None:
    """The CommonRoad parameters of a ``ks``, ``st`` or ``std`` ``[vehicle]`` table."""
    if v["model"] not in DYNAMIC_MODELS:
        return None
    return VehicleParameters(v["parameters"], v.get("overrides", {}))


_ACTUATOR_KEYS: tuple[str, ...] = (
    "steer_time_constant",
    "steer_delay",
    "speed_time_constant",
    "speed_delay",
)
_ACTUATOR_KEYS += ("max_acceleration", "max_braking")


def _delays(actuator: Actuator, dt: float) -> tuple[str | None, str | None]:
    """Why each dead time of ``actuator`` is no whole number of periods ``dt`` (None if it
    is)."""
    out: list[str | None] = []
    for name in ("steer_delay", "speed_delay"):
        periods = getattr(actuator, name) / dt
        ok = abs(periods - round(periods)) <= 1e-6 and round(periods) <= MAX_DELAY
        out.append(
            None
            if ok
            else f"must be a whole number of periods ([simulation] dt = {dt!r} s), "
            f"at most {MAX_DELAY}"
        )
    return out[0], out[1]


def _speed_profile(table: Mapping[str, Any], speed: float) -> SpeedProfile | None:
    """The :class:`SpeedProfile` of a resolved ``[speed_profile]`` table (None if absent);
    ``max_speed`` defaults to ``[vehicle] speed``."""
    if not table:
        return None
    return SpeedProfile(
        table["max_lateral_accel"],
        table["max_accel"],
        table["max_brake"],
        table.get("max_speed", speed),
        table.get("station_step", 0.5),
    )


def _localization_delay(noise: Mapping[str, Any], dt: float) -> float:
    """``[noise] localization_delay`` [s] (0 if absent), a whole number of periods."""
    delay = float(noise.get("localization_delay", 0.0))
    periods = delay / dt
    if abs(periods - round(periods)) > 1e-6 or round(periods) > MAX_DELAY:
        raise ConfigError(
            f"[noise] localization_delay = {delay!r}: must be a whole number of periods "
            f"([simulation] dt = {dt!r} s), at most {MAX_DELAY}"
        )
    return delay


def build_experiment(config: ExperimentConfig) -> Experiment:
    """Turn a validated config into roads, controllers, vehicle and noise objects."""
    v, c, s = config.vehicle, config.controller, config.simulation
    n = config.noise
    max_steer = v.get("max_steer_deg")
    steer_limit = None if max_steer is None else math.radians(max_steer)
    if c.get("max_lookahead", math.inf) < c.get("min_lookahead", 0.0):
        raise ConfigError(
            f"[controller] max_lookahead = {c['max_lookahead']!r}: must be >= min_lookahead "
            f"{c['min_lookahead']!r}"
        )
    ukf = config.estimator["type"] == "ukf"
    measured = n["enabled"] and n["model"] == "measurement"
    if ukf and not measured:
        raise ConfigError(
            "[estimator] type = 'ukf': needs [noise] model = 'measurement' (and enabled = true)"
        )
    every = config.estimator.get("measurement_every", 1)
    if every != 1 and not ukf:
        raise ConfigError(
            f"[estimator] measurement_every = {every!r}: only a filter skips measurements; "
            "needs type = 'ukf'"
        )
    covariance = _std(config.uncertainty_vehicle) + _std(config.uncertainty_road)
    settings = registry.ExperimentSettings(
        v, c, config.ut, covariance, filtered=ukf, dt=s["dt"], experiment=config.to_dict()
    )
    controller = registry.controller_class(c["type"]).from_experiment(settings)
    road = build_road(config.road, c["lookahead_point"])
    if isinstance(road, Circle) and n["lateral_limit"] >= road.radius:
        raise ConfigError(
            f"[noise] lateral_limit = {n['lateral_limit']!r}: must be < the circle's radius "
            f"{road.radius!r}"
        )
    noise: PaperNoise | MeasurementNoise | None = None
    estimator = None
    if measured:
        process = PoseCovariance.from_std(
            n["process_sigma_x"], n["process_sigma_y"], math.radians(n["process_sigma_yaw_deg"])
        )
        noise = MeasurementNoise(
            process=process,
            vehicle=_std(config.uncertainty_vehicle),
            road=_std(config.uncertainty_road),
            correlation_time=n["road_correlation_time"],
        )
        if ukf:
            total = process.matrix + covariance.matrix
            if float(np.linalg.eigvalsh(total).min()) <= 0.0:
                raise ConfigError(
                    "[noise] process_sigma_x/process_sigma_y/process_sigma_yaw_deg: with "
                    "[estimator] type = 'ukf', process plus measurement covariance must be "
                    "positive definite (give every coordinate a non-zero variance)"
                )
            estimator = UkfParameters(
                process.matrix,
                covariance.matrix,
                measurement_every=config.estimator.get("measurement_every", 1),
            )
    elif n["enabled"]:
        noise = PaperNoise(covariance, n["lateral_limit"])
    actuator = None
    rate = v.get("max_steer_rate_deg")
    shaped = {k: v[k] for k in _ACTUATOR_KEYS if v.get(k)}
    if rate is not None or v["regulated_min_radius"] > 0 or shaped:
        if v["regulated_min_radius"] > 0 and v["regulated_min_speed"] > v["speed"]:
            raise ConfigError(
                f"[vehicle] regulated_min_speed = {v['regulated_min_speed']!r}: must be <= "
                f"speed {v['speed']!r}"
            )
        actuator = Actuator(
            max_steer=steer_limit,
            max_steer_rate=None if rate is None else math.radians(rate),
            regulated_min_radius=v["regulated_min_radius"],
            regulated_min_speed=v["regulated_min_speed"],
            **shaped,
        )
        for key, periods in zip(
            ("steer_delay", "speed_delay"), _delays(actuator, s["dt"]), strict=True
        ):
            if periods is not None:
                raise ConfigError(f"[vehicle] {key} = {v[key]!r}: {periods}")
    return Experiment(
        road=road,
        controller=controller,
        vehicle=Vehicle(v["wheelbase"], v["speed"], v["model"], _parameters(v)),
        noise=noise,
        start=_start_pose(road, config.road, s, v["speed"] * s["dt"]),
        dt=s["dt"],
        steps=s["steps"],
        runs=s["runs"],
        seed=s["seed"],
        covariance=covariance,
        actuator=actuator,
        estimator=estimator,
        speed_profile=_speed_profile(config.speed_profile, v["speed"]),
        localization_delay=_localization_delay(n, s["dt"]),
    )
