"""The registry of map formats: what ``[road] type = ...`` of an experiment file names.

A map format is one :class:`MapFormat`: its ``type`` name, the ``[road]`` keys it takes
(:class:`Key`: value type, default and check), which of them are required and which name
files, and a builder from the resolved ``[road]`` table to the road's centre line (a
:class:`~utpp.roads.curve.Curve`, which :func:`utpp.sim.experiment.build_road` makes a
:class:`~utpp.roads.curve.CurveRoad`). :func:`register_map_format` adds one;
:mod:`utpp.sim.config` validates a ``[road]`` table against the keys of its format
(:func:`map_format`) and builds the road with its builder. The built-in formats (opendrive,
waypoints, path, commonroad, lanelet2, maneuver) are declared at the end of this module, their
builders in :mod:`utpp.roads.files`; ``line`` and ``circle`` are closed-form roads of
:mod:`utpp.sim.config`, not map formats.

Checks return ``None`` for a good value, else the reason, e.g. ``"must be > 0"``; the
experiment-file reader turns it into ``[road] KEY = VALUE: REASON``.
"""

from __future__ import annotations

import re
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from utpp import load_entry
from utpp.errors import ConfigError
from utpp.roads.keys import (
    LENGTH,
    MAX_COORDINATE,
    Key,
    coordinate,
    curvature,
    non_negative,
    object_schema,
    one_of,
    positive,
    within,
)

if TYPE_CHECKING:
    from utpp.roads.curve import Curve, CurveRoad

__all__ = [
    "LENGTH",
    "MAX_COORDINATE",
    "ROAD",
    "Key",
    "MapFormat",
    "coordinate",
    "map_format",
    "map_format_types",
    "non_negative",
    "one_of",
    "positive",
    "register_map_format",
    "unregister_map_format",
    "within",
]

KeyTable = Callable[[str, Mapping[str, Any], Mapping[str, "Key"], tuple[str, ...]], dict[str, Any]]
"""The experiment-file reader's check of a table against keys: ``(where, raw, keys, required)``
to the checked table with defaults filled in (:class:`~utpp.errors.ConfigError` otherwise)."""

_TYPE_NAME = re.compile(r"[a-z][a-z0-9_.-]*")
_KINDS = (float, int, bool, str)


@dataclass(frozen=True)
class MapFormat:
    """A map format of ``[road] type = ...``.

    Parameters
    ----------
    type : str
        The name in experiment files: lower case letters, digits, ``_``, ``.``, ``-``,
        starting with a letter; not ``line`` or ``circle``.
    keys : mapping of str to Key
        The ``[road]`` keys besides ``type`` that it takes, in the order the resolved table
        lists them.
    build : callable or str
        ``build(table) -> Curve``: the centre line of a resolved ``[road]`` table (the keys
        checked, defaults filled in, file keys absolute paths), or its entry point
        ``"module:function"``, imported on the first :meth:`builder` call (so reading and
        checking an experiment file imports no map reader). Raise ``ValueError`` (for
        instance :class:`~utpp.errors.MapError`) for a bad file: the reader prefixes
        ``[road] file = ...``.
    required : tuple of str
        Keys that must be given.
    files : tuple of str
        Keys naming files, resolved relative to the experiment file and checked to exist.
    prepare : callable, optional
        ``prepare(rest, key_table) -> dict``: pops from ``rest`` (the raw ``[road]`` table
        without ``type``) and checks the keys that are no scalars (arrays, tables), before
        the scalar ``keys`` are checked; its result ends the resolved table.
        ``key_table`` (:data:`KeyTable`) checks a nested table against keys.
    by_stations : bool
        The road is given by stations: ``[road] s_start`` and a start relative to the road
        (``[simulation] start_lateral``) apply.
    schema : mapping of str to dict
        The JSON Schema of the keys that ``prepare`` checks (arrays, tables), for the
        exported schema (:func:`utpp.sim.config.json_schema`); the scalar ``keys`` need none.
    """

    type: str
    keys: Mapping[str, Key]
    build: Callable[[Mapping[str, Any]], Curve] | str
    required: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    prepare: Callable[[dict[str, Any], KeyTable], dict[str, Any]] | None = None
    by_stations: bool = True
    schema: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.type, str) or not _TYPE_NAME.fullmatch(self.type):
            raise ValueError(
                f"MapFormat.type = {self.type!r}: must be lower case letters, digits, _ . -, "
                "starting with a letter"
            )
        if self.type in ("line", "circle"):
            raise ValueError(f"MapFormat.type = {self.type!r}: a closed-form road type")
        if "type" in self.keys:
            raise ValueError(f"{self.type}: MapFormat.keys must not hold 'type'")
        for name, key in self.keys.items():
            if not isinstance(key, Key):
                raise ValueError(f"{self.type}: MapFormat.keys[{name!r}] = {key!r}: not a Key")
        for what, names in (("required", self.required), ("files", self.files)):
            unknown = [n for n in names if n not in self.keys]
            if unknown:
                raise ValueError(
                    f"{self.type}: MapFormat.{what} = {names!r}: {unknown[0]!r} is not in keys"
                )
        for name in self.files:
            if self.keys[name].kind is not str:
                raise ValueError(f"{self.type}: file key {name!r} must be of kind str")
        if isinstance(self.build, str):
            module, _, name = self.build.partition(":")
            if not (module and name):
                raise ValueError(
                    f"{self.type}: MapFormat.build = {self.build!r}: an entry point must be "
                    "'module:function'"
                )
        elif not callable(self.build):
            raise ValueError(f"{self.type}: MapFormat.build = {self.build!r}: not callable")
        object.__setattr__(self, "keys", types.MappingProxyType(dict(self.keys)))

    def builder(self) -> Callable[[Mapping[str, Any]], Curve]:
        """The builder: ``build`` itself, or the function its entry point names."""
        if not isinstance(self.build, str):
            return self.build
        built: Callable[[Mapping[str, Any]], Curve] = load_entry(self.build)
        return built

    def road(self, table: Mapping[str, Any], lookahead_point: str = "exact") -> CurveRoad:
        """The road of a resolved ``[road]`` table: the :meth:`builder`'s curve as a
        :class:`~utpp.roads.curve.CurveRoad` with the look-ahead method ``lookahead_point``.
        Like the builder, that class is imported on the first call (:data:`ROAD`), so that
        neither a file that is only checked nor a closed-form road (line, circle) imports it
        or the map readers it needs."""
        road: CurveRoad = load_entry(ROAD)(self.builder()(table), lookahead_point)
        return road


ROAD = "utpp.roads.curve:CurveRoad"
"""The entry point of the class of every map format's road (:meth:`MapFormat.road`)."""


_FORMATS: dict[str, MapFormat] = {}


def register_map_format(fmt: MapFormat, *, replace: bool = False) -> MapFormat:
    """Add ``fmt`` to the registry (and return it); experiment files can then name it.

    Raises
    ------
    ValueError
        If a format of that ``type`` is registered already (unless ``replace``).
    """
    if not isinstance(fmt, MapFormat):
        raise ValueError(f"register_map_format: {fmt!r} is not a MapFormat")
    if fmt.type in _FORMATS and not replace:
        raise ValueError(f"map format {fmt.type!r} is registered already (pass replace=True)")
    _FORMATS[fmt.type] = fmt
    return fmt


def unregister_map_format(type_name: str) -> MapFormat:
    """Remove the format ``type_name`` from the registry (and return it).

    Raises
    ------
    ConfigError
        As :func:`map_format` if there is none.
    """
    fmt = map_format(type_name)
    del _FORMATS[type_name]
    return fmt


def map_format_types() -> tuple[str, ...]:
    """The registered ``type`` names, in the order of registration."""
    return tuple(_FORMATS)


def map_format(type_name: str) -> MapFormat:
    """The registered format ``type_name``.

    Raises
    ------
    ConfigError
        ``[road] type = ...: must be one of ...`` (``line``, ``circle`` and the registered
        formats) if there is none.
    """
    fmt = _FORMATS.get(type_name) if isinstance(type_name, str) else None
    if fmt is None:
        types = ("line", "circle", *_FORMATS)
        raise ConfigError(
            f"[road] type = {type_name!r}: must be one of " + ", ".join(map(repr, types))
        )
    return fmt


# -- the built-in map formats ----------------------------------------------------------------

_S_START = {"s_start": Key(float, 0.0, non_negative)}
_ROUTE_KEYS = ("route", "lanelet_id", "route_to")


def _id(key: str, value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, str | int) or value == "":
        raise ConfigError(f"[road] {key} = {value!r}: must be an id (a string or an integer)")
    return str(value)


def _map_ids(kind: str, rest: dict[str, Any]) -> dict[str, Any]:
    """Pop and check ``route`` (a non-empty list of ids), ``lanelet_id`` and ``route_to``
    from a ``[road]`` table of a map type; exactly one of ``lanelet_id`` / ``route`` for the
    lanelet maps, at most one of ``route`` / ``route_to`` for OpenDRIVE."""
    given = {k: rest.pop(k) for k in _ROUTE_KEYS if k in rest}
    allowed = ("route", "route_to") if kind == "opendrive" else ("route", "lanelet_id")
    for key in given:
        if key not in allowed:
            raise ConfigError(
                f"[road] {key}: unknown key for type {kind!r} (a route is given by "
                + " or ".join(allowed)
                + ")"
            )
    out: dict[str, Any] = {}
    if "route" in given:
        route = given["route"]
        if not isinstance(route, list) or not route:
            raise ConfigError(
                f'[road] route = {route!r}: must be a non-empty array of ids, e.g. ["1", "5"]'
            )
        out["route"] = [_id(f"route[{i}]", r) for i, r in enumerate(route)]
    for key in ("lanelet_id", "route_to"):
        if key in given:
            out[key] = _id(key, given[key])
    if len(out) > 1:
        raise ConfigError(f"[road] {' and '.join(out)}: give only one of them")
    if kind != "opendrive" and not out:
        raise ConfigError(f"[road] lanelet_id: missing (type {kind!r} needs lanelet_id or route)")
    return out


def _route_ids(kind: str) -> Callable[[dict[str, Any], KeyTable], dict[str, Any]]:
    return lambda rest, key_table: _map_ids(kind, rest)


_SEGMENT_KINDS: dict[str, dict[str, Key]] = {
    "line": {"length": Key(float, None, LENGTH)},
    "arc": {"length": Key(float, None, LENGTH), "curvature": Key(float, None, curvature)},
    "spiral": {
        "length": Key(float, None, LENGTH),
        "curv_start": Key(float, None, curvature),
        "curv_end": Key(float, None, curvature),
    },
}


_ID_SCHEMA = {"type": ["string", "integer"]}  # a map id (_id): a string or an integer
_ROUTE_SCHEMA = {"type": "array", "items": _ID_SCHEMA, "minItems": 1}
_SEGMENTS_SCHEMA = {
    "type": "array",
    "minItems": 1,
    "items": {
        "anyOf": [
            object_schema(spec, ("type", *spec), {"type": {"const": name}})
            for name, spec in _SEGMENT_KINDS.items()
        ]
    },
}


def _segments(rest: dict[str, Any], key_table: KeyTable) -> dict[str, Any]:
    """Pop and check ``[[road.segments]]``: a non-empty array of line, arc and spiral tables."""
    raw = rest.pop("segments", None)
    if not isinstance(raw, list) or not raw:
        raise ConfigError("[road] segments: must be a non-empty array of tables [[road.segments]]")
    out = []
    for i, item in enumerate(raw):
        where = f"road.segments[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"[{where}] = {item!r}: must be a table")
        kind = item.get("type")
        if kind not in _SEGMENT_KINDS:
            raise ConfigError(
                f"[{where}] type = {kind!r}: must be one of " + ", ".join(map(repr, _SEGMENT_KINDS))
            )
        spec = _SEGMENT_KINDS[kind]
        body = key_table(where, {k: v for k, v in item.items() if k != "type"}, spec, tuple(spec))
        out.append({"type": kind, **body})
    return {"segments": out}


def _maneuver(table: Mapping[str, Any]) -> Curve:
    raise ConfigError(
        "[road] type = 'maneuver': a path with cusps is driven segment by segment; run it "
        "with `utpp simulate` (utpp.sim.maneuver.run_maneuver), which takes this type"
    )


_LANELET_COMMON = {
    "file": Key(str),
    "smoothing": Key(float, None, positive),
    **_S_START,
}

register_map_format(
    MapFormat(
        "opendrive",
        {
            "file": Key(str),
            "road_id": Key(str),
            # the lane's id at s_start, followed by its lane links; 0 is the centre lane (the
            # reference line shifted by the laneOffset), "reference" the reference line itself
            "lane_id": Key(int, -1, also=("reference",)),
            # strict = true refuses a file whose geometry jumps (planView gap > 1 mm or kink >
            # 0.5 deg, laneOffset or linked lane border jump > 1 mm) or whose road length
            # differs from the end of its planView by 1 um to max(1 mm, 1e-6 length) (see
            # utpp.roads.opendrive); absent: false, and each such finding is reported once as
            # a ``warning:`` line on stderr.
            "strict": Key(bool),
            **_S_START,
        },
        "utpp.roads.files:opendrive_curve",
        required=("file",),
        files=("file",),
        prepare=_route_ids("opendrive"),
        schema={"route": _ROUTE_SCHEMA, "route_to": _ID_SCHEMA},
    )
)
register_map_format(
    MapFormat(
        "waypoints",
        {"file": Key(str), "closed": Key(bool, False), **_S_START},
        "utpp.roads.files:curve_from_table",
        required=("file",),
        files=("file",),
    )
)
register_map_format(
    MapFormat(
        "path",
        {
            "point_x": Key(float, 0.0, coordinate),
            "point_y": Key(float, 0.0, coordinate),
            "heading_deg": Key(float, 0.0),
            "closed": Key(bool),
            **_S_START,
        },
        "utpp.roads.files:curve_from_table",
        prepare=_segments,
        schema={"segments": _SEGMENTS_SCHEMA},
    )
)
# lanelet maps (utpp.roads.commonroad, utpp.roads.lanelet2): ``lanelet_id`` or ``route`` (a
# list of ids, consecutive successors; both read by _map_ids); ``smoothing`` [m], a cubic
# spline through the centre-line vertices within that distance of the polyline
register_map_format(
    MapFormat(
        "commonroad",
        dict(_LANELET_COMMON),
        "utpp.roads.files:route_curve_from_table",
        required=("file",),
        files=("file",),
        prepare=_route_ids("commonroad"),
        schema={"lanelet_id": _ID_SCHEMA, "route": _ROUTE_SCHEMA},
    )
)
register_map_format(
    MapFormat(
        "lanelet2",
        {
            "origin_lat": Key(float, None, within(-84.0, 84.0, "deg", "the latitudes UTM covers")),
            "origin_lon": Key(float, None, within(-180.0, 180.0, "deg", "a longitude")),
            **_LANELET_COMMON,
        },
        "utpp.roads.files:route_curve_from_table",
        required=("file", "origin_lat", "origin_lon"),
        files=("file",),
        prepare=_route_ids("lanelet2"),
        schema={"lanelet_id": _ID_SCHEMA, "route": _ROUTE_SCHEMA},
    )
)
# a waypoint file with cusps, driven forward and reversing segment by segment (utpp.sim.maneuver):
# optional column direction (1 | -1, the direction from a waypoint to the next); without it,
# a cusp is a waypoint where the path turns back by more than cusp_deg, the first segment
# forward; its start is relative to the start of its first segment (utpp.sim.maneuver)
register_map_format(
    MapFormat(
        "maneuver",
        {
            "file": Key(str),
            "cusp_deg": Key(
                float,
                120.0,
                within(90.0, 179.0, "deg", "a turn back: between a right angle and 179"),
            ),
        },
        _maneuver,
        required=("file",),
        files=("file",),
        by_stations=False,
    )
)
