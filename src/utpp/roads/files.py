"""Roads described in experiment files: OpenDRIVE lanes and routes, CommonRoad and Lanelet2
lanelet routes, waypoint CSV files, segment lists; each read into a
:class:`~utpp.roads.curve.Curve` from a resolved ``[road]`` table (the map formats of
:mod:`utpp.roads.formats` build their roads with these functions)."""

from __future__ import annotations

import csv
import hashlib
import math
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from utpp.errors import RouteError
from utpp.roads.commonroad import commonroad_polyline
from utpp.roads.curve import Curve, LaneCurve, Path, Polyline, PolylineError
from utpp.roads.keys import coordinate
from utpp.roads.lanelet2 import lanelet2_polyline
from utpp.roads.opendrive import (
    Road,
    RouteNetwork,
    read_opendrive,
    report_discontinuities,
    scan_opendrive,
)
from utpp.roads.routes import opendrive_route_curve
from utpp.roads.segments import ArcSegment, LineSegment, Segment, SpiralSegment
from utpp.roads.smoothing import smooth_polyline
from utpp.roads.table import MAX_PIECES

__all__ = [
    "chain_segments",
    "curve_from_table",
    "opendrive_curve",
    "read_directed_waypoints",
    "read_waypoints",
    "route_curve_from_table",
    "waypoint_polyline",
]


def read_waypoints(path: str | FsPath) -> NDArray[np.float64]:
    """Waypoints ``(N, 2)`` [m] from a CSV file with a header holding columns ``x`` and ``y``.

    Raises
    ------
    ValueError
        Naming the file and the line for a missing column or a value that is not a finite
        number within ``[-1e7, 1e7]`` m (:data:`utpp.roads.keys.MAX_COORDINATE`).
    """
    return _waypoint_rows(FsPath(path))[0]


def read_directed_waypoints(
    path: str | FsPath,
) -> tuple[NDArray[np.float64], NDArray[np.int64] | None, list[int]]:
    """Waypoints ``(N, 2)`` [m], their directions of travel and the file line of each.

    As :func:`read_waypoints`, with an optional column ``direction``: ``1`` (forward) or
    ``-1`` (reversing), the direction in which the vehicle drives from that waypoint to the
    next one (:mod:`utpp.sim.maneuver`). Returns ``None`` for the directions of a file without
    that column.

    Raises
    ------
    ValueError
        As :func:`read_waypoints`, and naming the file and the line of a direction that is not
        1 or -1.
    """
    return _waypoint_rows(FsPath(path))


def _direction(p: FsPath, line: int, raw: str | None) -> int:
    """A ``direction`` cell: 1 or -1 (``+1``, ``1.0`` and ``-1.0`` accepted)."""
    try:
        value = float(raw) if raw is not None else math.nan
    except ValueError:
        value = math.nan
    if value not in (1.0, -1.0):
        raise ValueError(
            f"{p.name}: line {line}: direction = {raw!r}: must be 1 (forward) or -1 (reversing)"
        )
    return int(value)


def _waypoint_rows(
    p: FsPath,
) -> tuple[NDArray[np.float64], NDArray[np.int64] | None, list[int]]:
    """The waypoints of :func:`read_waypoints`, the directions of an optional ``direction``
    column (None without one) and the file line of each waypoint."""
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        names = [n.strip() for n in (reader.fieldnames or [])]
        if "x" not in names or "y" not in names:
            raise ValueError(f"{p.name}: needs a header with columns x and y, got {names}")
        reader.fieldnames = names
        directed = "direction" in names
        rows: list[tuple[float, float]] = []
        lines, directions = [], []
        for row in reader:
            line = reader.line_num  # the file line the row ends on (blank lines are skipped)
            if len(rows) > MAX_PIECES:  # read no further: no road table would hold them
                raise ValueError(
                    f"{p.name}: line {line}: more than {MAX_PIECES + 1:,} waypoints (a road "
                    f"table holds at most {MAX_PIECES:,} pieces, one between each two)"
                )
            try:
                x, y = float(row["x"]), float(row["y"])
            except (TypeError, ValueError):
                raise ValueError(
                    f"{p.name}: line {line}: x, y must be numbers, got {row['x']!r}, {row['y']!r}"
                ) from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"{p.name}: line {line}: x, y must be finite")
            problem = coordinate(x) or coordinate(y)
            if problem is not None:
                raise ValueError(f"{p.name}: line {line}: x = {x!r}, y = {y!r} {problem}")
            if directed:
                directions.append(_direction(p, line, row["direction"]))
            rows.append((x, y))
            lines.append(line)
    points = np.array(rows, dtype=np.float64).reshape(-1, 2)
    return points, np.array(directions, dtype=np.int64) if directed else None, lines


def waypoint_polyline(path: str | FsPath, closed: bool = False) -> Polyline:
    """The :class:`~utpp.roads.curve.Polyline` of a waypoint file (:func:`read_waypoints`).

    Raises
    ------
    ValueError
        One line naming the file and the line of the waypoint at fault: besides the errors
        of :func:`read_waypoints`, a file with a header and fewer than 2 distinct waypoints
        (3 for a closed loop), or a cusp (the path turns by more than
        :attr:`~utpp.roads.curve.Polyline.CUSP_TURN_DEG` = 179 deg at a waypoint: it doubles
        back on itself). A ``direction`` column with a reversing row (-1) is refused too: such
        a path is a manoeuvre (``[road] type = "maneuver"``, :mod:`utpp.sim.maneuver`).
    """
    p = FsPath(path)
    points, directions, lines = _waypoint_rows(p)
    if directions is not None and np.any(directions < 0):
        line = lines[int(np.argmax(directions < 0))]
        raise ValueError(
            f"{p.name}: line {line}: direction = -1 (reversing): a path with reversing "
            'stretches is a manoeuvre; use [road] type = "maneuver"'
        )
    try:
        return Polyline(points, closed=closed)
    except PolylineError as exc:
        if exc.index is not None:
            raise ValueError(f"{p.name}: line {lines[exc.index]}: {exc.reason}") from None
        if not lines:
            raise ValueError(f"{p.name}: line 1: a header and no waypoint ({exc.reason})") from None
        raise ValueError(f"{p.name}: {exc.reason}") from None


def chain_segments(
    start: tuple[float, float, float], pieces: list[Mapping[str, Any]]
) -> list[Segment]:
    """Segments chained end to start from ``start = (x [m], y [m], heading [rad])``.

    Each piece is ``{"type": "line" | "arc" | "spiral", "length": m}`` with ``curvature``
    (arc) or ``curv_start`` and ``curv_end`` (spiral) [1/m].
    """
    x, y, h = start
    out: list[Segment] = []
    for piece in pieces:
        kind, length = piece["type"], piece["length"]
        if kind == "line":
            seg: Segment = LineSegment(x, y, h, length)
        elif kind == "arc":
            seg = ArcSegment(x, y, h, length, piece["curvature"])
        elif kind == "spiral":
            seg = SpiralSegment(x, y, h, length, piece["curv_start"], piece["curv_end"])
        else:
            raise ValueError(f"segment type must be line, arc or spiral, got {kind!r}")
        out.append(seg)
        (x, y), h = seg.end_point, seg.end_heading
    return out


_ROAD_CACHE: dict[tuple[object, ...], Road] = {}
_ROAD_CACHE_SIZE = 4


def _file_key(path: FsPath) -> tuple[object, ...]:
    """The resolved path, size and content digest of a file (a rewritten file differs)."""
    digest = hashlib.blake2b(digest_size=16)
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            digest.update(chunk)
    return (str(path.resolve()), path.stat().st_size, digest.hexdigest())


def _opendrive_road(file: str | FsPath, road_id: str | None, strict: bool) -> Road:
    """The road ``road_id`` (the only road if None) of an OpenDRIVE file, built alone.

    One streaming pass reads the road ids and builds only that road
    (:func:`~utpp.roads.opendrive.scan_opendrive`); its discontinuities are reported once
    per process. The road is kept for the next calls with the same file content (a run
    builds the road of its experiment more than once).
    """
    path = FsPath(file)
    key = (*_file_key(path), road_id, strict)
    cached = _ROAD_CACHE.get(key)
    if cached is not None:
        return cached
    network = scan_opendrive(
        path,
        build=() if road_id is None else (road_id,),
        first=road_id is None,
        strict=strict,
        warn=False,
    )
    report_discontinuities(network, once=True)
    if road_id is None:
        if len(network.road_ids) != 1:
            raise ValueError(
                f"holds {len(network.road_ids)} roads: give road_id, one of "
                + ", ".join(network.road_ids)
            )
        road = network.road(network.road_ids[0])
    elif road_id not in network:
        raise ValueError(f"has no road {road_id!r}; roads: {', '.join(network.road_ids)}")
    else:
        road = network.road(road_id)
    while len(_ROAD_CACHE) >= _ROAD_CACHE_SIZE:
        del _ROAD_CACHE[next(iter(_ROAD_CACHE))]
    _ROAD_CACHE[key] = road
    return road


_NETWORKS: dict[tuple[object, ...], object] = {}


def _route_network(file: str, strict: bool) -> tuple[object, object]:
    """The network of an OpenDRIVE file and its :class:`RouteNetwork`, kept per content."""
    key = (*_file_key(FsPath(file)), strict)
    if key not in _NETWORKS:
        network = read_opendrive(file, strict=strict, warn=False)
        report_discontinuities(network, once=True)
        while len(_NETWORKS) >= 2:
            del _NETWORKS[next(iter(_NETWORKS))]
        _NETWORKS[key] = (network, RouteNetwork(network))
    return _NETWORKS[key]  # type: ignore[return-value]  # values are (network, routes) pairs


def route_curve_from_table(table: Mapping[str, Any]) -> Curve:
    """The curve of a resolved ``[road]`` table of type commonroad, lanelet2, or opendrive
    with ``route`` or ``route_to``; with ``smoothing`` (a maximum deviation [m]) the
    polyline of a lanelet route becomes :func:`utpp.roads.smoothing.smooth_polyline`."""
    kind = table["type"]
    if kind == "opendrive":
        network, routes = _route_network(table["file"], bool(table.get("strict")))
        lane = table["lane_id"]
        if "route_to" in table:
            start = table.get("road_id")
            if start is None:
                raise RouteError("route_to needs road_id, the road the route starts on")
            legs = routes.shortest_route(start, lane, table["route_to"])  # type: ignore[attr-defined]  # routes: object
        else:
            legs = routes.route(table["route"], lane)  # type: ignore[attr-defined]  # routes: object
        return opendrive_route_curve(network, legs)
    lanelet_id, route = table.get("lanelet_id"), table.get("route")
    if kind == "commonroad":
        line = commonroad_polyline(table["file"], lanelet_id, route)
    elif kind == "lanelet2":
        line = lanelet2_polyline(
            table["file"], table["origin_lat"], table["origin_lon"], lanelet_id, route
        )
    else:
        raise ValueError(f"road type {kind!r} is not a map route")
    if table.get("smoothing") is not None:
        return smooth_polyline(line.points, float(table["smoothing"]))
    return line


def curve_from_table(table: Mapping[str, Any]) -> Curve:
    """The curve of a resolved ``[road]`` table of type opendrive, waypoints or path.

    opendrive: the lane ``lane_id`` of the lane section at the road station ``s_start``,
    followed by its lane links (:class:`~utpp.roads.curve.LaneCurve`, whose curve station is
    ``s - start``); lane 0 is the centre lane (the reference line shifted by the laneOffset)
    and ``"reference"`` the reference line itself. The file is read streaming and only that
    road is built (:func:`~utpp.roads.opendrive.scan_opendrive`; kept for the next calls
    on the same file content). Discontinuities of the road are written to stderr once per
    process as ``warning:`` lines; with ``strict = true`` the file is refused instead
    (:class:`~utpp.roads.opendrive.OpenDriveError`, a ValueError).
    waypoints: :func:`waypoint_polyline` (degenerate files refused naming the line).
    """
    kind = table["type"]
    if kind == "opendrive":
        road = _opendrive_road(table["file"], table.get("road_id"), bool(table.get("strict")))
        # the lane is named at s_start (clipped: an s_start beyond the end is reported later)
        station = min(float(table.get("s_start", 0.0)), road.length)
        # LaneCurve and Path resolve ``closed`` to a bool when built: each is a Curve
        return cast(Curve, LaneCurve(road, table["lane_id"], station=station))
    if kind == "waypoints":
        return waypoint_polyline(table["file"], closed=table["closed"])
    if kind == "path":
        start = (table["point_x"], table["point_y"], math.radians(table["heading_deg"]))
        segments = tuple(chain_segments(start, table["segments"]))
        return cast(Curve, Path(segments, closed=table.get("closed")))
    raise ValueError(f"road type {kind!r} is not given by stations")


def opendrive_curve(table: Mapping[str, Any]) -> Curve:
    """The curve of a resolved ``[road]`` table of type opendrive: a route
    (:func:`route_curve_from_table`) with ``route`` or ``route_to``, else one lane
    (:func:`curve_from_table`)."""
    if "route" in table or "route_to" in table:
        return route_curve_from_table(table)
    return curve_from_table(table)
