"""Roads of any shape: chained segments, waypoint polylines, OpenDRIVE lanes.

A *curve* is a centre line parameterized by a station ``s`` [m] in ``[0, length]``: it gives
``point(s)``, ``heading(s)``, ``curvature(s)`` and ``speed(s) = |dp/ds|`` (1 where ``s`` is
the arc length). :class:`Path` chains planView segments (lines, arcs, clothoids, poly3,
paramPoly3) and checks their G1 continuity, :class:`Polyline` joins waypoints, and
:class:`LaneCurve` is the centre line of one lane of an OpenDRIVE road. :class:`CurveRoad`
makes any curve a :class:`utpp.roads.Road`, with two look-ahead methods:

``exact``
    The first intersection of the look-ahead circle with the curve itself, ahead of the
    vehicle's projection in the direction of travel, solved to rounding (safeguarded Newton
    iterations on ``|p(s) - x|^2 = d_l^2``). The unscented transform with ``alpha = 0.001``
    multiplies any error inside the steering function by about 1e5, so the root is converged
    to the last bits, never to a loose tolerance. UTPP evaluates its sigma points on the
    smooth stretch of road that holds the mean pose's target (extended beyond its ends), so a
    kink or gap of the road between two sigma points is not amplified.
``osculating``
    The paper's reduction (its introduction): waypoints of the road; the waypoint at the
    look-ahead distance ahead of the vehicle's station; the Menger curvature of it and its
    two neighbours; the osculating circle through them (or a straight line where the
    curvature is below a threshold); then the closed-form circle or line look-ahead of eq.
    40-42 and 24-26. The local model is built once per mean pose, so all sigma points of UTPP
    see the same circle, as in the paper's workflow.

Both run in compiled code on the road's :class:`~utpp.kernels.road.RoadTable`
(:mod:`utpp.kernels.road`).
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import MapError
from utpp.frames import wrap_angle
from utpp.kernels.road import RoadTable
from utpp.roads.base import Lookahead
from utpp.roads.opendrive import Road as OdrRoad
from utpp.roads.opendrive.records import LaneChain
from utpp.roads.segments import Segment
from utpp.roads.table import (
    MAX_PIECE,
    MAX_PIECES,
    RoadTableError,
    check_samples,
    curve_table,
    frames,
    lookahead_points,
    project_points,
)

__all__ = [
    "FRAME_NAMES",
    "Curve",
    "CurveBase",
    "CurveRoad",
    "LaneCurve",
    "Path",
    "Polyline",
    "PolylineError",
    "menger_curvature",
]

FloatArray = NDArray[np.float64]


@runtime_checkable
class Curve(Protocol):
    """A centre line parameterized by a station ``s`` [m] in ``[0, length]``."""

    @property
    def length(self) -> float: ...

    @property
    def closed(self) -> bool: ...

    def point(self, s: ArrayLike) -> FloatArray:
        """Points ``(..., 2)`` [m]."""
        ...

    def heading(self, s: ArrayLike) -> FloatArray:
        """Direction of travel [rad]."""
        ...

    def curvature(self, s: ArrayLike) -> FloatArray:
        """Signed curvature [1/m], positive to the left."""
        ...

    def speed(self, s: ArrayLike) -> FloatArray:
        """``|dp/ds|`` [1]."""
        ...

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` in one evaluation."""
        ...

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The point ``c(s)`` and its first and second derivatives ``c'``, ``c''`` with
        respect to the station, each ``(..., 2)`` [m, 1, 1/m]; at a breakpoint the values
        of the record starting there."""
        ...

    def breakpoints(self) -> FloatArray:
        """Sorted stations [m] in ``[0, length]`` between which the curve is analytic."""
        ...


_MAX_WAYPOINTS = 4 * MAX_PIECES
"""Most waypoints of the osculating reduction of one road (four per longest table piece at
the default spacing of 0.5 m)."""

FRAME_NAMES: tuple[str, ...] = ("point", "heading", "curvature", "speed")
"""The quantities of :meth:`CurveBase.frame`, in its order."""


class CurveBase(ABC):
    """The shared evaluation of the curves (:class:`Path`, :class:`Polyline`,
    :class:`LaneCurve` and the route curves of :mod:`utpp.roads.routes`).

    A curve implements :meth:`_evaluate` once; :meth:`point`, :meth:`heading`,
    :meth:`curvature`, :meth:`speed` and :meth:`frame` read it. A curve whose four quantities
    come from one evaluation overrides :meth:`frame` and picks from it in :meth:`_evaluate`.
    """

    @abstractmethod
    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """The quantities ``names`` (of :data:`FRAME_NAMES`) at stations ``s``, in order:
        point ``(..., 2)`` [m], heading [rad], curvature [1/m], speed ``|dp/ds|`` [1]."""

    @property
    def description(self) -> str:
        """What the curve is, for messages (``"path of 3 segments (120 m)"``)."""
        return f"{type(self).__name__} ({self.length:.6g} m)"  # type: ignore[attr-defined]  # every curve has a length

    def _pick(self, s: ArrayLike, names: tuple[str, ...]) -> list[FloatArray]:
        """``names`` taken from one :meth:`frame` evaluation."""
        values = dict(zip(FRAME_NAMES, self.frame(s), strict=True))
        return [values[name] for name in names]

    def point(self, s: ArrayLike) -> FloatArray:
        """Points ``(..., 2)`` [m] at stations ``s``."""
        return self._evaluate(s, "point")[0]

    def heading(self, s: ArrayLike) -> FloatArray:
        """Heading [rad] at stations ``s``."""
        return self._evaluate(s, "heading")[0]

    def curvature(self, s: ArrayLike) -> FloatArray:
        """Signed curvature [1/m] at stations ``s``, positive to the left."""
        return self._evaluate(s, "curvature")[0]

    def speed(self, s: ArrayLike) -> FloatArray:
        """``|dp/ds|`` [1] at stations ``s``."""
        return self._evaluate(s, "speed")[0]

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        p, h, k, v = self._evaluate(s, *FRAME_NAMES)
        return p, h, k, v


def _derivatives_from_frame(
    point: FloatArray, heading: FloatArray, curvature: FloatArray, speed: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``c, c', c''`` of a curve whose speed ``|c'|`` is constant along each record:
    ``c' = v T`` and ``c'' = v^2 kappa N`` (``T``, ``N`` the unit tangent and left normal)."""
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    d1 = np.stack((speed * cos_h, speed * sin_h), axis=-1)
    bend = speed * speed * curvature
    d2 = np.stack((-bend * sin_h, bend * cos_h), axis=-1)
    return point, d1, d2


def _normalize_stations(s: ArrayLike, length: float, closed: bool) -> FloatArray:
    s = np.asarray(s, dtype=np.float64)
    return np.mod(s, length) if closed else np.clip(s, 0.0, length)


# --- Path: chained segments ---------------------------------------------------------------


@dataclass(frozen=True)
class Path(CurveBase):
    """Segments chained end to start, with their G1 continuity checked.

    Parameters
    ----------
    segments : sequence of Segment
        :mod:`utpp.roads.segments` records, in the order of travel.
    closed : bool or None
        Whether the path is a loop (its end joins its start). None detects it: closed when the
        end meets the start within ``tolerance`` in position and heading.
    tolerance : float
        Largest position gap [m] (and heading gap [rad]) allowed between consecutive
        segments; larger gaps raise ValueError naming the joint.

    Attributes
    ----------
    gaps : ndarray, shape (joints, 2)
        Position [m] and absolute heading [rad] gap at each joint (including the closing
        joint of a loop).
    """

    segments: tuple[Segment, ...]
    closed: bool | None = None
    tolerance: float = 1e-3
    gaps: FloatArray = field(init=False, repr=False)
    _starts: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        segs = tuple(self.segments)
        if not segs or not all(isinstance(g, Segment) for g in segs):
            raise ValueError("Path.segments must be a non-empty sequence of Segment records")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"Path.tolerance must be > 0, got {self.tolerance!r}")
        object.__setattr__(self, "segments", segs)

        def gap(a: Segment, b: Segment) -> tuple[float, float]:
            dp = float(np.hypot(*(a.end_point - b.start_point)))
            dh = abs(float(wrap_angle(a.end_heading - b.heading0)))
            return dp, dh

        gaps = [gap(a, b) for a, b in itertools.pairwise(segs)]
        closing = gap(segs[-1], segs[0])
        closed = self.closed
        if closed is None:
            closed = closing[0] <= self.tolerance and closing[1] <= self.tolerance
        if closed:
            gaps.append(closing)
        table = np.array(gaps, dtype=np.float64).reshape(-1, 2)
        for i, (dp, dh) in enumerate(table):
            if dp > self.tolerance or dh > self.tolerance:
                j = (i + 1) % len(segs)
                raise ValueError(
                    f"Path: segments {i} and {j} do not join (G1): position gap {dp:.3g} m, "
                    f"heading gap {dh:.3g} rad, tolerance {self.tolerance:g}"
                )
        object.__setattr__(self, "closed", bool(closed))
        object.__setattr__(self, "gaps", table)
        starts = np.concatenate(([0.0], np.cumsum([g.length for g in segs])))
        object.__setattr__(self, "_starts", starts)

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(self._starts[-1])

    @property
    def description(self) -> str:
        """``path of N segment(s) (LENGTH m)``."""
        n = len(self.segments)
        return f"path of {n} segment{'' if n == 1 else 's'} ({self.length:.6g} m)"

    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """The named quantities (``point``, ``heading``, ``curvature``, ``speed``) at ``s``,
        each segment evaluated once for the stations that fall on it."""
        s = _normalize_stations(s, self.length, bool(self.closed))
        flat = s.reshape(-1)
        index = np.searchsorted(self._starts, flat, side="right") - 1
        index = np.clip(index, 0, len(self.segments) - 1)
        out = [np.empty((flat.size, 2) if n == "point" else flat.size) for n in names]
        for i in np.unique(index):
            mask = index == i
            seg = self.segments[i]
            local = np.clip(flat[mask] - self._starts[i], 0.0, seg.length)
            for name, values in zip(names, out, strict=True):
                values[mask] = (
                    seg.arc_length_scale if name == "speed" else getattr(seg, name)(local)
                )
        return [v.reshape(*s.shape, *v.shape[1:]) for v in out]

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``c, c', c''`` ``(..., 2)`` at stations ``s`` (each record's speed is constant)."""
        return _derivatives_from_frame(*self.frame(s))

    def breakpoints(self) -> FloatArray:
        """Stations [m] of the segment joints, 0 and the length included."""
        return self._starts.copy()


# --- Polyline: waypoints --------------------------------------------------------------------


class PolylineError(MapError):
    """Waypoints that make no road.

    ``reason`` says what is wrong and ``index`` names the waypoint at fault (its row in the
    points given to :class:`Polyline`), or is None when no single waypoint is; the message
    is ``Polyline.points: waypoint INDEX: REASON``.
    """

    def __init__(self, reason: str, index: int | None = None) -> None:
        where = "" if index is None else f"waypoint {index}: "
        super().__init__(f"Polyline.points: {where}{reason}")
        self.reason = reason
        self.index = index


@dataclass(frozen=True)
class Polyline(CurveBase):
    """Straight pieces through waypoints, parameterized by arc length.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Waypoints [m] in the order of travel; consecutive duplicates are dropped.
    closed : bool
        Whether the last waypoint joins the first (a loop, with no seam in the station).

    Raises
    ------
    PolylineError
        A ValueError, for fewer than 2 distinct waypoints (3 for a closed loop: a loop of
        two doubles back on itself), and for a cusp: a waypoint where the path turns by more
        than :attr:`CUSP_TURN_DEG` (consecutive pieces pointing back the way they came, where
        the road has no direction to follow), including the seam of a closed loop. The
        message and ``index`` name the waypoint (its row in ``points``).
    """

    CUSP_TURN_DEG: ClassVar[float] = 179.0
    """Largest turn [deg] of the path at a waypoint; beyond it the path doubles back."""

    points: FloatArray
    closed: bool = False
    _s: FloatArray = field(init=False, repr=False)
    _heading: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise PolylineError(f"must have shape (N, 2), got {p.shape}")
        if not np.all(np.isfinite(p)):
            bad = int(np.argmax(~np.all(np.isfinite(p), axis=1)))
            raise PolylineError("x, y must be finite", bad)
        rows = np.arange(len(p))  # the row of each kept waypoint in the points given
        keep = np.concatenate(([True], np.any(np.diff(p, axis=0) != 0.0, axis=1)))[: len(p)]
        p, rows = p[keep], rows[keep]
        if self.closed and len(p) > 1 and np.array_equal(p[0], p[-1]):
            p, rows = p[:-1], rows[:-1]
        if len(p) < 2:
            got = "none" if len(p) == 0 else "1"
            raise PolylineError(
                f"needs at least 2 distinct waypoints, got {got}", int(rows[0]) if len(p) else None
            )
        if self.closed and len(p) < 3:
            raise PolylineError(
                "a closed loop needs at least 3 distinct waypoints, got 2 (a loop of two "
                "doubles back on itself)",
                int(rows[1]),
            )
        if self.closed:
            p = np.vstack((p, p[:1]))
            rows = np.append(rows, rows[0])
        step = np.diff(p, axis=0)
        heading = np.arctan2(step[:, 1], step[:, 0])
        turn = np.abs(wrap_angle(np.diff(heading)))  # at the waypoints rows[1:-1]
        corners = rows[1:-1]
        if self.closed:  # and at the seam
            turn = np.append(turn, abs(float(wrap_angle(heading[0] - heading[-1]))))
            corners = np.append(corners, rows[0])
        cusp = np.flatnonzero(turn > math.radians(self.CUSP_TURN_DEG))
        if cusp.size:
            k, row = int(cusp[0]), int(corners[cusp[0]])
            x, y = np.asarray(self.points, dtype=np.float64)[row]
            raise PolylineError(
                f"({x:.6g}, {y:.6g}) is a cusp: the path turns by "
                f"{math.degrees(float(turn[k])):.3f} deg there, more than "
                f"{self.CUSP_TURN_DEG:g} deg (the road doubles back on itself)",
                row,
            )
        s = np.concatenate(([0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))))
        p.setflags(write=False)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "_s", s)
        object.__setattr__(self, "_heading", heading)

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(self._s[-1])

    @property
    def stations(self) -> FloatArray:
        """Station [m] of each waypoint."""
        return self._s

    @property
    def description(self) -> str:
        """``polyline of N waypoints (LENGTH m)``."""
        return f"polyline of {len(self._s):,} waypoints ({self.length:.6g} m)"

    def _index(self, s: ArrayLike) -> tuple[FloatArray, NDArray[np.intp]]:
        s = _normalize_stations(s, self.length, self.closed)
        i = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._heading) - 1)
        return s, i

    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """From :meth:`frame`: the heading of the piece containing each station, curvature 0
        (straight pieces: the curvature is concentrated at the waypoints), speed 1 (the
        station is the arc length)."""
        return self._pick(s, names)

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        s, i = self._index(s)
        h = self._heading[i]
        u = (s - self._s[i])[..., None]
        point = self.points[i] + u * np.stack((np.cos(h), np.sin(h)), axis=-1)
        return point, h, np.zeros(s.shape), np.ones(s.shape)

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``c, c', c''`` ``(..., 2)``: the piece's point, unit direction and zero."""
        point, h, _, _ = self.frame(s)
        d1 = np.stack((np.cos(h), np.sin(h)), axis=-1)
        return point, d1, np.zeros_like(d1)

    def breakpoints(self) -> FloatArray:
        """Stations [m] of the waypoints."""
        return self._s.copy()


# --- LaneCurve: an OpenDRIVE lane -----------------------------------------------------------


@dataclass(frozen=True)
class LaneCurve(CurveBase):
    """The centre line of one lane of an OpenDRIVE road, followed along its lane links.

    Parameters
    ----------
    road : utpp.roads.opendrive.Road
    lane_id : int or "reference"
        Id of the lane in the lane section containing the road station ``station``
        (0: the centre lane, on the reference line shifted by laneOffset; ``"reference"``:
        the reference line itself).
    closed : bool or None
        Loop or not; None detects it (end within 1 mm and 1 mrad of the start).
    station : float
        Road station [m] where ``lane_id`` names the lane (the ``s_start`` of a run); 0 by
        default.

    Attributes
    ----------
    chain : utpp.roads.opendrive.LaneChain
        The lane followed by its ``<link>`` predecessors and successors across the road's
        lane sections (:meth:`utpp.roads.opendrive.Road.lane_chain`), one lane id per section.

    Notes
    -----
    Stations: the curve station is ``u = s - start`` [m] on ``[0, length]``, with ``s`` the
    road's reference-line station, :attr:`start` the chain's ``s_start`` and :attr:`length`
    ``s_end - s_start``. A lane on the whole road has ``start = 0``, so ``u = s``; a lane that
    begins after ``s = 0`` (no predecessor) or ends before the road does (no successor) makes
    a curve that begins or ends there. ``u`` is not the lane's own arc length: :meth:`speed`
    gives ``|dc/du| = |dc/ds|``. A curve station in ``[b_k, b_k+1)`` between two
    :meth:`breakpoints` maps to a road station in the same record interval even where
    ``start + u`` rounds across its end, so one-sided limits (``b_k+1`` minus a few ulp) stay
    on their side.
    """

    road: OdrRoad
    lane_id: int = 0
    closed: bool | None = None
    station: float = 0.0
    chain: LaneChain = field(init=False, repr=False, compare=False)
    _breaks: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.road, OdrRoad):
            raise ValueError(f"LaneCurve.road must be an OpenDRIVE Road, got {self.road!r}")
        chain = self.road.lane_chain(self.lane_id, self.station)
        if not chain.length > 0.0:
            raise ValueError(f"road {self.road.id}: {chain} covers no stations")
        object.__setattr__(self, "chain", chain)
        road_breaks = self.road.lane_breakpoints(chain)  # road stations, both ends included
        local = road_breaks - chain.s_start
        local[0], local[-1] = 0.0, chain.s_end - chain.s_start
        object.__setattr__(self, "_breaks", (local, road_breaks))
        ends = np.array([chain.s_start, chain.s_end])
        self.road.lane_lateral_offset(ends, chain)
        if self.closed is None:
            x, y, h, _ = self.road.lane_center(ends, chain)
            closed = (
                math.hypot(x[1] - x[0], y[1] - y[0]) < 1e-3
                and abs(float(wrap_angle(h[1] - h[0]))) < 1e-3
            )
            object.__setattr__(self, "closed", bool(closed))

    @property
    def description(self) -> str:
        """``OpenDRIVE lane ... of road ID (...)``: the lane chain followed."""
        return f"OpenDRIVE {self.chain}"

    @property
    def start(self) -> float:
        """Road station [m] of curve station 0 (the chain's ``s_start``)."""
        return float(self.chain.s_start)

    @property
    def length(self) -> float:
        """Length of the station range [m]: ``s_end - s_start`` of the chain."""
        return float(self.chain.s_end - self.chain.s_start)

    def _road_stations(self, s: ArrayLike) -> FloatArray:
        """Road stations of curve stations ``s`` (wrapped or clipped to ``[0, length]``),
        each in the record interval of its curve station (class notes)."""
        u = _normalize_stations(s, self.length, bool(self.closed))
        if self.chain.s_start == 0.0:
            return u
        local, road = self._breaks
        k = np.clip(np.searchsorted(local, u, side="right") - 1, 0, len(local) - 2)
        below_next = np.nextafter(road[k + 1], -np.inf)
        return np.clip(
            road[k] + (u - local[k]), road[k], np.where(k + 2 < len(local), below_next, road[-1])
        )

    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """From :meth:`frame`: the lane centre line's point, heading, curvature (not the
        reference line's) and ``|dc/ds|``."""
        return self._pick(s, names)

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        x, y, heading, curvature, speed = self.road.lane_frame(self._road_stations(s), self.chain)
        return np.stack((x, y), axis=-1), heading, curvature, speed

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Centre line ``c`` and its exact first and second derivatives at stations ``s``.

        Returns
        -------
        point, d1, d2 : numpy.ndarray
            ``c(s)`` [m], ``dc/ds`` [1] and ``d2c/ds2`` [1/m], each of shape ``(..., 2)``:
            ``c' = A T + t' n``, ``c'' = (A' - sigma kappa t') T + (sigma kappa A + t'') n``
            with ``A = sigma (1 - t kappa)``, ``A' = -sigma (t' kappa + t kappa')`` (see
            :meth:`utpp.roads.opendrive.Road.lane_derivatives`), analytic. At a record start,
            the one-sided values of the record starting there, as :meth:`frame`.
        """
        return self.road.lane_derivatives(self._road_stations(s), self.chain)

    def breakpoints(self) -> FloatArray:
        """Sorted curve stations [m] in ``[0, length]``, both included, where a record that
        enters the centre line starts: planView geometry records, laneOffset records, lane
        sections, and the width records of every lane between the centre lane and this one
        (:meth:`utpp.roads.opendrive.Road.lane_breakpoints`; only geometry records for lane
        0). Between two consecutive breakpoints the centre line is analytic."""
        local = self._breaks[0]
        inner = local[(local > 0.0) & (local < self.length)]
        return np.unique(np.concatenate(([0.0], inner, [self.length])))


# --- Menger curvature -----------------------------------------------------------------------


def menger_curvature(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> FloatArray:
    """Signed Menger curvature [1/m] of the points ``a, b, c`` ``(..., 2)``.

    ``4 area / (|ab| |bc| |ca|)``, the inverse radius of the circle through the three points,
    positive when they turn left (counter-clockwise). Zero for collinear points.
    """
    a, b, c = (np.asarray(v, dtype=np.float64) for v in (a, b, c))
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[..., 0] * bc[..., 1] - ab[..., 1] * bc[..., 0]  # twice the signed area
    norms = np.hypot(*np.moveaxis(ab, -1, 0)) * np.hypot(*np.moveaxis(bc, -1, 0))
    norms = norms * np.hypot(*np.moveaxis(ca, -1, 0))
    return 2.0 * cross / norms


# --- CurveRoad: a curve as a Road -----------------------------------------------------------


@dataclass(frozen=True)
class CurveRoad:
    """Any :class:`Curve` as a :class:`utpp.roads.Road`, evaluated by the compiled road model.

    On construction the curve becomes a :class:`~utpp.kernels.road.RoadTable`
    (:func:`utpp.roads.table.curve_table`: piecewise quintic Hermite polynomials within
    :data:`utpp.roads.table.TOLERANCE` of the exact curve); every method below evaluates that
    table in compiled code. An open road is extended along its end tangents for the
    projection and the look-ahead (module docstring of :mod:`utpp.kernels.road`).

    Parameters
    ----------
    curve : Curve
    lookahead_point : {"exact", "osculating"}
        The look-ahead method (module docstring).
    waypoint_spacing : float
        Station spacing [m] of the waypoints of the osculating reduction. Polylines use their
        own waypoints.
    straight_curvature : float
        Below this Menger curvature [1/m] the osculating reduction uses a straight line.
    """

    curve: Curve
    lookahead_point: Literal["exact", "osculating"] = "exact"
    waypoint_spacing: float = 0.5
    straight_curvature: float = 1e-4
    table: RoadTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.curve, Curve):
            raise ValueError(f"CurveRoad.curve must be a Curve, got {self.curve!r}")
        if self.lookahead_point not in ("exact", "osculating"):
            raise ValueError(
                "CurveRoad.lookahead_point must be 'exact' or 'osculating', "
                f"got {self.lookahead_point!r}"
            )
        for name in ("waypoint_spacing", "straight_curvature"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CurveRoad.{name} must be a finite number > 0, got {value!r}")
        length = self.curve.length
        if isinstance(self.curve, Polyline):
            ws = self.curve.stations
        else:  # counted and refused before anything is allocated
            ws = np.linspace(0.0, length, check_samples(length, self.waypoint_spacing))
        if self.curve.closed:
            ws = ws[:-1]
        name = str(getattr(self.curve, "description", type(self.curve).__name__))
        if len(ws) > _MAX_WAYPOINTS:  # before they are evaluated
            if length / MAX_PIECE > MAX_PIECES:
                raise RoadTableError(name, f"{length:.6g} m in pieces of at most {MAX_PIECE:g} m")
            raise MapError(
                f"{name}: {len(ws):,} waypoints at waypoint_spacing = {self.waypoint_spacing:g} "
                f"m, more than {_MAX_WAYPOINTS:,} (make the spacing larger)"
            )
        wp = self.curve.point(ws)
        table = curve_table(
            self.curve, self.lookahead_point, (ws, wp), self.straight_curvature, name=name
        )
        object.__setattr__(self, "table", table)

    # -- geometry ---------------------------------------------------------------------------
    @property
    def length(self) -> float:
        """Length [m] of the station range."""
        return float(self.curve.length)

    @property
    def closed(self) -> bool:
        """Whether the road is a loop."""
        return bool(self.curve.closed)

    @property
    def waypoints(self) -> FloatArray:
        """Waypoints ``(N, 2)`` [m] of the osculating reduction."""
        return self.table.wp_xy

    def project(self, points: ArrayLike, hint: ArrayLike | None = None) -> FloatArray:
        """Station [m] of the nearest road point of each global point ``(..., 2)``.

        Searched locally from ``hint`` (for instance the station of the previous step), so
        its cost does not depend on the length of the road; without a hint, over the whole
        road. On an open road a point beyond an end projects onto the end tangent (a station
        below 0 or above :attr:`length`).
        """
        return project_points(self.table, points, hint)

    def _frames(self, points: ArrayLike, station: ArrayLike | None) -> FloatArray:
        return frames(self.table, self.project(points, station))

    def lateral_offset(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """Signed distance [m] from the road, positive left of the direction of travel."""
        x = np.asarray(points, dtype=np.float64)
        f = self._frames(x, station)
        return f[..., 2] * (x[..., 1] - f[..., 1]) - f[..., 3] * (x[..., 0] - f[..., 0])

    def nearest_point(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """The road point [m] nearest to each global point."""
        return self._frames(points, station)[..., :2]

    def heading_at(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """Road heading [rad] at the road point nearest to each point."""
        f = self._frames(points, station)
        return np.arctan2(f[..., 3], f[..., 2])

    def curvature_at(self, station: ArrayLike) -> FloatArray:
        """Road curvature [1/m] at stations [m] (0 on the end tangents of an open road)."""
        return frames(self.table, station)[..., 4]

    def with_offset(
        self, points: ArrayLike, offset: ArrayLike, station: ArrayLike | None = None
    ) -> FloatArray:
        """Move each point along the road normal to the signed lateral ``offset`` [m]."""
        f = self._frames(points, station)
        e = np.asarray(offset, dtype=np.float64)
        return np.stack((f[..., 0] - e * f[..., 3], f[..., 1] + e * f[..., 2]), axis=-1)

    def pose_at(
        self, station: float, lateral: float = 0.0, heading_error: float = 0.0
    ) -> FloatArray:
        """Rear-axle pose ``(3,)`` at ``station`` [m], ``lateral`` offset [m] (left positive)
        and ``heading_error`` [rad] relative to the road."""
        s = _normalize_stations(np.array([float(station)]), self.length, self.closed)
        p, h, _, _ = self.curve.frame(s)
        xy = p[0] + lateral * np.array([-math.sin(h[0]), math.cos(h[0])])
        return np.array([xy[0], xy[1], float(h[0]) + heading_error])

    def outline(self, bounds: tuple[float, float, float, float]) -> FloatArray:
        """The waypoints [m] (closed loops repeat the first at the end)."""
        wp = self.waypoints
        return np.vstack((wp, wp[:1])) if self.closed else wp

    # -- look-ahead -------------------------------------------------------------------------
    def lookahead(
        self, poses: ArrayLike, distance: ArrayLike, station: ArrayLike | None = None
    ) -> Lookahead:
        """Look-ahead point at ``distance`` [m] from the rear axle (module docstring).

        Parameters
        ----------
        poses : array_like, shape (..., 3)
            Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        distance : array_like
            ``d_l`` [m], > 0, broadcast against ``poses[..., 0]``.
        station : array_like, optional
            Station [m] where each pose's projection is searched from (broadcast).

        Returns
        -------
        Lookahead
            ``fallback`` where the road is farther than ``d_l`` (target: the nearest road
            point).
        """
        point, fallback = lookahead_points(self.table, poses, distance, station)
        return Lookahead(point, fallback)
