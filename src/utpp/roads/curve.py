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
    multiplies any error inside the steering function by about 1e6, so the root is converged
    to the last bits, never to a loose tolerance.
``osculating``
    The paper's reduction (its introduction): waypoints of the road; the waypoint at the
    look-ahead distance ahead of the vehicle's nearest waypoint (found with a k-d tree); the
    Menger curvature of it and its two neighbours; the osculating circle through them (or a
    straight line where the curvature is below a threshold); then the closed-form circle or
    line look-ahead of eq. 40-42 and 24-26. The local model is built once per reference pose,
    so all sigma points of UTPP see the same circle, as in the paper's workflow.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from utpp.frames import to_vehicle, wrap_angle
from utpp.roads.base import Lookahead
from utpp.roads.circle import circle_lookahead
from utpp.roads.line import line_lookahead
from utpp.roads.segments import Segment

__all__ = [
    "Curve",
    "CurveRoad",
    "LaneCurve",
    "Path",
    "Polyline",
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


def _normalize_stations(s: ArrayLike, length: float, closed: bool) -> FloatArray:
    s = np.asarray(s, dtype=np.float64)
    return np.mod(s, length) if closed else np.clip(s, 0.0, length)


# --- Path: chained segments ---------------------------------------------------------------


@dataclass(frozen=True)
class Path:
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

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        p, h, k, v = self._evaluate(s, "point", "heading", "curvature", "speed")
        return p, h, k, v

    def point(self, s: ArrayLike) -> FloatArray:
        """Points ``(..., 2)`` [m] at stations ``s``."""
        return self._evaluate(s, "point")[0]

    def heading(self, s: ArrayLike) -> FloatArray:
        """Heading [rad] at stations ``s``."""
        return self._evaluate(s, "heading")[0]

    def curvature(self, s: ArrayLike) -> FloatArray:
        """Curvature [1/m] at stations ``s``."""
        return self._evaluate(s, "curvature")[0]

    def speed(self, s: ArrayLike) -> FloatArray:
        """``|dp/ds|``: 1, or the arc-length scale of inexact paramPoly3 records."""
        return self._evaluate(s, "speed")[0]


# --- Polyline: waypoints --------------------------------------------------------------------


@dataclass(frozen=True)
class Polyline:
    """Straight pieces through waypoints, parameterized by arc length.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Waypoints [m] in the order of travel; consecutive duplicates are dropped.
    closed : bool
        Whether the last waypoint joins the first (a loop, with no seam in the station).
    """

    points: FloatArray
    closed: bool = False
    _s: FloatArray = field(init=False, repr=False)
    _heading: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"Polyline.points must have shape (N, 2), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("Polyline.points must be finite")
        keep = np.concatenate(([True], np.any(np.diff(p, axis=0) != 0.0, axis=1)))
        p = p[keep]
        if self.closed and np.array_equal(p[0], p[-1]):
            p = p[:-1]
        if len(p) < 2:
            raise ValueError(f"Polyline.points needs at least 2 distinct waypoints, got {len(p)}")
        if self.closed:
            p = np.vstack((p, p[:1]))
        step = np.diff(p, axis=0)
        s = np.concatenate(([0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))))
        p.setflags(write=False)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "_s", s)
        object.__setattr__(self, "_heading", np.arctan2(step[:, 1], step[:, 0]))

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(self._s[-1])

    @property
    def stations(self) -> FloatArray:
        """Station [m] of each waypoint."""
        return self._s

    def _index(self, s: ArrayLike) -> tuple[FloatArray, NDArray[np.intp]]:
        s = _normalize_stations(s, self.length, self.closed)
        i = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._heading) - 1)
        return s, i

    def point(self, s: ArrayLike) -> FloatArray:
        """Points ``(..., 2)`` [m] at stations ``s``."""
        s, i = self._index(s)
        u = (s - self._s[i])[..., None]
        h = self._heading[i]
        return self.points[i] + u * np.stack((np.cos(h), np.sin(h)), axis=-1)

    def heading(self, s: ArrayLike) -> FloatArray:
        """Heading [rad] of the piece containing each station."""
        return self._heading[self._index(s)[1]]

    def curvature(self, s: ArrayLike) -> FloatArray:
        """0 [1/m]: straight pieces (the curvature is concentrated at the waypoints)."""
        return np.zeros(np.shape(s))

    def speed(self, s: ArrayLike) -> FloatArray:
        """1: the station is the arc length."""
        return np.ones(np.shape(s))

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        s, i = self._index(s)
        h = self._heading[i]
        u = (s - self._s[i])[..., None]
        point = self.points[i] + u * np.stack((np.cos(h), np.sin(h)), axis=-1)
        return point, h, np.zeros(s.shape), np.ones(s.shape)


# --- LaneCurve: an OpenDRIVE lane -----------------------------------------------------------


@dataclass(frozen=True)
class LaneCurve:
    """The centre line of lane ``lane_id`` of an OpenDRIVE road (0: the reference line).

    Parameters
    ----------
    road : utpp.roads.opendrive.Road
    lane_id : int
    closed : bool or None
        Loop or not; None detects it (end within 1 mm and 1 mrad of the start).

    Notes
    -----
    The station is the road's reference-line station ``s``, not the lane's own arc length;
    :meth:`speed` gives ``|dc/ds|``.
    """

    road: object
    lane_id: int = 0
    closed: bool | None = None

    def __post_init__(self) -> None:
        from utpp.roads.opendrive import Road as OdrRoad

        if not isinstance(self.road, OdrRoad):
            raise ValueError(f"LaneCurve.road must be an OpenDRIVE Road, got {self.road!r}")
        self.road.lane_lateral_offset(np.array([0.0, self.road.length]), self.lane_id)
        if self.closed is None:
            x, y, h, _ = self.road.lane_center(np.array([0.0, self.road.length]), self.lane_id)
            closed = (
                math.hypot(x[1] - x[0], y[1] - y[0]) < 1e-3
                and abs(float(wrap_angle(h[1] - h[0]))) < 1e-3
            )
            object.__setattr__(self, "closed", bool(closed))

    @property
    def length(self) -> float:
        """Road length [m] (the station range)."""
        return float(self.road.length)

    def _center(self, s: ArrayLike) -> tuple[FloatArray, ...]:
        s = _normalize_stations(s, self.length, bool(self.closed))
        return self.road.lane_center(s, self.lane_id)

    def point(self, s: ArrayLike) -> FloatArray:
        """Points ``(..., 2)`` [m] at stations ``s``."""
        x, y, _, _ = self._center(s)
        return np.stack((x, y), axis=-1)

    def heading(self, s: ArrayLike) -> FloatArray:
        """Heading [rad] of the lane centre line."""
        return self._center(s)[2]

    def curvature(self, s: ArrayLike) -> FloatArray:
        """Curvature [1/m] of the lane centre line (not the reference line's)."""
        return self._center(s)[3]

    def speed(self, s: ArrayLike) -> FloatArray:
        """``|dc/ds|`` [1]."""
        return self.frame(s)[3]

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed`` at stations ``s``."""
        s = _normalize_stations(s, self.length, bool(self.closed))
        x, y, heading, curvature, speed = self.road.lane_frame(s, self.lane_id)
        return np.stack((x, y), axis=-1), heading, curvature, speed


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

_NEWTON_PROJECTION_ITERATIONS = 12
_MARCH_CHUNK = 16  # look-ahead march steps per chunk, each d_l / 8 long
_MARCH_CHUNKS = 4  # up to 8 d_l of road ahead of the projection


@dataclass(frozen=True)
class CurveRoad:
    """Any :class:`Curve` as a :class:`utpp.roads.Road`.

    Parameters
    ----------
    curve : Curve
    lookahead_point : {"exact", "osculating"}
        The look-ahead method (module docstring).
    waypoint_spacing : float
        Station spacing [m] of the waypoints: the k-d tree of the first projection and the
        points of the osculating reduction. Polylines use their own waypoints.
    straight_curvature : float
        Below this Menger curvature [1/m] the osculating reduction uses a straight line.
    """

    curve: Curve
    lookahead_point: Literal["exact", "osculating"] = "exact"
    waypoint_spacing: float = 0.5
    straight_curvature: float = 1e-4
    _ws: FloatArray = field(init=False, repr=False)
    _wp: FloatArray = field(init=False, repr=False)
    _tree: cKDTree = field(init=False, repr=False)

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
        else:
            n = max(3, math.ceil(length / self.waypoint_spacing) + 1)
            ws = np.linspace(0.0, length, n)
        if self.curve.closed:
            ws = ws[:-1]
        wp = self.curve.point(ws)
        object.__setattr__(self, "_ws", ws)
        object.__setattr__(self, "_wp", wp)
        object.__setattr__(self, "_tree", cKDTree(wp))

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
        """Waypoints ``(N, 2)`` [m] (k-d tree and osculating reduction)."""
        return self._wp

    def _wrap(self, s: FloatArray) -> FloatArray:
        return _normalize_stations(s, self.length, self.closed)

    def _frame(self, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Point, unit tangent, curvature and speed at stations ``s``."""
        p, h, k, v = self.curve.frame(s)
        return p, np.stack((np.cos(h), np.sin(h)), -1), k, v

    def project(self, points: ArrayLike, hint: ArrayLike | None = None) -> FloatArray:
        """Station [m] of the nearest road point of each global point ``(..., 2)``.

        The first fix is the nearest waypoint (k-d tree); with ``hint`` (for instance the
        station of the previous step) the search starts there instead, so its cost does not
        depend on the number of waypoints. Newton iterations on ``(p(s) - x) . T(s) = 0``
        then refine the station, each step bounded by four waypoint spacings. On a polyline
        the foot point on the current piece is reached in one step; in the cone outside a
        convex waypoint the iteration ends next to the waypoint.
        """
        x = np.asarray(points, dtype=np.float64)
        shape = x.shape[:-1]
        flat = x.reshape(-1, 2)
        if hint is None:
            _, index = self._tree.query(flat)
            s = self._ws[index].astype(np.float64)
        else:
            s = np.broadcast_to(np.asarray(hint, dtype=np.float64), shape).reshape(-1).copy()
        bound = 4.0 * self.waypoint_spacing
        for _ in range(_NEWTON_PROJECTION_ITERATIONS):
            p, t, kappa, speed = self._frame(s)
            r = p - flat
            g = np.sum(r * t, axis=-1)
            along_normal = r[:, 1] * t[:, 0] - r[:, 0] * t[:, 1]
            slope = speed * (1.0 + kappa * along_normal)
            slope = np.where(slope > 1e-6, slope, 1.0)
            step = np.clip(-g / slope, -bound, bound)
            s = self._wrap(s + step)
            if np.all(np.abs(step) <= 1e-12):
                break
        return s.reshape(shape)

    def _station(self, points: ArrayLike, station: ArrayLike | None) -> FloatArray:
        return self.project(points, hint=station)

    def lateral_offset(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """Signed distance [m] from the road, positive left of the direction of travel."""
        x = np.asarray(points, dtype=np.float64)
        p, t, _, _ = self._frame(self._station(x, station))
        r = x - p
        return t[..., 0] * r[..., 1] - t[..., 1] * r[..., 0]

    def nearest_point(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """The road point [m] nearest to each global point."""
        return self.curve.point(self._station(points, station))

    def heading_at(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """Road heading [rad] at the road point nearest to each point."""
        return self.curve.heading(self._station(points, station))

    def with_offset(
        self, points: ArrayLike, offset: ArrayLike, station: ArrayLike | None = None
    ) -> FloatArray:
        """Move each point along the road normal to the signed lateral ``offset`` [m]."""
        p, t, _, _ = self._frame(self._station(points, station))
        e = np.asarray(offset, dtype=np.float64)[..., None]
        return p + e * np.stack((-t[..., 1], t[..., 0]), axis=-1)

    def pose_at(
        self, station: float, lateral: float = 0.0, heading_error: float = 0.0
    ) -> FloatArray:
        """Rear-axle pose ``(3,)`` at ``station`` [m], ``lateral`` offset [m] (left positive)
        and ``heading_error`` [rad] relative to the road."""
        s = self._wrap(np.array([float(station)]))
        p, t, _, _ = self._frame(s)
        h = self.curve.heading(s)
        xy = p[0] + lateral * np.array([-t[0, 1], t[0, 0]])
        return np.array([xy[0], xy[1], float(h[0]) + heading_error])

    def outline(self, bounds: tuple[float, float, float, float]) -> FloatArray:
        """The waypoints [m] (closed loops repeat the first at the end)."""
        return np.vstack((self._wp, self._wp[:1])) if self.closed else self._wp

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
            Station [m] of a reference pose per pose (broadcast): the exact method starts each
            pose's projection there; the osculating method builds its local circle there.

        Returns
        -------
        Lookahead
            ``fallback`` where the look-ahead circle does not meet the road ahead: the road
            farther than ``d_l`` (target: the nearest road point) or the end of an open road
            within ``d_l`` (target: the road point ahead whose distance is closest to ``d_l``).
        """
        q = np.asarray(poses, dtype=np.float64)
        d = np.broadcast_to(np.asarray(distance, dtype=np.float64), q.shape[:-1])
        if self.lookahead_point == "osculating":
            return self._osculating(q, d, station)
        return self._exact(q, d, station)

    def _exact(self, q: FloatArray, d: FloatArray, station: ArrayLike | None) -> Lookahead:
        shape = q.shape[:-1]
        flat = q.reshape(-1, 3)
        x = flat[:, :2]
        dd = d.reshape(-1)
        hint = None if station is None else np.broadcast_to(station, shape).reshape(-1)
        s0 = self.project(x, hint=hint)

        def excess(s: FloatArray, rows: NDArray[np.intp]) -> FloatArray:
            """``|p(s) - x|^2 - d^2`` for stations ``(rows,)`` or ``(rows, k)``."""
            extra = (slice(None),) + (None,) * (s.ndim - 1)
            r = self.curve.point(s) - x[rows][extra]
            return np.sum(r * r, axis=-1) - dd[rows][extra] ** 2

        n = len(flat)
        target_s = s0.copy()
        fallback = np.zeros(n, dtype=bool)
        far = excess(s0, np.arange(n)) >= 0.0  # the road is farther than d_l
        fallback |= far
        lo = np.full(n, np.nan)
        hi = np.full(n, np.nan)
        best_s, best_gap = s0.copy(), np.full(n, np.inf)
        todo = np.nonzero(~far)[0]
        delta = dd / 8.0
        for chunk in range(_MARCH_CHUNKS):
            if todo.size == 0:
                break
            j = np.arange(chunk * _MARCH_CHUNK, (chunk + 1) * _MARCH_CHUNK + 1)
            raw = s0[todo, None] + delta[todo, None] * j
            grid = raw if self.closed else np.clip(raw, 0.0, self.length)
            h = excess(grid, todo)
            gap = np.abs(h)
            k = np.argmin(gap, axis=1)
            better = gap[np.arange(todo.size), k] < best_gap[todo]
            best_gap[todo[better]] = gap[better, k[better]]
            best_s[todo[better]] = grid[better, k[better]]
            crossed = (h[:, :-1] < 0.0) & (h[:, 1:] >= 0.0)
            found = crossed.any(axis=1)
            first = np.argmax(crossed, axis=1)
            rows = todo[found]
            lo[rows] = raw[found, first[found]]
            hi[rows] = raw[found, first[found] + 1]
            todo = todo[~found]
        # No crossing ahead. On an open road that ends within the march, the end itself: the
        # road point ahead whose distance is closest to d_l (the distance grows towards it),
        # and a smooth function of the pose, which the UT's finite differences need. Else the
        # road point examined whose distance is closest to d_l.
        reaches_end = np.zeros(todo.size, dtype=bool)
        if not self.closed:
            span = _MARCH_CHUNKS * _MARCH_CHUNK * delta[todo]
            reaches_end = s0[todo] + span >= self.length
        target_s[todo] = np.where(reaches_end, self.length, best_s[todo])
        fallback[todo] = True
        rows = np.nonzero(np.isfinite(lo))[0]
        if rows.size:
            target_s[rows] = self._refine(lo[rows], hi[rows], x[rows], dd[rows])
        point = to_vehicle(self.curve.point(self._wrap(target_s)), flat)
        return Lookahead(point.reshape(*shape, 2), fallback.reshape(shape))

    def _refine(self, a: FloatArray, b: FloatArray, x: FloatArray, d: FloatArray) -> FloatArray:
        """Root of ``h(s) = |p(s) - x|^2 - d^2`` in ``[a, b]`` (``h(a) < 0 <= h(b)``).

        Newton steps safeguarded by bisection ("rtsafe", Press et al., Numerical Recipes,
        section 9.4): a Newton step that leaves the bracket or does not halve the previous step
        is replaced by bisection, so the iteration converges even across the millimetre-sized
        joints of real road files. Converged when the step is below 4 ulp of the station.
        """
        s = 0.5 * (a + b)
        step_old = b - a
        step = step_old.copy()
        active = np.ones(len(s), dtype=bool)
        for _ in range(200):
            idx = np.nonzero(active)[0]
            if idx.size == 0:
                break
            si = s[idx]
            p, t, _, speed = self._frame(self._wrap(si))
            r = p - x[idx]
            h = np.sum(r * r, axis=-1) - d[idx] ** 2
            slope = 2.0 * np.sum(r * t, axis=-1) * speed
            neg = h < 0.0
            a[idx] = np.where(neg, si, a[idx])
            b[idx] = np.where(neg, b[idx], si)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = h / slope
            target = si - newton
            bisect = ~(np.isfinite(target) & (target > a[idx]) & (target < b[idx]))
            bisect |= np.abs(2.0 * newton) > np.abs(step_old[idx])
            tol = 4.0 * np.finfo(float).eps * np.maximum(np.abs(si), 1.0)
            converged = np.isfinite(newton) & (np.abs(newton) <= tol)  # at rounding level
            bisect &= ~converged
            half = 0.5 * (b[idx] - a[idx])
            new_step = np.where(bisect, si - (a[idx] + half), newton)
            step_old[idx] = step[idx]
            step[idx] = new_step
            s[idx] = np.where(h == 0.0, si, si - new_step)
            done = converged | (np.abs(new_step) <= tol) | (h == 0.0) | (2.0 * half <= tol)
            active[idx[done]] = False
        return s

    def _waypoint_near(self, station: FloatArray) -> NDArray[np.intp]:
        """Index of the waypoint nearest to each station (interior ones on open roads)."""
        ws, n = self._ws, len(self._ws)
        if self.closed:
            st = np.mod(station, self.length)
            ext = np.append(ws, self.length)
            j = np.clip(np.searchsorted(ext, st), 1, n)
            nearer_prev = st - ext[j - 1] <= ext[j] - st
            return np.where(nearer_prev, j - 1, j) % n
        st = np.clip(station, 0.0, self.length)
        j = np.clip(np.searchsorted(ws, st), 1, n - 1)
        nearer_prev = st - ws[j - 1] <= ws[j] - st
        return np.clip(np.where(nearer_prev, j - 1, j), 1, n - 2)

    def _osculating(self, q: FloatArray, d: FloatArray, station: ArrayLike | None) -> Lookahead:
        shape = q.shape[:-1]
        if station is None:
            anchor = self.project(q[..., :2])
        else:
            anchor = np.broadcast_to(np.asarray(station, dtype=np.float64), shape)
        i = self._waypoint_near(anchor + d)  # the waypoint near the look-ahead distance
        n = len(self._ws)
        a, b, c = self._wp[(i - 1) % n], self._wp[i], self._wp[(i + 1) % n]
        kappa = menger_curvature(a, b, c)
        straight = np.abs(kappa) < self.straight_curvature
        # straight: the line through b along the chord a -> c (eq. 24-26)
        chord = c - a
        norm = np.hypot(chord[..., 0], chord[..., 1])
        line = line_lookahead(
            q, d, b[..., 0], b[..., 1], chord[..., 0] / norm, chord[..., 1] / norm
        )
        # curved: the circle through a, b, c (eq. 40-42), its centre computed relative to b
        u, v = a - b, c - b
        den = 2.0 * (u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
        den = np.where(straight, 1.0, den)
        uu, vv = np.sum(u * u, axis=-1), np.sum(v * v, axis=-1)
        cx = (v[..., 1] * uu - u[..., 1] * vv) / den
        cy = (u[..., 0] * vv - v[..., 0] * uu) / den
        circle = circle_lookahead(
            q,
            d,
            b[..., 0] + cx,
            b[..., 1] + cy,
            np.where(straight, 1.0, np.hypot(cx, cy)),
            np.where(kappa > 0.0, 1.0, -1.0),
        )
        point = np.where(straight[..., None], line.point, circle.point)
        fallback = np.where(straight, line.fallback, circle.fallback)
        return Lookahead(point, fallback)
