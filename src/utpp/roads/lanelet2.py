"""Lanelet2 maps (``.osm``) read with the ``lanelet2`` library (optional extra ``maps``).

The map is loaded by ``lanelet2.io.loadRobust`` with the projector
``lanelet2.projection.UtmProjector(lanelet2.io.Origin(lat, lon))``: WGS84 nodes become local
metric coordinates ``x`` (east), ``y`` (north) [m] around the origin, as in the library's own
examples; heights are dropped. The centre line of a lanelet is lanelet2's own
``Lanelet.centerline`` (computed by the library from the left and right bounds), taken as
given. Routes are checked on lanelet2's routing graph (``lanelet2.routing.RoutingGraph`` with
the traffic rules of ``Germany`` / ``Vehicle``): each lanelet must be among
``graph.following(previous)``, the lanelets a vehicle may drive into straight on; the first
break is named in a :class:`~utpp.roads.routes.RouteError`. A lanelet the graph follows in
its inverted direction (a bidirectional lanelet driven against its bounds) contributes its
inverted centre line. The centre lines are joined without a seam
(:func:`utpp.roads.joins.join_polylines`).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from utpp.errors import MapError, RouteError
from utpp.roads.curve import Polyline, PolylineError
from utpp.roads.joins import join_polylines
from utpp.roads.keys import coordinate, first_outside

__all__ = ["Lanelet2Error", "Lanelet2Map", "lanelet2_polyline", "read_lanelet2"]

FloatArray = NDArray[np.float64]


class Lanelet2Error(MapError):
    """A Lanelet2 map that cannot be read, or an origin out of range."""


def _library() -> Any:
    try:
        # deferred: the lanelet2 library is an optional dependency (utpp[maps]); this is the
        # library, not this module (absolute import)
        import lanelet2
        import lanelet2.io
        import lanelet2.projection
        import lanelet2.routing
        import lanelet2.traffic_rules
    except ImportError:  # pragma: no cover - depends on the installation
        raise Lanelet2Error(
            "reading Lanelet2 maps needs the lanelet2 package: pip install 'utpp[maps]'"
        ) from None
    return lanelet2


def check_origin(lat: float, lon: float) -> None:
    """Raise :class:`Lanelet2Error` unless ``lat`` in [-84, 84] deg (the UTM zones) and
    ``lon`` in [-180, 180] deg."""
    for name, value, bound in (("origin_lat", lat, 84.0), ("origin_lon", lon, 180.0)):
        if not (isinstance(value, int | float) and math.isfinite(value) and abs(value) <= bound):
            raise Lanelet2Error(
                f"{name} = {value!r}: must be a number of degrees in [-{bound:g}, {bound:g}]"
                + (" (the latitudes UTM covers)" if bound == 84.0 else "")
            )


@dataclass(frozen=True)
class Lanelet2Map:
    """A loaded Lanelet2 map, its routing graph and the origin of its projection."""

    path: Path
    origin: tuple[float, float]
    lanelet_map: Any = field(repr=False)
    graph: Any = field(repr=False)

    @property
    def ids(self) -> tuple[str, ...]:
        """Lanelet ids, ascending."""
        return tuple(str(i) for i in sorted(ll.id for ll in self.lanelet_map.laneletLayer))

    def lanelet(self, lanelet_id: str) -> Any:
        """The lanelet ``lanelet_id`` (as stored); :class:`RouteError` if there is none."""
        try:
            key = int(str(lanelet_id))
        except ValueError:
            raise RouteError(
                f"{self.path.name}: lanelet id {lanelet_id!r} is not an integer"
            ) from None
        if key not in self.lanelet_map.laneletLayer:
            raise RouteError(f"{self.path.name}: has no lanelet {lanelet_id}")
        return self.lanelet_map.laneletLayer[key]

    def following(self, lanelet: Any) -> list[Any]:
        """The lanelets the routing graph lets a vehicle drive into from ``lanelet``."""
        return list(self.graph.following(lanelet))

    def centerline(self, lanelet: Any) -> FloatArray:
        """lanelet2's ``centerline`` of a lanelet, ``(n, 2)`` [m] (x, y; heights dropped).

        Raises
        ------
        Lanelet2Error
            For a vertex beyond ``[-1e7, 1e7]`` m of the origin (the shared coordinate
            range, :data:`utpp.roads.keys.MAX_COORDINATE`), naming the lanelet and vertex.
        """
        points = np.array([[p.x, p.y] for p in lanelet.centerline], dtype=np.float64)
        bad = first_outside(points, coordinate)
        if bad is not None:
            index, value, problem = bad
            raise Lanelet2Error(
                f"{self.path.name}: lanelet {lanelet.id}: centre line vertex {index // 2} at "
                f"{'xy'[index % 2]} = {value:.6g}: {problem} (the map is projected around "
                f"origin_lat, origin_lon = {self.origin[0]:g}, {self.origin[1]:g})"
            )
        return points.reshape(-1, 2)

    def length(self, lanelet: Any) -> float:
        """Length [m] of the centre line polyline in the plane."""
        c = self.centerline(lanelet)
        return float(np.sum(np.hypot(*np.diff(c, axis=0).T)))

    def route_lanelets(self, route: Sequence[str]) -> list[Any]:
        """The lanelets of a route, each as the routing graph follows it from the one before.

        Raises
        ------
        RouteError
            At the first lanelet that is not among ``graph.following`` of the one before,
            naming both and the lanelets that do follow.
        """
        if not route:
            raise RouteError(f"{self.path.name}: the route names no lanelet")
        out = [self.lanelet(route[0])]
        for name in route[1:]:
            self.lanelet(name)
            nxt = [ll for ll in self.following(out[-1]) if str(ll.id) == str(name)]
            if not nxt:
                ids = ", ".join(str(ll.id) for ll in self.following(out[-1])) or "none"
                raise RouteError(
                    f"{self.path.name}: the route breaks after lanelet {out[-1].id}: the "
                    f"routing graph does not lead from it to lanelet {name} (it leads to: {ids})"
                )
            out.append(nxt[0])
        return out

    def route_centerline(self, route: Sequence[str]) -> FloatArray:
        """Centre line vertices ``(N, 2)`` [m] of a connected route, joined without a seam."""
        lanelets = self.route_lanelets([str(r) for r in route])
        names = [f"lanelet {ll.id}" for ll in lanelets]
        return join_polylines(names, [self.centerline(ll) for ll in lanelets])


def read_lanelet2(
    path: str | os.PathLike[str], origin_lat: float, origin_lon: float
) -> Lanelet2Map:
    """Load a Lanelet2 map projected around ``(origin_lat, origin_lon)`` [deg].

    Raises
    ------
    Lanelet2Error
        For an origin out of range, a missing file, a file lanelet2 cannot parse (its
        message), a map with parse errors (the first one) or without lanelets.
    """
    check_origin(origin_lat, origin_lon)
    lib = _library()
    p = Path(path)
    if not p.is_file():
        raise Lanelet2Error(f"{p}: no such file")
    _check_nodes(p)
    projector = lib.projection.UtmProjector(lib.io.Origin(float(origin_lat), float(origin_lon)))
    try:
        lanelet_map, errors = lib.io.loadRobust(str(p), projector)
    except RuntimeError as exc:
        raise Lanelet2Error(f"{p.name}: lanelet2 cannot read it: {_one_line(str(exc))}") from None
    # lanelet2 lists a header ("Errors ocurred while parsing Lanelet Map:") and then one
    # "\t- cause" entry per error
    causes = [c for c in (_one_line(str(e)) for e in errors) if c and not _HEADER.match(c)]
    if errors:
        first = causes[0] if causes else _one_line(str(errors[0]))
        raise Lanelet2Error(f"{p.name}: {len(causes) or 1} parse error(s), first: {first}")
    if len(lanelet_map.laneletLayer) == 0:
        raise Lanelet2Error(f"{p.name}: holds no lanelet")
    rules = lib.traffic_rules.create(
        lib.traffic_rules.Locations.Germany, lib.traffic_rules.Participants.Vehicle
    )
    graph = lib.routing.RoutingGraph(lanelet_map, rules)
    return Lanelet2Map(p, (float(origin_lat), float(origin_lon)), lanelet_map, graph)


_HEADER = re.compile(r"errors? oc+ur+ed while parsing", re.IGNORECASE)


def _one_line(text: str) -> str:
    """The first line of lanelet2's message that says something (not its header), without
    the list marker ``- ``; every line joined if none does."""
    lines = [line.strip().removeprefix("- ").strip() for line in text.splitlines()]
    lines = [line for line in lines if line]
    told = [line for line in lines if not _HEADER.match(line)]
    return (told or lines or [""])[0]


def _check_nodes(path: Path) -> None:
    """Every ``<node>`` of the OSM file has a ``lat`` in [-90, 90] and a ``lon`` in
    [-180, 180] degrees (lanelet2 reads a latitude it cannot parse as 0, thousands of km
    away, without a word). Raises :class:`Lanelet2Error` naming the node."""
    try:
        for _, element in SafeET.iterparse(str(path), events=("end",)):
            if element.tag == "node":
                for name, bound in (("lat", 90.0), ("lon", 180.0)):
                    text = element.get(name)
                    try:
                        value = float(text) if text is not None else math.nan
                    except ValueError:
                        value = math.nan
                    if not abs(value) <= bound:
                        raise Lanelet2Error(
                            f"{path.name}: node {element.get('id')}: {name} = {text!r}: must be "
                            f"a number of degrees in [-{bound:g}, {bound:g}]"
                        )
            if element.tag in ("node", "way", "relation"):
                element.clear()
    except (DefusedXmlException, SafeET.ParseError):
        return  # lanelet2 says what is wrong with the file itself


def lanelet2_polyline(
    path: str | os.PathLike[str],
    origin_lat: float,
    origin_lon: float,
    lanelet_id: str | None = None,
    route: Sequence[str] | None = None,
) -> Polyline:
    """The centre line of one lanelet or of a connected route as a
    :class:`~utpp.roads.curve.Polyline`."""
    if (lanelet_id is None) == (route is None):
        raise RouteError("give either lanelet_id or route (a list of lanelet ids)")
    lanelet_map = read_lanelet2(path, origin_lat, origin_lon)
    ids = [str(lanelet_id)] if route is None else [str(r) for r in route]
    try:
        return Polyline(lanelet_map.route_centerline(ids))
    except PolylineError as exc:
        which = f"lanelet {ids[0]}" if len(ids) == 1 else f"route {' -> '.join(ids)}"
        raise Lanelet2Error(
            f"{lanelet_map.path.name}: {which}: centre line: {exc.reason}"
        ) from None
