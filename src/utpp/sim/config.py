"""Experiment files: a strict TOML schema, parsed into frozen dataclasses.

Every key has a type, a default and an allowed range. Unknown keys, wrong types and values
out of range raise :class:`ConfigError` with a one-line message naming the key, the value and
what was expected, e.g. ``[vehicle] speed = -1.0: must be in (0, 1000] m/s (...)``. The
resolved configuration (defaults filled in) is written back with :func:`dump_config`, so any
output can be re-run from its ``config.toml``.

Ranges
------
Besides its sign, every number that can make the closed loop overflow or produce NaN is
bounded where it is read, so that a run either starts or is refused with the reason:

* positions (``start_x``, ``start_y``, ``start_lateral``, circle centres, line and path
  points, line intercepts): ``|v| <= 1e7`` m (:data:`utpp.roads.keys.MAX_COORDINATE`,
  a continent; UTM eastings and northings fit). At 1e7 m the spacing of float64 is 2e-9 m, about the
  resolution the road projection and the look-ahead root are solved to;
* lengths (circle ``radius``, path segment ``length``, ``[noise] lateral_limit``, the
  ``sigma_x``, ``sigma_y`` and ``process_sigma_x/y`` standard deviations): at most 1e7 m;
* ``[vehicle] speed`` in (0, 1000] m/s (about three times the land speed record),
  ``wheelbase`` in [1e-3, 1000] m (Stanley and the yaw rate divide by it; 5e-324 gave NaN),
  ``max_steer_deg`` in [1e-6, 90) deg and ``max_steer_rate_deg`` >= 1e-6 deg/s (smaller
  limits round to 0 rad, which the controllers refuse);
* ``[simulation] dt`` in [1e-6, 10] s (1 us is faster than any steering controller, and a
  tiny period made the steering-rate metric ``d delta / dt`` overflow: 1e-300 s gave NaN;
  above 10 s a step drives blind for ``10 speed`` metres);
* yaw standard deviations (``sigma_yaw_deg``, ``process_sigma_yaw_deg``): at most 360 deg
  (one turn), and ``covariance`` variances at most 1e14 m^2 and (2 pi)^2 rad^2;
* ``[ut] alpha`` in [1e-4, 1e4] and ``alpha^2 (3 + kappa)`` in [3e-8, 3e8]: the UT weights
  ``1 / (2 alpha^2 (3 + kappa))`` stay finite (1e-300 made them divide by zero, 1e200
  overflow) and amplify the rounding of the steering angles by at most about 1e7 (1e-9 rad),
  and the sigma-point spread ``alpha sqrt(3 + kappa) sigma`` stays representable.

The checks that need the objects an experiment describes (the road's length, a map file's
content) or relate keys of several sections are made when they are built
(:func:`utpp.sim.experiment.build_experiment`). Reading and checking a file here imports
neither them nor the compiled code (numba) behind them: the controllers' keys come from the
registry's declarations (:mod:`utpp.controllers.registry`), the map formats' from theirs
(:mod:`utpp.roads.formats`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from utpp.controllers import registry
from utpp.controllers.keys import resolve_entry
from utpp.errors import ConfigError
from utpp.kernels.codes import LookaheadPoint, VehicleModel
from utpp.roads.formats import map_format, map_format_types
from utpp.roads.keys import LENGTH, MAX_LENGTH, PERIOD, SPEED, covariance_problem, with_schema
from utpp.roads.keys import Key as _Field
from utpp.roads.keys import at_least as _at_least
from utpp.roads.keys import coordinate as _coordinate
from utpp.roads.keys import non_negative as _non_negative
from utpp.roads.keys import object_schema as _object
from utpp.roads.keys import one_of as _one_of
from utpp.roads.keys import positive as _positive
from utpp.roads.keys import within as _within
from utpp.sim.examples import PACKAGE_PREFIX, package_path, portable_file
from utpp.sim.inputs import file_problem, file_sha256
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles import REGULATED_MIN_SPEED
from utpp.vehicles.parameters import PARAMETER_SETS, VehicleParameters, parameter_problem

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "apply_overrides",
    "dump_config",
    "json_schema",
    "load_config",
    "parse_config",
    "unread_keys",
]


# --- field specifications -------------------------------------------------------------------
# One mechanism for every section: utpp.roads.keys.Key (here _Field) and its checks; the
# controllers declare their [controller] and [ut] keys with it (utpp.controllers.registry).


_LENGTH = LENGTH
_SIGMA_XY = _within(0.0, MAX_LENGTH, "m", "a standard deviation within the 1e7 m of positions")
_SIGMA_YAW = _within(0.0, 360.0, "deg", "a standard deviation of at most one turn")
MAX_SEED = 2**63 - 1
"""Largest root seed: the simulation's Philox keys are 64-bit (:func:`utpp.sim.simulate`)."""
_SEED = with_schema(
    lambda v: None if 0 <= v <= MAX_SEED else "must be in [0, 2**63 - 1] (a 64-bit seed)",
    minimum=0,
    maximum=MAX_SEED,
)
_UT_SCALE = (3e-8, 3e8)  # alpha^2 (3 + kappa): the range of alpha in [1e-4, 1e4] at kappa = 0


def _spec(**entries: _Field) -> dict[str, _Field]:
    return entries


_LINE_SLOPE = _spec(slope=_Field(float, 0.0), intercept=_Field(float, 0.0, _coordinate))
_LINE_POINT = _spec(
    point_x=_Field(float, 0.0, _coordinate),
    point_y=_Field(float, 0.0, _coordinate),
    heading_deg=_Field(float, 0.0),
)
_CIRCLE = _spec(
    center_x=_Field(float, 0.0, _coordinate),
    center_y=_Field(float, 5.0, _coordinate),
    radius=_Field(float, 5.0, _LENGTH),
    direction=_Field(str, "ccw", _one_of("ccw", "cw")),
)


def _sha256(v: str) -> str | None:
    if len(v) == 64 and all(c in "0123456789abcdef" for c in v):
        return None
    return "must be 64 lowercase hex digits (a SHA-256)"


# the map formats of [road] (opendrive, waypoints, path, commonroad, lanelet2, maneuver) and
# their keys: utpp.roads.formats
CONTROLLER_TYPES = registry.controller_types()
"""The built-in ``[controller] type`` names: pure pursuit, UTPP, Monte Carlo PP,
confidence-band PP, Stanley. The schema reads the registry on every parse, so a type
registered later (:func:`utpp.controllers.register`) is allowed too
(:func:`utpp.controllers.controller_types`)."""
VEHICLE_MODELS = tuple(m.name.lower() for m in VehicleModel)
"""``[vehicle] model``: the vehicle models of :class:`utpp.kernels.codes.VehicleModel`
(``"paper"``, ``"exact"``, and CommonRoad's ``"ks"``, ``"st"``, ``"std"``)."""
_DYNAMIC_MODELS = ("ks", "st", "std")
LOOKAHEAD_POINTS = tuple(m.name.lower() for m in LookaheadPoint)
"""``[controller] lookahead_point``: how curve roads find the look-ahead point
(:class:`utpp.kernels.codes.LookaheadPoint`)."""

# the sections besides [controller] and [ut], which the controllers declare (_schema)
_SECTIONS: dict[str, dict[str, _Field]] = {
    "vehicle": _spec(
        wheelbase=_Field(
            float,
            1.0,
            _within(1e-3, 1e3, "m", "1 mm to 1 km; Stanley and the yaw rate divide by it"),
        ),
        speed=_Field(float, 1.0, SPEED),
        model=_Field(str, "paper", _one_of(*VEHICLE_MODELS)),
        max_steer_deg=_Field(
            float,
            None,
            lambda v: (
                None
                if 1e-6 <= v < 90.0
                else "must be in [1e-06, 90) deg (a smaller limit is no steering at all and "
                "rounds to 0 rad)"
            ),
        ),
        max_steer_rate_deg=_Field(
            float,
            None,
            lambda v: (
                None
                if v >= 1e-6
                else "must be >= 1e-06 deg/s (a smaller limit is no steering at all and rounds "
                "to 0 rad/s)"
            ),
        ),
        regulated_min_radius=_Field(float, 0.0, _non_negative),
        regulated_min_speed=_Field(float, REGULATED_MIN_SPEED, _positive),
        # the actuators (utpp.vehicles.kinematic.Actuator): dead times and lags [s], limits;
        # absent (so not in a resolved config) unless given: none
        steer_time_constant=_Field(float, None, _within(0.0, 100.0, "s", "a lag of 100 s at most")),
        steer_delay=_Field(float, None, _within(0.0, 100.0, "s", "whole periods, at most 100")),
        speed_time_constant=_Field(float, None, _within(0.0, 100.0, "s", "a lag of 100 s at most")),
        speed_delay=_Field(float, None, _within(0.0, 100.0, "s", "whole periods, at most 100")),
        max_acceleration=_Field(float, None, _positive),
        max_braking=_Field(float, None, _positive),
        # ks, st, std: CommonRoad's vehicle (utpp.vehicles.parameters), with [vehicle.overrides]
        parameters=_Field(str, None, _one_of(*PARAMETER_SETS)),
    ),
    "uncertainty.vehicle": _spec(
        sigma_x=_Field(float, 0.0, _SIGMA_XY),
        sigma_y=_Field(float, 0.1, _SIGMA_XY),
        sigma_yaw_deg=_Field(float, 10.0, _SIGMA_YAW),
    ),
    "uncertainty.road": _spec(
        sigma_x=_Field(float, 0.0, _SIGMA_XY),
        sigma_y=_Field(float, 0.0, _SIGMA_XY),
        sigma_yaw_deg=_Field(float, 0.0, _SIGMA_YAW),
    ),
    "noise": _spec(
        enabled=_Field(bool, True),
        lateral_limit=_Field(float, 0.5, _LENGTH),
        model=_Field(str, "paper", _one_of("paper", "measurement")),
        process_sigma_x=_Field(float, 0.01, _SIGMA_XY),
        process_sigma_y=_Field(float, 0.01, _SIGMA_XY),
        process_sigma_yaw_deg=_Field(float, 0.2, _SIGMA_YAW),
        road_correlation_time=_Field(float, 2.0, _non_negative),
        # the dead time of the pose the controller sees [s]; absent unless given: none
        localization_delay=_Field(
            float, None, _within(0.0, 100.0, "s", "whole periods, at most 100")
        ),
    ),
    "estimator": _spec(
        type=_Field(str, "none", _one_of("none", "ukf")),
        # the UKF is corrected with every measurement_every-th measurement only
        measurement_every=_Field(int, 1, _at_least(1)),
    ),
    "simulation": _spec(
        dt=_Field(float, 0.1, PERIOD),
        steps=_Field(int, 300, _at_least(1)),
        runs=_Field(int, 1, _at_least(1)),
        seed=_Field(int, 0, _SEED),
        start_x=_Field(float, None, _coordinate),
        start_y=_Field(float, None, _coordinate),
        start_yaw_deg=_Field(float, None),
        start_lateral=_Field(float, None, _coordinate),
        start_heading_deg=_Field(float, None),
    ),
    # optional: absent, the vehicle drives at [vehicle] speed (utpp.vehicles.speed_profile)
    "speed_profile": _spec(
        max_lateral_accel=_Field(float, None, _positive),
        max_accel=_Field(float, None, _positive),
        max_brake=_Field(float, None, _positive),
        max_speed=_Field(float, None, SPEED),  # absent: [vehicle] speed
        station_step=_Field(float, None, _within(1e-3, 1e3, "m", "1 mm to 1 km")),
    ),
}
_REQUIRED = {"speed_profile": ("max_lateral_accel", "max_accel", "max_brake")}
"""The keys a section must have when it is given (:data:`_SECTIONS`)."""


def _schema() -> dict[str, dict[str, _Field]]:
    """Every section's keys. ``[controller]`` holds ``type`` (the registered controller
    types), ``lookahead_point`` (read by the road) and the union of the keys the registered
    controllers declare; ``[ut]`` the union of theirs (:mod:`utpp.controllers.registry`,
    read at each call, so a controller registered later is part of the schema)."""
    controller = _spec(
        type=_Field(str, "utpp", _one_of(*registry.controller_types())),
        lookahead_point=_Field(str, "exact", _one_of(*LOOKAHEAD_POINTS)),
        **registry.section_keys("controller"),
    )
    vehicle, *rest = _SECTIONS.items()
    return dict([vehicle, ("controller", controller), ("ut", registry.section_keys("ut")), *rest])


_START_XY = ("start_x", "start_y", "start_yaw_deg")
_START_ON_ROAD = ("start_lateral", "start_heading_deg")


def _value(section: str, key: str, field: _Field, raw: Any) -> Any:
    where = f"[{section}] {key} = {raw!r}"
    if field.kind is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"{where}: must be a number")
        value: Any = float(raw)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite")
    elif field.kind is int:
        if isinstance(raw, str) and raw in field.also:
            value = raw
        elif isinstance(raw, bool) or not isinstance(raw, int):
            alternatives = "".join(f" or {word!r}" for word in field.also)
            raise ConfigError(f"{where}: must be an integer{alternatives}")
        else:
            value = raw
    elif field.kind is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{where}: must be true or false")
        value = raw
    else:
        if not isinstance(raw, str):
            raise ConfigError(f"{where}: must be a string")
        value = raw
    if field.check is not None and (problem := field.check(value)) is not None:
        raise ConfigError(f"{where}: {problem}")
    return value


def _section(name: str, raw: Mapping[str, Any], spec: Mapping[str, _Field]) -> dict[str, Any]:
    unknown = sorted(set(raw) - set(spec))
    if unknown:
        raise ConfigError(
            f"[{name}] {unknown[0]}: unknown key (allowed: {', '.join(sorted(spec))})"
        )
    out = {}
    for key, field in spec.items():
        if key in raw:
            out[key] = _value(name, key, field, raw[key])
        elif field.default is not None:
            out[key] = field.default
    return out


_UNCERTAINTY = ("uncertainty.vehicle", "uncertainty.road")


def _covariance_value(name: str, raw: Any) -> list[list[float]]:
    """A full 3x3 pose covariance ``[[...], [...], [...]]`` [m^2, m^2, rad^2], validated."""
    where = f"[{name}] covariance = {raw!r}"
    ok = isinstance(raw, list) and len(raw) == 3
    ok = ok and all(isinstance(row, list) and len(row) == 3 for row in raw)
    ok = ok and all(
        isinstance(v, int | float) and not isinstance(v, bool) for row in raw for v in row
    )
    if not ok:
        raise ConfigError(f"{where}: must be a 3x3 array of numbers [[..], [..], [..]]")
    m = np.array(raw, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"{where}: must be finite")
    if not np.allclose(m, m.T, rtol=1e-12, atol=0.0):
        raise ConfigError(f"{where}: must be symmetric")
    if float(np.linalg.eigvalsh(m).min()) < -1e-12 * max(1.0, float(np.abs(m).max())):
        raise ConfigError(f"{where}: must be positive semidefinite")
    problem = covariance_problem(m)
    if problem is not None:
        raise ConfigError(f"{where}: {problem}")
    try:
        PoseCovariance.from_matrix(m)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return m.tolist()


def _vehicle(name: str, raw: Mapping[str, Any], spec: Mapping[str, _Field]) -> dict[str, Any]:
    """``[vehicle]`` and its ``[vehicle.overrides]`` table of CommonRoad parameters. For
    ``ks``, ``st`` and ``std``: ``parameters`` defaults to ``"bmw_320i"``, ``wheelbase``
    becomes the parameters' ``a + b`` and ``max_steer_deg`` defaults to their
    ``steering_max``; ``paper`` and ``exact`` do not read them."""
    overrides = raw.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ConfigError(
            f"[vehicle] overrides = {overrides!r}: must be a table [vehicle.overrides]"
        )
    table = _section(name, {k: v for k, v in raw.items() if k != "overrides"}, spec)
    for key, value in overrides.items():
        problem = parameter_problem(key, value)
        if problem is not None:
            raise ConfigError(f"[vehicle.overrides] {key} = {value!r}: {problem}")
    if overrides:
        table["overrides"] = {k: float(v) for k, v in overrides.items()}
    if table["model"] in _DYNAMIC_MODELS:
        table.setdefault("parameters", "bmw_320i")
        try:
            params = VehicleParameters(table["parameters"], table.get("overrides", {}))
        except ValueError as exc:
            raise ConfigError(f"[vehicle.overrides]: {exc}") from None
        table["wheelbase"] = params.wheelbase
        table.setdefault("max_steer_deg", math.degrees(params.values["steering_max"]))
    return table


def _uncertainty(name: str, raw: Mapping[str, Any], spec: Mapping[str, _Field]) -> dict[str, Any]:
    """An ``[uncertainty.*]`` table: ``sigma_*`` (the default form) or ``covariance``."""
    if "covariance" not in raw:
        return _section(name, raw, spec)
    both = sorted(set(raw) & set(spec))
    if both:
        raise ConfigError(f"[{name}] {both[0]}: give either covariance or sigma_*, not both")
    unknown = sorted(set(raw) - {"covariance"})
    if unknown:
        raise ConfigError(
            f"[{name}] {unknown[0]}: unknown key (allowed: covariance, {', '.join(sorted(spec))})"
        )
    return {"covariance": _covariance_value(name, raw["covariance"])}


def _required(table: Mapping[str, Any], where: str, *keys: str) -> None:
    for key in keys:
        if key not in table:
            raise ConfigError(f"[{where}] {key}: missing (required for this type)")


def _key_table(
    where: str, raw: Mapping[str, Any], keys: Mapping[str, Any], required: tuple[str, ...]
) -> dict[str, Any]:
    """``raw`` checked against ``keys`` (defaults filled in), with the ``required`` ones
    given (:data:`utpp.roads.formats.KeyTable`)."""
    table = _section(where, raw, keys)
    _required(table, where, *required)
    return table


def _resolve_file(value: str, base_dir: Path | None, sha256: str | None = None) -> str:
    path = package_path(value) if value.startswith(PACKAGE_PREFIX) else Path(value).expanduser()
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    path = path.resolve()
    problem = file_problem(path)
    if problem is not None:
        raise ConfigError(f"[road] file = {value!r}: {problem} ({path})")
    if sha256 is not None:
        found = file_sha256(path)
        if found != sha256:
            raise ConfigError(
                f"[road] sha256 = {sha256!r}: file = {value!r} has sha256 {found!r}: the "
                "file changed since this experiment was written (restore it, or remove "
                "sha256 to run on the new file)"
            )
    return str(path)


def _road(raw: Mapping[str, Any], base_dir: Path | None = None) -> dict[str, Any]:
    kind = raw.get("type", "line")
    rest = {k: v for k, v in raw.items() if k != "type"}
    if kind == "circle":
        return {"type": kind, **_section("road", rest, _CIRCLE)}
    if kind != "line":
        fmt = map_format(kind)
        # every format read from a file takes the file's SHA-256, as result folders record
        # it (utpp.sim.inputs): a file whose bytes differ is refused; absent: not checked
        keys = {**fmt.keys, "sha256": _Field(str, None, _sha256)} if fmt.files else fmt.keys
        prepared = fmt.prepare(rest, _key_table) if fmt.prepare is not None else {}
        table = _key_table("road", rest, keys, fmt.required)
        for key in fmt.files:
            table[key] = _resolve_file(table[key], base_dir, table.get("sha256"))
        return {"type": kind, **table, **prepared}
    if set(rest) & set(_LINE_SLOPE) and set(rest) & set(_LINE_POINT):
        raise ConfigError(
            "[road] give a line either as slope/intercept or as point_x/point_y/heading_deg, "
            "not both"
        )
    spec = _LINE_POINT if set(rest) & set(_LINE_POINT) else _LINE_SLOPE
    extra = sorted(set(rest) - set(spec))
    if extra:
        allowed = ", ".join(sorted(_LINE_SLOPE) + sorted(_LINE_POINT))
        raise ConfigError(f"[road] {extra[0]}: unknown key for type 'line' (allowed: {allowed})")
    return {"type": kind, **_section("road", rest, spec)}


def _start(simulation: dict[str, Any], road_type: str) -> None:
    """Resolve the start pose keys: absolute, or relative to the road at ``s_start``."""
    absolute = [k for k in _START_XY if k in simulation]
    relative = [k for k in _START_ON_ROAD if k in simulation]
    if road_type == "maneuver":  # relative to the start of its first segment (utpp.sim.maneuver)
        road_type = "waypoints"
    if absolute and relative:
        raise ConfigError(
            f"[simulation] {relative[0]}: give the start either as start_x/start_y/start_yaw_deg "
            "or as start_lateral/start_heading_deg, not both"
        )
    by_stations = tuple(n for n in map_format_types() if map_format(n).by_stations)
    if relative and road_type not in by_stations:
        raise ConfigError(
            f"[simulation] {relative[0]}: a start relative to the road needs a road of type "
            + ", ".join(by_stations)
            + "; give start_x/start_y/start_yaw_deg"
        )
    if road_type in by_stations and not absolute:
        simulation.setdefault("start_lateral", 0.5)
        simulation.setdefault("start_heading_deg", 0.0)
    else:
        for key, default in zip(_START_XY, (0.0, 0.5, 0.0), strict=True):
            simulation.setdefault(key, default)


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment: one resolved dict per section (defaults filled in)."""

    road: Mapping[str, Any]
    vehicle: Mapping[str, Any]
    controller: Mapping[str, Any]
    ut: Mapping[str, Any]
    uncertainty_vehicle: Mapping[str, Any]
    uncertainty_road: Mapping[str, Any]
    noise: Mapping[str, Any]
    simulation: Mapping[str, Any]
    estimator: Mapping[str, Any] = dataclasses.field(default_factory=lambda: {"type": "none"})
    speed_profile: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The resolved configuration as nested TOML tables (``[speed_profile]`` only when
        given)."""
        optional = {"speed_profile": dict(self.speed_profile)} if self.speed_profile else {}
        return {
            "road": dict(self.road),
            "vehicle": dict(self.vehicle),
            "controller": dict(self.controller),
            "ut": dict(self.ut),
            "uncertainty": {
                "vehicle": dict(self.uncertainty_vehicle),
                "road": dict(self.uncertainty_road),
            },
            "noise": dict(self.noise),
            "estimator": dict(self.estimator),
            "simulation": dict(self.simulation),
            **optional,
        }


def _own_controller_keys(raw: Mapping[str, Any]) -> tuple[Mapping[str, Any], dict[str, Any]]:
    """For a ``[controller]`` table naming a user's controller (``entry``), the keys outside
    the schema, which are that controller's own: ``raw`` without them, and them. They stay
    when another type is chosen (``utpp compare --controllers python,pp`` on such a file)."""
    table = raw.get("controller")
    if not isinstance(table, Mapping) or "entry" not in table:
        return raw, {}
    spec = _schema()["controller"]
    own = {k: v for k, v in table.items() if k not in spec}
    return {**raw, "controller": {k: v for k, v in table.items() if k in spec}}, own


def _user_controller(
    controller: dict[str, Any], own: Mapping[str, Any], base_dir: str | Path | None
) -> None:
    """A user's controller's table: its own keys kept, its ``entry`` file made absolute."""
    controller.update(own)
    if "entry" in controller:
        controller["entry"] = resolve_entry(
            controller["entry"], None if base_dir is None else Path(base_dir)
        )


def parse_config(raw: Mapping[str, Any], base_dir: str | Path | None = None) -> ExperimentConfig:
    """Validate a nested mapping (as read from TOML) against the schema.

    ``base_dir`` is the folder that relative ``[road] file`` paths start from (the config
    file's folder; default the working directory). The resolved config holds absolute paths.
    """
    top = {"road", "vehicle", "controller", "ut", "uncertainty", "noise", "estimator"}
    top.update(("simulation", "speed_profile"))
    unknown = sorted(set(raw) - top)
    if unknown:
        raise ConfigError(f"[{unknown[0]}]: unknown section (allowed: {', '.join(sorted(top))})")
    for name, table in raw.items():
        if not isinstance(table, Mapping):
            raise ConfigError(f"{name} = {table!r}: must be a table [{name}]")
    unc = raw.get("uncertainty", {})
    bad = sorted(set(unc) - {"vehicle", "road"})
    if bad:
        raise ConfigError(f"[uncertainty.{bad[0]}]: unknown section (allowed: road, vehicle)")
    for name in ("vehicle", "road"):
        if not isinstance(unc.get(name, {}), Mapping):
            raise ConfigError(f"[uncertainty] {name}: must be a table [uncertainty.{name}]")
    raw, own = _own_controller_keys(raw)
    parsed = {
        name.replace(".", "_"): (
            _uncertainty if name in _UNCERTAINTY else _vehicle if name == "vehicle" else _section
        )(name, _lookup(raw, name), spec)
        for name, spec in _schema().items()
    }
    for name, keys in _REQUIRED.items():
        if name in raw:
            for key in keys:
                if key not in parsed[name]:
                    raise ConfigError(f"[{name}] {key}: missing (required in [{name}])")
    _user_controller(parsed["controller"], own, base_dir)
    _check_ut_scale(parsed["ut"])
    road = _road(raw.get("road", {}), None if base_dir is None else Path(base_dir))
    _start(parsed["simulation"], road["type"])
    return ExperimentConfig(road=road, **parsed)


def _check_ut_scale(ut: Mapping[str, Any]) -> None:
    """``alpha^2 (3 + kappa)`` in :data:`_UT_SCALE` (module docstring, "Ranges")."""
    scale = ut["alpha"] ** 2 * (3.0 + ut["kappa"])
    low, high = _UT_SCALE
    if not low <= scale <= high:
        raise ConfigError(
            f"[ut] kappa = {ut['kappa']!r}: with alpha = {ut['alpha']!r}, alpha^2 (3 + kappa) "
            f"= {scale:.3g} must be in [{low:g}, {high:g}] (the UT weights "
            "1/(2 alpha^2 (3 + kappa)) must stay finite and the spread alpha sqrt(3 + kappa) "
            "sigma representable)"
        )


def _lookup(raw: Mapping[str, Any], dotted: str) -> Mapping[str, Any]:
    table: Any = raw
    for part in dotted.split("."):
        table = table.get(part, {})
    return table


def load_config(path: str | Path) -> ExperimentConfig:
    """Read and validate an experiment file.

    Raises
    ------
    ConfigError
        One line naming the file: it cannot be read, is not UTF-8 (the byte, its offset,
        line and column), is not TOML (tomllib's line and column) or breaks the schema.
    """
    p = Path(path)
    problem = file_problem(p)  # a folder, a named pipe or /dev/zero is not read
    if problem is not None:
        raise ConfigError(f"{p}: cannot read ({problem})")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        at = exc.start
        line = data.count(b"\n", 0, at) + 1
        column = at - (data.rfind(b"\n", 0, at) + 1) + 1
        raise ConfigError(
            f"{p}: not UTF-8 text: byte 0x{data[at]:02x} at offset {at} "
            f"(line {line}, column {column})"
        ) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = " ".join(str(exc).split())
        raise ConfigError(f"{p}: not valid TOML ({message})") from None
    if not raw:  # a file left empty by mistake: running the defaults would hide it
        raise ConfigError(
            f"{p}: no section: an empty experiment file (write at least one table, e.g. "
            "[simulation]; `utpp examples` lists complete ones)"
        )
    return parse_config(raw, base_dir=p.resolve().parent)


def unread_keys(config: ExperimentConfig) -> list[str]:
    """The ``[controller]`` and ``[ut]`` keys set to other than their default that the
    config's controller type does not read (``[ut] method`` for ``type = "pp"``), one line
    each: ``"[ut] method = 'second_order': not read by [controller] type = 'pp' (only by
    utpp)"``. An experiment file may hold them (a base of ``compare``, or a result's resolved
    config), so they are not refused; ``utpp simulate`` warns about them."""
    kind = config.controller["type"]
    reads = registry.controller_class(kind).keys
    lines = []
    for section, table in (("controller", config.controller), ("ut", config.ut)):
        schema = _schema()[section]
        for key, value in table.items():
            if key in ("type", "lookahead_point") or key in reads.get(section, {}):
                continue
            if key not in schema:  # a user's controller's own key
                continue
            if value == schema[key].default:
                continue
            readers = [
                name
                for name, cls in registry.registered().items()
                if key in cls.keys.get(section, {})
            ]
            lines.append(
                f"[{section}] {key} = {value!r}: not read by [controller] type = {kind!r} "
                f"(only by {', '.join(readers)})"
            )
    return lines


def apply_overrides(config: ExperimentConfig, overrides: Mapping[str, Any]) -> ExperimentConfig:
    """A new config with dotted keys replaced, e.g. ``{"ut.alpha": 1.0}``, re-validated.

    A table below a section that the config does not have yet is created
    (``{"vehicle.overrides.mu": 0.5}`` on a config without ``[vehicle.overrides]``); the
    re-validation judges its keys. ``config`` itself is left unchanged."""
    if not isinstance(overrides, Mapping):
        raise ConfigError(
            f"overrides = {overrides!r}: must be a mapping of dotted keys to values, e.g. "
            "{'ut.alpha': 1.0}"
        )
    for dotted in overrides:
        if not isinstance(dotted, str):
            raise ConfigError(
                f"overrides: key {dotted!r}: must be a dotted key string, e.g. 'ut.alpha'"
            )
    raw = copy.deepcopy(config.to_dict())  # nested tables are not shared with ``config``
    for dotted, value in overrides.items():
        *path, key = dotted.split(".")
        table = raw
        for depth, part in enumerate(path):
            if depth == 0 and part in _REQUIRED:  # an optional section: the override gives it
                table.setdefault(part, {})
            elif depth > 0 and part not in table:  # a sub-table, e.g. [vehicle.overrides]
                table[part] = {}
            if not isinstance(table.get(part), Mapping):
                raise ConfigError(f"{dotted}: unknown section [{'.'.join(path[: depth + 1])}]")
            table[part] = dict(table[part])
            table = table[part]
        table[key] = value
    return parse_config(raw)


def dump_config(config: ExperimentConfig) -> str:
    """The resolved configuration as TOML text (a bundled road file as :func:`portable_file`
    names it)."""
    table = config.to_dict()
    if "file" in table["road"]:
        table["road"]["file"] = portable_file(table["road"]["file"])
    return tomli_w.dumps(table)


# --- the schema as JSON Schema --------------------------------------------------------------

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _road_schema() -> dict[str, Any]:
    """``[road]``: one alternative per road type (``type`` absent: a line); the map formats as
    their registry declares them (:mod:`utpp.roads.formats`)."""

    def kind(name: str, *, optional: bool = False) -> dict[str, Any]:
        return {"type": {"const": name, **({"default": name} if optional else {})}}

    alternatives = [
        _object(_LINE_SLOPE, (), kind("line", optional=True)),
        _object(_LINE_POINT, (), kind("line", optional=True)),
        _object(_CIRCLE, ("type",), kind("circle")),
    ]
    for name in map_format_types():
        fmt = map_format(name)
        keys = {**fmt.keys, "sha256": _Field(str, None, _sha256)} if fmt.files else fmt.keys
        alternatives.append(_object(keys, ("type", *fmt.required), {**kind(name), **fmt.schema}))
    return {"anyOf": alternatives}


def json_schema() -> dict[str, Any]:
    """The experiment-file schema as JSON Schema (draft 2020-12).

    Every section of :func:`parse_config` with its keys: JSON type, default, and the range
    or choices of the key's check where the check declares them (``check.schema`` of
    :mod:`utpp.roads.keys`); ``[controller]`` and ``[ut]`` as the registered
    controllers declare them now. The parser checks more than the schema says: cross-key
    rules (``[ut]`` ``alpha^2 (3 + kappa)``, the start pose, one of ``lanelet_id`` and
    ``route``, both forms of an ``[uncertainty.*]`` table at once), a covariance's symmetry
    and definiteness, and files on disk. A file the parser accepts validates; not every
    file that validates parses.

    Returns
    -------
    dict
        A JSON-serializable schema (``json.dumps`` it to write a ``.json`` file).
    """
    schema = _schema()
    row = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
    covariance = {"type": "array", "items": row, "minItems": 3, "maxItems": 3}

    def uncertainty(name: str) -> dict[str, Any]:
        sigma = _object(schema[name])
        full = _object({}, ("covariance",), {"covariance": covariance})
        return {"anyOf": [sigma, full]}

    sections: dict[str, Any] = {"road": _road_schema()}
    for name, spec in schema.items():
        if name.startswith("uncertainty."):
            continue
        sections[name] = _object(spec, _REQUIRED.get(name, ()))
    # a table naming a user's controller (entry) may hold that controller's own keys
    controller = sections["controller"]
    del controller["additionalProperties"]
    controller["if"] = {"required": ["entry"]}
    controller["else"] = {"propertyNames": {"enum": sorted(schema["controller"])}}
    overrides = {"type": "object", "additionalProperties": {"type": "number"}}
    sections["vehicle"]["properties"]["overrides"] = overrides
    sections["uncertainty"] = {
        "type": "object",
        "properties": {
            "vehicle": uncertainty("uncertainty.vehicle"),
            "road": uncertainty("uncertainty.road"),
        },
        "additionalProperties": False,
    }
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": "utpp experiment file",
        "type": "object",
        "properties": sections,
        "additionalProperties": False,
    }
