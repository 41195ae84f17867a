"""What ``utpp roads`` prints for a lanelet map: a CommonRoad (``.xml``) or Lanelet2
(``.osm``) file's lanelets, or one lanelet's centre line (the OpenDRIVE listings are
:mod:`utpp.viz.roads`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path as FsPath

import numpy as np

from utpp.roads.commonroad import read_commonroad
from utpp.roads.curve import Polyline
from utpp.roads.lanelet2 import read_lanelet2

__all__ = ["lanelet_csv", "lanelet_listing", "map_roads_command"]


def lanelet_listing(rows: Sequence[tuple[str, float, Sequence[str]]]) -> str:
    """One line per lanelet: ``lanelet ID: LENGTH m; successors: A, B`` (``none``)."""
    return "".join(
        f"lanelet {i}: {length:.3f} m; successors: {', '.join(map(str, succ)) or 'none'}\n"
        for i, length, succ in rows
    )


def lanelet_csv(line: Polyline, step: float) -> str:
    """``s,x,y,heading,curvature`` [m, m, m, rad, 1/m] every ``step`` m along a centre line
    polyline and at its end, header first, 17 significant digits (the curvature of a
    polyline is 0 on its pieces: its turns are at the vertices)."""
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a finite number > 0 m, got {step!r}")
    s = np.arange(0.0, line.length, step)
    s = np.append(s[s < line.length - 1e-6 * step], line.length)
    p, heading, curvature, _ = line.frame(s)
    cols = np.column_stack((s, p[:, 0], p[:, 1], heading, curvature))
    rows = "".join(",".join(f"{v:.17g}" for v in row) + "\n" for row in cols.tolist())
    return "s,x,y,heading,curvature\n" + rows


def map_roads_command(
    path: str | FsPath, road: str | None, step: float, csv: bool, origin: str | None
) -> str:
    """The text ``utpp roads`` prints for a CommonRoad (``.xml``) or Lanelet2 (``.osm``)
    file: the lanelets (id, length, successors), or with ``road`` one lanelet's centre line
    (a description, or its samples as CSV)."""
    p = FsPath(path)
    if p.suffix.lower() == ".osm":
        if origin is None:
            raise ValueError(f"{p.name}: a Lanelet2 map needs --origin LAT,LON")
        try:
            lat, lon = (float(v) for v in origin.split(","))
        except ValueError:
            raise ValueError(f"--origin {origin!r}: must be LAT,LON in degrees") from None
        m = read_lanelet2(p, lat, lon)
        if road is None:
            rows = []
            for i in m.ids:
                ll = m.lanelet(i)
                rows.append((i, m.length(ll), [str(f.id) for f in m.following(ll)]))
            return lanelet_listing(rows)
        vertices = m.route_centerline([road])
    else:
        if origin is not None:
            raise ValueError("--origin is for Lanelet2 maps (.osm)")
        n = read_commonroad(p)
        if road is None:
            return lanelet_listing(
                [(i, n.lanelet(i).length, n.lanelet(i).successors) for i in n.ids]
            )
        vertices = n.route_centerline([road])
    line = Polyline(vertices)
    if csv:
        return lanelet_csv(line, step)
    return (
        f"lanelet {road}: {line.length:.3f} m, {len(line.points)} centre-line vertices, from "
        f"({line.points[0][0]:.3f}, {line.points[0][1]:.3f}) to "
        f"({line.points[-1][0]:.3f}, {line.points[-1][1]:.3f})\n"
    )
