"""Roads described in experiment files: OpenDRIVE lanes, waypoint CSV files, segment lists."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from utpp.roads.curve import Curve, LaneCurve, Path, Polyline
from utpp.roads.opendrive import read_opendrive, report_discontinuities
from utpp.roads.segments import ArcSegment, LineSegment, Segment, SpiralSegment

__all__ = ["chain_segments", "curve_from_table", "read_waypoints"]


def read_waypoints(path: str | FsPath) -> NDArray[np.float64]:
    """Waypoints ``(N, 2)`` [m] from a CSV file with a header holding columns ``x`` and ``y``.

    Raises
    ------
    ValueError
        Naming the file and the line for a missing column or a value that is not a finite
        number.
    """
    p = FsPath(path)
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        names = [n.strip() for n in (reader.fieldnames or [])]
        if "x" not in names or "y" not in names:
            raise ValueError(f"{p.name}: needs a header with columns x and y, got {names}")
        reader.fieldnames = names
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                x, y = float(row["x"]), float(row["y"])
            except (TypeError, ValueError):
                raise ValueError(
                    f"{p.name}: line {line}: x, y must be numbers, got {row['x']!r}, {row['y']!r}"
                ) from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"{p.name}: line {line}: x, y must be finite")
            rows.append((x, y))
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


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


def curve_from_table(table: Mapping[str, Any]) -> Curve:
    """The curve of a resolved ``[road]`` table of type opendrive, waypoints or path.

    opendrive: the lane ``lane_id`` of the lane section at the road station ``s_start``,
    followed by its lane links (:class:`~utpp.roads.curve.LaneCurve`, whose curve station is
    ``s - start``). Discontinuities of the file are written to stderr once per process as
    ``warning:`` lines; with ``strict = true`` the file is refused instead
    (:class:`~utpp.roads.opendrive.OpenDriveError`, a ValueError).
    """
    kind = table["type"]
    if kind == "opendrive":
        network = read_opendrive(table["file"], strict=bool(table.get("strict")), warn=False)
        report_discontinuities(network, once=True)
        road_id = table.get("road_id")
        if road_id is None:
            if len(network.roads) != 1:
                raise ValueError(
                    f"holds {len(network.roads)} roads: give road_id, one of "
                    + ", ".join(network.road_ids)
                )
            road = network.roads[0]
        elif road_id not in network:
            raise ValueError(f"has no road {road_id!r}; roads: {', '.join(network.road_ids)}")
        else:
            road = network.road(road_id)
        # the lane is named at s_start (clipped: an s_start beyond the end is reported later)
        station = min(float(table.get("s_start", 0.0)), road.length)
        return LaneCurve(road, table["lane_id"], station=station)
    if kind == "waypoints":
        return Polyline(read_waypoints(table["file"]), closed=table["closed"])
    if kind == "path":
        start = (table["point_x"], table["point_y"], math.radians(table["heading_deg"]))
        return Path(chain_segments(start, table["segments"]), closed=table.get("closed"))
    raise ValueError(f"road type {kind!r} is not given by stations")
