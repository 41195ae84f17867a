"""Routes: centre lines of several lanes or lanelets joined end to start into one curve.

Two kinds of join, both producing objects that :func:`utpp.roads.table.curve_table` compiles
(so a route is tracked by the same compiled loop as one OpenDRIVE lane):

* :func:`join_polylines` joins lanelet centre lines (CommonRoad, Lanelet2: polylines) into one
  :class:`~utpp.roads.curve.Polyline`. Consecutive lanelets share their joint (the end of a
  lanelet's bounds are the start of its successor's), so the first vertex of each successor
  duplicates the last vertex of its predecessor: it is dropped, and the route has no seam
  (no zero-length piece, no repeated station). A joint whose two vertices are farther apart
  than :data:`JOINT_TOLERANCE` is refused (:class:`RouteError`, naming the two lanelets and
  the gap): the lanelets are not successors in space, whatever the file says.
* :class:`ChainedCurve` chains curves (OpenDRIVE lanes, each possibly driven against its
  road's ``s`` direction, :class:`ReversedCurve`) one after the other; the station of piece
  ``i`` starts where piece ``i - 1`` ends. Every joint is a breakpoint, and each piece keeps
  its own breakpoints, so the compiled table keeps both one-sided limits there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import RouteError
from utpp.frames import wrap_angle
from utpp.roads.curve import Curve, Polyline

__all__ = [
    "JOINT_TOLERANCE",
    "ChainedCurve",
    "ReversedCurve",
    "RouteError",
    "join_polylines",
    "lanelet_csv",
    "lanelet_listing",
    "map_roads_command",
    "opendrive_route_curve",
    "polyline_route",
    "route_curve_from_table",
]

FloatArray = NDArray[np.float64]

JOINT_TOLERANCE: Final[float] = 1e-3
"""Largest distance [m] between the end of a lanelet's centre line and the start of its
successor's for the two to be joined (the 1 mm of the centre-line bar)."""


def join_polylines(
    names: Sequence[str], lines: Sequence[ArrayLike], tolerance: float = JOINT_TOLERANCE
) -> FloatArray:
    """Vertices ``(N, 2)`` [m] of polylines joined end to start, the joint vertices once.

    Parameters
    ----------
    names : sequence of str
        A name for each polyline (its lanelet id), for messages.
    lines : sequence of array_like, shape (n_i, 2)
        Vertices in the order of travel.
    tolerance : float
        Largest gap [m] at a joint; the first vertex of each following polyline is dropped
        (it is the last vertex of the previous one, within this distance).

    Raises
    ------
    RouteError
        If a joint has a gap larger than ``tolerance``, naming the two polylines and the gap.
    """
    out: list[FloatArray] = []
    for k, (name, line) in enumerate(zip(names, lines, strict=True)):
        v = np.asarray(line, dtype=np.float64).reshape(-1, 2)
        if k:
            gap = float(np.hypot(*(v[0] - out[-1][-1])))
            if gap > tolerance:
                raise RouteError(
                    f"the route breaks between {names[k - 1]} and {name}: {names[k - 1]} ends "
                    f"at ({out[-1][-1][0]:.6g}, {out[-1][-1][1]:.6g}), {gap:.6g} m from the "
                    f"start of {name} at ({v[0][0]:.6g}, {v[0][1]:.6g}) (at most "
                    f"{tolerance:g} m joins)"
                )
            v = v[1:]
        out.append(v)
    return np.concatenate(out, axis=0)


def _interval_clip(
    u: FloatArray, k: NDArray[np.intp], lo: FloatArray, hi: FloatArray, last: NDArray[np.bool_]
) -> FloatArray:
    """``u`` clipped into the half-open interval ``[lo[k], hi[k])`` (closed for ``last``)."""
    upper = np.where(last[k], hi[k], np.nextafter(hi[k], -np.inf))
    return np.clip(u, lo[k], np.maximum(upper, lo[k]))


@dataclass(frozen=True)
class ReversedCurve:
    """A curve driven backwards: station ``s`` is the original's ``length - s``.

    Heading turns by pi, curvature changes sign (a left turn driven backwards is a right
    turn), ``c'`` changes sign and ``c''`` does not. Breakpoints are mirrored; a station in
    ``[b_k, b_k+1)`` evaluates the original inside the mirrored interval (its values just
    below the original breakpoint ``length - b_k``), so one-sided limits stay on their side.
    """

    curve: Curve
    _breaks: FloatArray = field(init=False, repr=False, compare=False)
    _orig: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        orig = np.unique(np.asarray(self.curve.breakpoints(), dtype=np.float64))
        length = float(self.curve.length)
        breaks = length - orig[::-1]
        breaks[0], breaks[-1] = 0.0, length
        object.__setattr__(self, "_orig", orig)
        object.__setattr__(self, "_breaks", breaks)

    @property
    def length(self) -> float:
        return float(self.curve.length)

    @property
    def closed(self) -> bool:
        return bool(self.curve.closed)

    def _original(self, s: ArrayLike) -> FloatArray:
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        n = len(self._breaks)
        k = np.clip(np.searchsorted(self._breaks, s, side="right") - 1, 0, n - 2)
        # reversed interval k is the original interval (orig[n-2-k], orig[n-1-k]], evaluated
        # as its values just below orig[n-1-k] (the original takes the record starting at a
        # breakpoint), and up to orig[n-2-k] itself
        j = n - 2 - k
        lo, hi = self._orig[j], self._orig[j + 1]
        u = self.length - s
        upper = np.where(k == 0, hi, np.nextafter(hi, -np.inf))
        return np.clip(u, lo, np.maximum(upper, lo))

    def point(self, s: ArrayLike) -> FloatArray:
        return self.curve.point(self._original(s))

    def heading(self, s: ArrayLike) -> FloatArray:
        return wrap_angle(self.curve.heading(self._original(s)) + math.pi)

    def curvature(self, s: ArrayLike) -> FloatArray:
        return -self.curve.curvature(self._original(s))

    def speed(self, s: ArrayLike) -> FloatArray:
        return self.curve.speed(self._original(s))

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        p, h, k, v = self.curve.frame(self._original(s))
        return p, wrap_angle(h + math.pi), -k, v

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, d1, d2 = self.curve.derivatives(self._original(s))
        return p, -d1, d2

    def breakpoints(self) -> FloatArray:
        return self._breaks.copy()


@dataclass(frozen=True)
class ChainedCurve:
    """Curves joined end to start: piece ``i`` covers stations ``[o_i, o_i + L_i]``.

    Parameters
    ----------
    pieces : tuple of Curve
        Open curves in the order of travel.
    names : tuple of str
        A name for each piece (for messages and listings).
    start : float
        Always 0: the route station starts at the route's start (``[road] s_start`` of a
        route is measured along the route).

    Notes
    -----
    A station exactly at a joint evaluates the piece starting there (as a record start
    elsewhere); the station just below evaluates the end of the previous piece. The joints
    are checked by the builder of the route, not here.
    """

    pieces: tuple[Curve, ...]
    names: tuple[str, ...]
    start: float = 0.0
    _offsets: FloatArray = field(init=False, repr=False, compare=False)
    _table: tuple[FloatArray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.pieces or len(self.names) != len(self.pieces):
            raise ValueError("ChainedCurve needs at least one piece and a name for each")
        lengths = np.array([float(p.length) for p in self.pieces])
        offsets = np.concatenate(([0.0], np.cumsum(lengths)))
        glob, piece, lo, hi = [], [], [], []
        for i, p in enumerate(self.pieces):
            local = np.unique(np.clip(np.asarray(p.breakpoints(), dtype=np.float64), 0, None))
            local[0], local[-1] = 0.0, lengths[i]
            glob += (offsets[i] + local[:-1]).tolist()
            piece += [i] * (len(local) - 1)
            lo += local[:-1].tolist()
            hi += local[1:].tolist()
        glob.append(offsets[-1])
        last = np.zeros(len(piece), dtype=bool)
        last[-1] = True
        arrays = (np.array(glob), np.array(piece, dtype=np.intp), np.array(lo), np.array(hi), last)
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_table", arrays)

    @property
    def length(self) -> float:
        return float(self._offsets[-1])

    @property
    def closed(self) -> bool:
        return False

    @property
    def offsets(self) -> FloatArray:
        """Station [m] where each piece starts, and the route's length last."""
        return self._offsets.copy()

    def _evaluate(self, s: ArrayLike, method: str) -> list[FloatArray]:
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        flat = s.reshape(-1)
        glob, piece, lo, hi, last = self._table
        k = np.clip(np.searchsorted(glob, flat, side="right") - 1, 0, len(piece) - 1)
        which = piece[k]
        u = _interval_clip(flat - self._offsets[which], k, lo, hi, last)
        outs: list[FloatArray] | None = None
        for i in np.unique(which):
            mask = which == i
            values = getattr(self.pieces[i], method)(u[mask])
            values = values if isinstance(values, tuple) else (values,)
            if outs is None:
                outs = [np.empty((flat.size, *np.shape(v)[1:])) for v in values]
            for out, v in zip(outs, values, strict=True):
                out[mask] = v
        assert outs is not None
        return [o.reshape(s.shape + o.shape[1:]) for o in outs]

    def point(self, s: ArrayLike) -> FloatArray:
        return self._evaluate(s, "point")[0]

    def heading(self, s: ArrayLike) -> FloatArray:
        return self._evaluate(s, "heading")[0]

    def curvature(self, s: ArrayLike) -> FloatArray:
        return self._evaluate(s, "curvature")[0]

    def speed(self, s: ArrayLike) -> FloatArray:
        return self._evaluate(s, "speed")[0]

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        p, h, k, v = self._evaluate(s, "frame")
        return p, h, k, v

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, d1, d2 = self._evaluate(s, "derivatives")
        return p, d1, d2

    def breakpoints(self) -> FloatArray:
        return self._table[0].copy()


def polyline_route(names: Sequence[str], lines: Sequence[ArrayLike]) -> Polyline:
    """The :class:`~utpp.roads.curve.Polyline` of centre lines joined by
    :func:`join_polylines`."""
    return Polyline(join_polylines(names, lines))


def opendrive_route_curve(network: object, legs: Sequence[object]) -> ChainedCurve:
    """The centre line of an OpenDRIVE route (:meth:`utpp.roads.opendrive.RouteNetwork.route`):
    each leg's lane as a :class:`~utpp.roads.curve.LaneCurve` named at the road end where the
    route enters it, reversed (:class:`ReversedCurve`) where the route drives the road in
    decreasing ``s``, chained in driving order.

    Raises
    ------
    RouteError
        If two consecutive legs do not meet within :data:`JOINT_TOLERANCE` (the message
        names both and the gap).
    """
    from utpp.roads.curve import LaneCurve

    pieces: list[Curve] = []
    names: list[str] = []
    for leg in legs:
        road = network.road(leg.road_id)  # type: ignore[attr-defined]
        station = 0.0 if leg.forward else road.length
        lane = LaneCurve(road, leg.entry_lane, closed=False, station=station)
        piece: Curve = lane if leg.forward else ReversedCurve(lane)
        if pieces:
            end = pieces[-1].point(np.array([pieces[-1].length]))[0]
            begin = piece.point(np.array([0.0]))[0]
            gap = float(np.hypot(*(begin - end)))
            if gap > JOINT_TOLERANCE:
                raise RouteError(
                    f"the route breaks between {names[-1]} and {leg}: the lane centre lines "
                    f"are {gap:.6g} m apart at the joint (at most {JOINT_TOLERANCE:g} m joins)"
                )
        pieces.append(piece)
        names.append(str(leg))
    return ChainedCurve(tuple(pieces), tuple(names))


_NETWORKS: dict[tuple[object, ...], object] = {}


def _route_network(file: str, strict: bool) -> tuple[object, object]:
    """The network of an OpenDRIVE file and its :class:`RouteNetwork`, kept per content."""
    from utpp.roads.files import _file_key
    from utpp.roads.opendrive import RouteNetwork, read_opendrive, report_discontinuities

    key = (*_file_key(FsPath(file)), strict)
    if key not in _NETWORKS:
        network = read_opendrive(file, strict=strict, warn=False)
        report_discontinuities(network, once=True)
        while len(_NETWORKS) >= 2:
            del _NETWORKS[next(iter(_NETWORKS))]
        _NETWORKS[key] = (network, RouteNetwork(network))
    return _NETWORKS[key]  # type: ignore[return-value]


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
            legs = routes.shortest_route(start, lane, table["route_to"])  # type: ignore[attr-defined]
        else:
            legs = routes.route(table["route"], lane)  # type: ignore[attr-defined]
        return opendrive_route_curve(network, legs)
    lanelet_id, route = table.get("lanelet_id"), table.get("route")
    if kind == "commonroad":
        from utpp.roads.commonroad import commonroad_polyline

        line = commonroad_polyline(table["file"], lanelet_id, route)
    elif kind == "lanelet2":
        from utpp.roads.lanelet2 import lanelet2_polyline

        line = lanelet2_polyline(
            table["file"], table["origin_lat"], table["origin_lon"], lanelet_id, route
        )
    else:
        raise ValueError(f"road type {kind!r} is not a map route")
    if table.get("smoothing") is not None:
        from utpp.roads.smoothing import smooth_polyline

        return smooth_polyline(line.points, float(table["smoothing"]))
    return line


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
        from utpp.roads.lanelet2 import read_lanelet2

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
        from utpp.roads.commonroad import read_commonroad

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
