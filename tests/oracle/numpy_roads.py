"""NumPy oracle of the road look-ahead: the readable reference the compiled kernels are
tested against (``tests/test_compiled_oracle.py``).

This is utpp's former NumPy implementation of :class:`utpp.roads.curve.CurveRoad` (exact
and osculating look-ahead, projection) and of the closed-form line and circle look-ahead,
with the road-end semantics of the compiled model: an open road is extended along its end
tangent (for the look-ahead and the projection).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from utpp.frames import to_vehicle
from utpp.roads.base import Lookahead
from utpp.roads.circle import Circle
from utpp.roads.curve import Curve, Polyline
from utpp.roads.line import Line

FloatArray = NDArray[np.float64]


def line_lookahead(
    poses: ArrayLike,
    distance: ArrayLike,
    x0: ArrayLike,
    y0: ArrayLike,
    cos_heading: ArrayLike,
    sin_heading: ArrayLike,
) -> Lookahead:
    """Look-ahead points on lines given by arrays of parameters (see :meth:`Line.lookahead`).

    ``x0, y0`` [m] and the heading's cosine and sine broadcast against ``poses[..., 0]``, so
    one call handles a different line per pose (the osculating-line reduction of curved roads).
    """
    q = np.asarray(poses, dtype=np.float64)
    d = np.asarray(distance, dtype=np.float64)
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    dx, dy = x0 - q[..., 0], y0 - q[..., 1]
    px, py = c * dx + s * dy, -s * dx + c * dy
    ch, sh = cos_heading, sin_heading
    ux, uy = ch * c + sh * s, sh * c - ch * s
    offset = ux * py - uy * px  # signed distance of the road, left of the vehicle's u
    disc = d * d - offset * offset
    fallback = disc < 0.0
    root = np.sqrt(np.maximum(disc, 0.0))
    point = np.stack((-offset * uy + root * ux, offset * ux + root * uy), axis=-1)
    return Lookahead(point, np.broadcast_to(fallback, point.shape[:-1]))


def circle_lookahead(
    poses: ArrayLike,
    distance: ArrayLike,
    xc: ArrayLike,
    yc: ArrayLike,
    radius: ArrayLike,
    sense: ArrayLike,
) -> Lookahead:
    """Look-ahead points on circles given by arrays of parameters (see
    :meth:`Circle.lookahead`).

    Centre ``xc, yc`` [m], ``radius`` [m] and ``sense`` (+1 ccw, -1 cw) broadcast against
    ``poses[..., 0]``, so one call handles a different circle per pose (the osculating-circle
    reduction of curved roads).
    """
    q = np.asarray(poses, dtype=np.float64)
    d = np.asarray(distance, dtype=np.float64)
    cos_y, sin_y = np.cos(q[..., 2]), np.sin(q[..., 2])
    dx, dy = xc - q[..., 0], yc - q[..., 1]
    cx, cy = cos_y * dx + sin_y * dy, -sin_y * dx + cos_y * dy
    c = np.hypot(cx, cy)
    r = np.asarray(radius, dtype=np.float64)
    at_centre = c <= 1e-12 * r
    safe_c = np.where(at_centre, 1.0, c)
    ex = np.where(at_centre, -1.0, cx / safe_c)
    ey = np.where(at_centre, 0.0, cy / safe_c)
    a = (c * c + d * d - r * r) / (2.0 * safe_c)
    h2 = d * d - a * a
    fallback = (h2 < 0.0) | at_centre
    a = np.where(fallback, np.where(d > c + r, c + r, c - r), a)
    h = np.sqrt(np.where(fallback, 0.0, h2))
    s = sense
    point = np.stack((a * ex + s * h * ey, a * ey - s * h * ex), axis=-1)
    return Lookahead(point, np.broadcast_to(fallback, point.shape[:-1]))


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
        s = np.asarray(s, dtype=np.float64)
        return np.mod(s, self.length) if self.closed else s

    def _frame(self, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Point, unit tangent, curvature and speed at stations ``s``; an open road goes on
        along its end tangents beyond its ends."""
        s = np.asarray(s, dtype=np.float64)
        if self.closed:
            p, h, k, v = self.curve.frame(np.mod(s, self.length))
            return p, np.stack((np.cos(h), np.sin(h)), -1), k, v
        inside = np.clip(s, 0.0, self.length)
        p, h, k, v = self.curve.frame(inside)
        t = np.stack((np.cos(h), np.sin(h)), -1)
        beyond = s - inside
        p = p + (beyond * v)[..., None] * t
        k = np.where(beyond != 0.0, 0.0, k)
        return p, t, k, v

    def _point(self, s: FloatArray) -> FloatArray:
        return self._frame(s)[0]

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
        return self._point(self._station(points, station))

    def curvature_at(self, station: ArrayLike) -> FloatArray:
        """Signed curvature [1/m] at stations (the frame's ``k``; 0 beyond an open end)."""
        return self._frame(np.asarray(station, dtype=np.float64))[2]

    def heading_at(self, points: ArrayLike, station: ArrayLike | None = None) -> FloatArray:
        """Road heading [rad] at the road point nearest to each point."""
        t = self._frame(self._station(points, station))[1]
        return np.arctan2(t[..., 1], t[..., 0])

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
            r = self._point(s) - x[rows][extra]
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
            grid = raw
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
        target_s[todo] = best_s[todo]
        fallback[todo] = True
        rows = np.nonzero(np.isfinite(lo))[0]
        if rows.size:
            target_s[rows] = self._refine(lo[rows], hi[rows], x[rows], dd[rows])
        point = to_vehicle(self._point(target_s), flat)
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


class OracleLine(Line):
    """:class:`utpp.roads.Line` with the NumPy look-ahead."""

    def lookahead(self, poses, distance, station=None):
        return line_lookahead(
            poses, distance, self.x0, self.y0, math.cos(self.heading), math.sin(self.heading)
        )


class OracleCircle(Circle):
    """:class:`utpp.roads.Circle` with the NumPy look-ahead."""

    def lookahead(self, poses, distance, station=None):
        return circle_lookahead(poses, distance, self.xc, self.yc, self.radius, self.sense)


def oracle_road(road):
    """The oracle twin of a library road."""
    from utpp.roads.curve import CurveRoad as LibraryCurveRoad

    if isinstance(road, Line):
        return OracleLine(road.x0, road.y0, road.heading)
    if isinstance(road, Circle):
        return OracleCircle(road.xc, road.yc, road.radius, road.direction)
    if isinstance(road, LibraryCurveRoad):
        return CurveRoad(
            road.curve, road.lookahead_point, road.waypoint_spacing, road.straight_curvature
        )
    raise TypeError(road)
