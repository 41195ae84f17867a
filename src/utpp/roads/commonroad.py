"""Safe reader of the lanelet networks of CommonRoad scenarios (``.xml``).

A CommonRoad lanelet is a left and a right bound, each a polyline of ``<point>`` elements
(``<x>``, ``<y>`` [m]), with the same number of vertices, and ``<predecessor ref>`` /
``<successor ref>`` links to the lanelets before and after it (CommonRoad XML specification,
"Lanelet"). Its centre line is, as CommonRoad defines it and commonroad-io computes it
(``Lanelet.center_vertices``), the mean of the left and right bound vertices, vertex by
vertex. The centre line of a route of consecutive successors is the centre lines joined end to
start with the shared joint vertex once (:func:`utpp.roads.joins.join_polylines`).

The file is parsed with :mod:`defusedxml` (no DTD, no entity expansion); everything besides
the lanelets (obstacles, traffic signs and lights, planning problems) is ignored. A problem
with the file raises :class:`CommonRoadError` naming the file, the lanelet and the record,
e.g. ``scenario.xml: lanelet 7: leftBound point[3]: <x> 'a' is not a number``.

Bounds with different vertex counts are refused (:class:`CommonRoadError`): the
specification requires the same count, commonroad-io's ``Lanelet`` asserts it, and there is
no pairing of the vertices to average otherwise.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from utpp.errors import MapError, RouteError
from utpp.roads.curve import Polyline, PolylineError
from utpp.roads.joins import first_crossing, join_polylines
from utpp.roads.keys import coordinate

if TYPE_CHECKING:
    from xml.etree.ElementTree import Element

__all__ = [
    "CommonRoadError",
    "CommonRoadLanelet",
    "CommonRoadNetwork",
    "commonroad_polyline",
    "read_commonroad",
]

FloatArray = NDArray[np.float64]


class CommonRoadError(MapError):
    """A CommonRoad file that cannot be read; the message names the file, lanelet and record."""


@dataclass(frozen=True)
class CommonRoadLanelet:
    """One ``<lanelet>``.

    Parameters
    ----------
    id : str
        The lanelet id.
    left, right : ndarray, shape (n, 2)
        Left and right bound vertices [m] in the direction of travel, as many of each.
    predecessors, successors : tuple of str
        Ids named by ``<predecessor ref>`` and ``<successor ref>``, in file order.
    """

    id: str
    left: FloatArray
    right: FloatArray
    predecessors: tuple[str, ...] = ()
    successors: tuple[str, ...] = ()

    @property
    def center(self) -> FloatArray:
        """Centre line vertices ``(n, 2)`` [m]: ``(left + right) / 2`` vertex by vertex."""
        return 0.5 * (self.left + self.right)

    @property
    def length(self) -> float:
        """Length [m] of the centre line polyline."""
        return float(np.sum(np.hypot(*np.diff(self.center, axis=0).T)))


@dataclass(frozen=True)
class CommonRoadNetwork:
    """The lanelets of one CommonRoad file, in file order."""

    path: Path
    lanelets: tuple[CommonRoadLanelet, ...]
    _index: dict[str, CommonRoadLanelet] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index: dict[str, CommonRoadLanelet] = {}
        for lanelet in self.lanelets:
            if lanelet.id in index:
                raise CommonRoadError(f"{self.path.name}: duplicate lanelet id {lanelet.id!r}")
            index[lanelet.id] = lanelet
        for lanelet in self.lanelets:
            for tag, refs in (
                ("predecessor", lanelet.predecessors),
                ("successor", lanelet.successors),
            ):
                missing = next((r for r in refs if r not in index), None)
                if missing is not None:
                    listed = ", ".join(index) if len(index) <= 20 else f"{len(index)} of them"
                    raise CommonRoadError(
                        f"{self.path.name}: lanelet {lanelet.id}: <{tag} ref={missing!r}>: the "
                        f"file has no lanelet {missing} (lanelets: {listed})"
                    )
        object.__setattr__(self, "_index", index)

    @property
    def ids(self) -> tuple[str, ...]:
        """Lanelet ids in file order."""
        return tuple(self._index)

    def lanelet(self, lanelet_id: str) -> CommonRoadLanelet:
        """The lanelet ``lanelet_id``; :class:`RouteError` listing the ids if there is none."""
        try:
            return self._index[str(lanelet_id)]
        except KeyError:
            raise RouteError(
                f"{self.path.name}: has no lanelet {lanelet_id!r}; lanelets: "
                + ", ".join(self._index)
            ) from None

    def check_route(self, route: Sequence[str]) -> None:
        """Raise :class:`RouteError` at the first pair of the route that is not a lanelet
        and its successor (each named by ``<successor ref>`` of the one before)."""
        if not route:
            raise RouteError(f"{self.path.name}: the route names no lanelet")
        for a, b in itertools.pairwise(route):
            here = self.lanelet(a)
            self.lanelet(b)
            if str(b) not in here.successors:
                succ = ", ".join(here.successors) or "none"
                raise RouteError(
                    f"{self.path.name}: the route breaks after lanelet {a}: {b} is not one of "
                    f"its successors ({succ})"
                )

    def route_centerline(self, route: Sequence[str]) -> FloatArray:
        """Centre line vertices ``(N, 2)`` [m] of a route of consecutive successors, joined
        without a seam (:func:`utpp.roads.joins.join_polylines`)."""
        route = [str(r) for r in route]
        self.check_route(route)
        lines = [self.lanelet(r).center for r in route]
        return join_polylines([f"lanelet {r}" for r in route], lines)


def commonroad_polyline(
    path: str | os.PathLike[str],
    lanelet_id: str | None = None,
    route: Sequence[str] | None = None,
) -> Polyline:
    """The centre line of one lanelet or of a route of lanelets as a
    :class:`~utpp.roads.curve.Polyline`."""
    network = read_commonroad(path)
    if (lanelet_id is None) == (route is None):
        raise RouteError("give either lanelet_id or route (a list of lanelet ids)")
    ids = [str(lanelet_id)] if route is None else [str(r) for r in route]
    try:
        return Polyline(network.route_centerline(ids))
    except PolylineError as exc:
        which = f"lanelet {ids[0]}" if len(ids) == 1 else f"route {' -> '.join(ids)}"
        raise CommonRoadError(f"{network.path.name}: {which}: centre line: {exc.reason}") from None


def read_commonroad(path: str | os.PathLike[str]) -> CommonRoadNetwork:
    """Read the lanelet network of a CommonRoad XML file.

    Raises
    ------
    CommonRoadError
        For XML that is not well formed or holds a DTD or entity, a ``<lanelet>`` without an
        id, a bound that is missing or has fewer than 2 points, a coordinate that is not a
        finite number within ``[-1e7, 1e7]`` m, bounds with different vertex counts, a
        centre line that crosses itself, or a ``<predecessor ref>`` / ``<successor ref>``
        naming no lanelet of the file (each naming the lanelet).
    """
    p = Path(path)
    try:
        root = SafeET.fromstring(p.read_bytes())
    except (DefusedXmlException, SafeET.ParseError) as exc:
        raise CommonRoadError(f"{p.name}: not a readable XML file ({exc})") from None
    if _local(root.tag) != "commonRoad":
        raise CommonRoadError(f"{p.name}: root element <{_local(root.tag)}>, expected <commonRoad>")
    lanelets = []
    for k, element in enumerate(e for e in root if _local(e.tag) == "lanelet"):
        lanelets.append(_lanelet(element, k, p.name))
    if not lanelets:
        raise CommonRoadError(f"{p.name}: holds no <lanelet>")
    return CommonRoadNetwork(p, tuple(lanelets))


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _lanelet(element: Element, index: int, file: str) -> CommonRoadLanelet:
    lanelet_id = element.get("id")
    if lanelet_id is None:
        raise CommonRoadError(f"{file}: lanelet[{index}]: attribute 'id' missing")
    where = f"{file}: lanelet {lanelet_id}"
    left = _bound(element, "leftBound", where)
    right = _bound(element, "rightBound", where)
    if len(left) != len(right):
        raise CommonRoadError(
            f"{where}: leftBound has {len(left)} points and rightBound {len(right)}; the "
            "centre line (the mean of the bound vertices) needs as many of each"
        )
    links = {}
    for tag in ("predecessor", "successor"):
        refs = []
        for j, link in enumerate(c for c in element if _local(c.tag) == tag):
            ref = link.get("ref")
            if ref is None:
                raise CommonRoadError(f"{where}: {tag}[{j}]: attribute 'ref' missing")
            refs.append(ref)
        links[tag] = tuple(refs)
    lanelet = CommonRoadLanelet(lanelet_id, left, right, links["predecessor"], links["successor"])
    crossing = first_crossing(lanelet.center)
    if crossing is not None:
        i, j, (x, y) = crossing
        raise CommonRoadError(
            f"{where}: its centre line crosses itself: piece {i} (vertices {i}-{i + 1}) and "
            f"piece {j} (vertices {j}-{j + 1}) meet at ({x:.6g}, {y:.6g}) (a road that runs "
            "into itself has no direction to follow there)"
        )
    return lanelet


def _bound(element: Element, tag: str, where: str) -> FloatArray:
    bound = next((c for c in element if _local(c.tag) == tag), None)
    if bound is None:
        raise CommonRoadError(f"{where}: <{tag}> missing")
    points = []
    for j, point in enumerate(c for c in bound if _local(c.tag) == "point"):
        xy = []
        for axis in ("x", "y"):
            node = next((c for c in point if _local(c.tag) == axis), None)
            text = None if node is None else (node.text or "").strip()
            try:
                value = float(text) if text is not None else math.nan
            except ValueError:
                raise CommonRoadError(
                    f"{where}: {tag} point[{j}]: <{axis}> {text!r} is not a number"
                ) from None
            if node is None:
                raise CommonRoadError(f"{where}: {tag} point[{j}]: <{axis}> missing")
            if not math.isfinite(value):
                raise CommonRoadError(
                    f"{where}: {tag} point[{j}]: <{axis}> {text!r} must be a finite number [m]"
                )
            problem = coordinate(value)
            if problem is not None:
                raise CommonRoadError(f"{where}: {tag} point[{j}]: <{axis}> {text!r}: {problem}")
            xy.append(value)
        points.append(xy)
    if len(points) < 2:
        raise CommonRoadError(f"{where}: <{tag}> has {len(points)} point(s), needs at least 2")
    out = np.array(points, dtype=np.float64)
    out.setflags(write=False)
    return out
