"""Roads as data for compiled code: one table, the kernels that evaluate it.

A :class:`RoadTable` is what every compiled loop, :class:`utpp.Tracker` and the public road
objects share. It holds one of three kinds (:class:`utpp.kernels.codes.RoadKind`):

``LINE``
    ``geo = (x0, y0, cos h, sin h)``: the paper's straight road, closed-form look-ahead
    (eq. 24-26 without the slope form).
``CIRCLE``
    ``geo = (xc, yc, R, sense)``: the paper's circle, closed-form look-ahead (eq. 40-42
    without inverse trigonometry).
``CURVE``
    Any other centre line (chained planView segments, waypoint polylines, OpenDRIVE lane
    centre lines): piecewise quintic Hermite polynomials in the curve station ``s``, built
    once from the exact geometry (:mod:`utpp.roads.table`), which stores the position, first
    and second derivative of the exact curve at every knot. Knots sit at every record boundary
    of the source geometry (where it may have a gap or a kink) and subdivide each analytic
    piece until the polynomial is within a stated tolerance of the exact curve. Pieces that
    join with a jump of position or tangent are separated into *smooth spans*
    (``span_lo``/``span_hi`` per piece).

Road semantics shared by every kernel
-------------------------------------
* The station of a pose is the station of its nearest road point, searched locally from a
  hint (the previous step's station), so the cost of a step does not depend on the length of
  the road (piece lookup by bisection: ``log2`` of the piece count, about 20 comparisons
  for a million pieces).
* An open road is extended beyond its ends along its end tangents, for the look-ahead and
  the projection, like Nav2's regulated pure pursuit and Autoware's pure pursuit do; a run
  still ends at the end (station >= length). The look-ahead circle therefore always meets
  an open road ahead and the steering stays continuous up to the last step.
* The look-ahead point is the first intersection of the look-ahead circle with the road
  ahead of the pose's station, solved to rounding (safeguarded Newton, "rtsafe"); where the
  road is farther than ``d_l`` the target is the nearest road point (the documented
  fallback, continuous at tangency).
* A *local model* (:func:`local_model`) is chosen once per mean pose: the line, the circle,
  the osculating line or circle of the paper's reduction, or, for exact look-ahead on a
  curve, the smooth span that holds the mean pose's target, extended polynomially beyond
  its ends; together with the branch (intersection or fallback) taken at the mean. Every
  sigma point (and band edge) is evaluated on that one model, so a kink or gap of the road
  between sigma points cannot turn the unscented transform's 1e5-times weights into a
  1e5-times extrapolation. Where the road is smooth the model *is* the road: the paper's
  behaviour is unchanged.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from utpp.kernels.angles import floor_mod
from utpp.kernels.codes import LookaheadPoint, RoadKind
from utpp.kernels.jit import KERNEL

__all__ = [
    "CircleTable",
    "CurveTable",
    "LineTable",
    "RoadTable",
    "curve_eval",
    "frame_at",
    "frame_target",
    "local_frame",
    "local_model",
    "model_target",
    "plain_target",
    "project",
]

# model kinds (the first entry of a local model, see local_model)
M_LINE, M_CIRCLE, M_SPAN = 0.0, 1.0, 2.0

_MARCH_STEPS = 64  # look-ahead march: d_l / 8 per step, up to 8 d_l ahead of the station
_EPS = 2.220446049250313e-16


class RoadTable(NamedTuple):
    """A road as one flat float64 array and a few scalars (see the module docstring).

    One array, not one per field: every compiled call that takes the table then costs one
    reference-count update instead of a dozen (numba counts references of the arrays passed
    to functions it does not inline).

    Attributes
    ----------
    kind : int
        A :class:`~utpp.kernels.codes.RoadKind` value: LINE, CIRCLE or CURVE.
    closed : bool
        Whether the road is a loop (its station wraps at ``length``).
    length : float
        Station range [m] (``inf`` for a line; ``2 pi R`` for a circle).
    mode : int
        Look-ahead method on curves, a :class:`~utpp.kernels.codes.LookaheadPoint` value:
        EXACT or OSCULATING.
    straight : float
        Menger curvature [1/m] below which the osculating reduction uses a line.
    error : float
        Largest distance [m] of the polynomials from the exact curve found when building
        the table (0 for lines and circles).
    speed_max : float
        An upper bound of ``|dc/ds|`` (arc length per metre of station).
    n, m : int
        Number of pieces and of waypoints.
    o_knots, o_coef, o_inv_h, o_arc, o_span_lo, o_span_hi, o_wp_s, o_wp_xy : int
        Offsets into ``data`` of: the piece boundaries ``(n + 1,)`` [m] (ascending, from 0 to
        ``length``); the quintic coefficients ``(n, 12)`` of x (0-5) and y (6-11) [m] in
        ``t = (s - knot_i) / h_i``; ``1 / h_i`` [1/m]; an upper bound of each piece's arc
        length [m] (for the local projection search); the first and last piece of the smooth
        span holding each piece; the waypoint stations ``(m,)`` [m] and points ``(m, 2)`` [m]
        of the osculating reduction.
    data : ndarray
        ``geo`` (4 values: a line's ``(x0, y0, cos h, sin h)`` or a circle's
        ``(xc, yc, R, sense)``) followed by the arrays above.
    """

    kind: int
    closed: bool
    length: float
    mode: int
    straight: float
    error: float
    speed_max: float
    n: int
    m: int
    o_knots: int
    o_coef: int
    o_inv_h: int
    o_arc: int
    o_span_lo: int
    o_span_hi: int
    o_wp_s: int
    o_wp_xy: int
    data: np.ndarray

    # Python-side views (for building and testing; compiled code indexes ``data``)
    @property
    def geo(self) -> np.ndarray:
        return self.data[:4]

    @property
    def knots(self) -> np.ndarray:
        return self.data[self.o_knots : self.o_knots + self.n + 1]

    @property
    def coef(self) -> np.ndarray:
        return self.data[self.o_coef : self.o_coef + 12 * self.n].reshape(self.n, 12)

    @property
    def inv_h(self) -> np.ndarray:
        return self.data[self.o_inv_h : self.o_inv_h + self.n]

    @property
    def span_lo(self) -> np.ndarray:
        return self.data[self.o_span_lo : self.o_span_lo + self.n].astype(np.int64)

    @property
    def span_hi(self) -> np.ndarray:
        return self.data[self.o_span_hi : self.o_span_hi + self.n].astype(np.int64)

    @property
    def wp_s(self) -> np.ndarray:
        return self.data[self.o_wp_s : self.o_wp_s + self.m]

    @property
    def wp_xy(self) -> np.ndarray:
        return self.data[self.o_wp_xy : self.o_wp_xy + 2 * self.m].reshape(self.m, 2)


class LineTable(RoadTable):
    """The :class:`RoadTable` of a line (kind LINE)."""

    __slots__ = ()


class CircleTable(RoadTable):
    """The :class:`RoadTable` of a circle (kind CIRCLE)."""

    __slots__ = ()


class CurveTable(RoadTable):
    """The :class:`RoadTable` of any other centre line (kind CURVE)."""

    __slots__ = ()


TABLE_CLASSES: dict[int, type[RoadTable]] = {
    RoadKind.LINE: LineTable,
    RoadKind.CIRCLE: CircleTable,
    RoadKind.CURVE: CurveTable,
}
"""The table class of each road kind. A kind is a class, not only a value, so that numba
compiles every function of a table for the table's kind alone (a type of its own: the other
kinds' branches are neither typed nor compiled), which cuts the first compile of a case to
what that case runs; the few functions that branch on the kind resolve it when compiled
(:func:`_for_kind`)."""


_OVERLOAD: Any = KERNEL  # numba's overload() types its options without _nrt


def _for_kind(tab: Any, line: Any, circle: Any, curve: Any) -> Any:
    """The implementation among ``line``, ``circle`` and ``curve`` (compiled functions) for
    the numba type ``tab`` of a table, for an ``overload``: its Python function, compiled
    by numba in its caller."""
    cls: Any = getattr(tab, "instance_class", None)
    impl = {LineTable: line, CircleTable: circle, CurveTable: curve}.get(cls)
    if impl is None:
        raise TypeError(
            f"a road table of compiled code must be a LineTable, CircleTable or CurveTable "
            f"(made by pack_table), got {tab}"
        )
    return impl.py_func


def pack_table(
    kind: int,
    closed: bool,
    length: float,
    mode: int,
    straight: float,
    error: float,
    speed_max: float,
    geo: np.ndarray,
    knots: np.ndarray,
    coef: np.ndarray,
    inv_h: np.ndarray,
    arc: np.ndarray,
    span_lo: np.ndarray,
    span_hi: np.ndarray,
    wp_s: np.ndarray,
    wp_xy: np.ndarray,
) -> RoadTable:
    """Lay the arrays of a road out in one :class:`RoadTable` of the class of its ``kind``
    (:data:`TABLE_CLASSES`)."""
    parts = [geo, knots, coef.reshape(-1), inv_h, arc, span_lo, span_hi, wp_s, wp_xy.reshape(-1)]
    parts = [np.asarray(p, dtype=np.float64).reshape(-1) for p in parts]
    offsets = np.concatenate(([0], np.cumsum([p.size for p in parts])))
    data = np.concatenate(parts)
    o_knots, o_coef, o_inv_h, o_arc, o_lo, o_hi, o_wp_s, o_wp_xy = (int(v) for v in offsets[1:-1])
    return TABLE_CLASSES[int(kind)](
        int(kind), bool(closed), float(length), int(mode), float(straight), float(error),
        float(speed_max), len(inv_h), len(wp_s),
        o_knots, o_coef, o_inv_h, o_arc, o_lo, o_hi, o_wp_s, o_wp_xy, data,
    )  # fmt: skip


# ------------------------------------------------------------------------- pieces


@njit(**KERNEL, inline="always")
def _knot(tab, i):
    return tab.data[tab.o_knots + i]


@njit(**KERNEL, inline="always")
def piece_of(tab, s):
    """Index of the piece holding station ``s`` (clamped to the first and last piece): the
    last knot at or below ``s``. The knots are nearly uniform (pieces of at most
    ``MAX_PIECE``), so a guess by interpolation and a short walk find it; bisection only
    where the walk is long."""
    n = tab.n
    if s < _knot(tab, 1):
        return 0
    if s >= _knot(tab, n - 1):
        return n - 1
    i = int(s / tab.length * n)
    i = min(max(i, 1), n - 2)
    for _ in range(8):
        if s < _knot(tab, i):
            i -= 1
        elif s >= _knot(tab, i + 1):
            i += 1
        else:
            return i
    lo, hi = 0, n - 1
    while hi - lo > 1:  # knot[lo] <= s < knot[hi]
        mid = (lo + hi) // 2
        if _knot(tab, mid) <= s:
            lo = mid
        else:
            hi = mid
    return lo


@njit(**KERNEL, inline="always")
def piece_eval(tab, i, u):
    """Point, first and second derivative (d/ds) of piece ``i`` at ``u = s - knots[i]``.

    ``u`` may lie outside ``[0, h_i]``: the polynomial is then extrapolated.
    """
    d = tab.data
    ih = d[tab.o_inv_h + i]
    t = u * ih
    b = tab.o_coef + 12 * i
    c0, c1, c2, c3, c4, c5 = d[b], d[b + 1], d[b + 2], d[b + 3], d[b + 4], d[b + 5]
    e0, e1, e2, e3, e4, e5 = d[b + 6], d[b + 7], d[b + 8], d[b + 9], d[b + 10], d[b + 11]
    x = ((((c5 * t + c4) * t + c3) * t + c2) * t + c1) * t + c0
    dx = (((5.0 * c5 * t + 4.0 * c4) * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
    ddx = ((20.0 * c5 * t + 12.0 * c4) * t + 6.0 * c3) * t + 2.0 * c2
    y = ((((e5 * t + e4) * t + e3) * t + e2) * t + e1) * t + e0
    dy = (((5.0 * e5 * t + 4.0 * e4) * t + 3.0 * e3) * t + 2.0 * e2) * t + e1
    ddy = ((20.0 * e5 * t + 12.0 * e4) * t + 6.0 * e3) * t + 2.0 * e2
    return x, y, dx * ih, dy * ih, ddx * ih * ih, ddy * ih * ih


@njit(**KERNEL)
def _end_extension(tab, s, at_end):
    """The tangent line beyond the end (``at_end``) or before the start of an open curve."""
    n = tab.n
    if at_end:
        i = n - 1
        s_edge = _knot(tab, n)
    else:
        i = 0
        s_edge = _knot(tab, 0)
    x, y, dx, dy, _, _ = piece_eval(tab, i, s_edge - _knot(tab, i))
    u = s - s_edge
    return x + u * dx, y + u * dy, dx, dy, 0.0, 0.0


@njit(**KERNEL)
def curve_eval(tab, s):
    """``x, y, x', y', x'', y''`` of a CURVE at station ``s`` [m] (wrapped on loops,
    extended along the end tangents of open roads)."""
    length = tab.length
    if tab.closed:
        s = floor_mod(s, length)
    elif s > length:
        return _end_extension(tab, s, True)
    elif s < 0.0:
        return _end_extension(tab, s, False)
    i = piece_of(tab, s)
    return piece_eval(tab, i, s - _knot(tab, i))


@njit(**KERNEL)
def span_eval(tab, s, lo, hi):
    """Like :func:`curve_eval`, on the smooth span of pieces ``lo..hi`` only: beyond the span
    the span's end polynomial is extrapolated (or, at the ends of an open road, its tangent
    line). ``s`` is not wrapped: on a loop it is unwrapped around the span."""
    n = tab.n
    if s > _knot(tab, hi + 1):
        if hi == n - 1 and not tab.closed:
            return _end_extension(tab, s, True)
        return piece_eval(tab, hi, s - _knot(tab, hi))
    if s < _knot(tab, lo):
        if lo == 0 and not tab.closed:
            return _end_extension(tab, s, False)
        return piece_eval(tab, lo, s - _knot(tab, lo))
    i = piece_of(tab, s)
    if i < lo:
        i = lo
    elif i > hi:
        i = hi
    return piece_eval(tab, i, s - _knot(tab, i))


# ------------------------------------------------------------------------- road frame


@njit(**KERNEL)
def wrap_station(tab, s):
    """``s`` wrapped into ``[0, length)`` on loops, unchanged otherwise."""
    if tab.closed:
        return floor_mod(s, tab.length)
    return s


@njit(**KERNEL, inline="always")
def _line_frame(tab, s):
    g = tab.data
    return g[0] + s * g[2], g[1] + s * g[3], g[2], g[3], 0.0


@njit(**KERNEL, inline="always")
def _circle_frame(tab, s):
    g = tab.data
    r, sense = g[2], g[3]
    a = sense * (s / r)
    ux, uy = math.cos(a), math.sin(a)
    return g[0] + r * ux, g[1] + r * uy, -sense * uy, sense * ux, sense / r


@njit(**KERNEL, inline="always")
def _curve_frame(tab, s):
    x, y, dx, dy, ddx, ddy = curve_eval(tab, s)
    v = math.sqrt(dx * dx + dy * dy)
    return x, y, dx / v, dy / v, (dx * ddy - dy * ddx) / (v * v * v)


def _frame_for(tab, s):
    """:func:`frame_at` of the table's kind (compiled code only)."""
    raise TypeError("_frame_for is resolved by numba")


@overload(_frame_for, jit_options=_OVERLOAD)
def _frame_overload(tab, s):
    return _for_kind(tab, _line_frame, _circle_frame, _curve_frame)


@njit(**KERNEL, inline="always")
def frame_at(tab, s):
    """Road point, unit tangent and curvature at station ``s``: ``x, y, tx, ty, kappa``."""
    return _frame_for(tab, s)


@njit(**KERNEL, inline="always")
def lateral_at(tab, x, y, s):
    """Signed lateral offset [m] of ``(x, y)`` from the road point at station ``s`` (left
    positive), and the road heading [rad] there."""
    px, py, tx, ty, _ = frame_at(tab, s)
    return tx * (y - py) - ty * (x - px), math.atan2(ty, tx)


# ------------------------------------------------------------------------- projection


@njit(**KERNEL, inline="always")
def _foot_step(x, y, px, py, dx, dy, ddx, ddy):
    """Newton step towards the foot point of ``(x, y)`` on a curve with point, first and
    second derivative ``p, d, dd``: the root of ``g = (p - x) . d``, ``g' = |d|^2 +
    (p - x) . dd`` (Gauss-Newton's ``|d|^2`` where that is not positive)."""
    rx, ry = px - x, py - y
    g = rx * dx + ry * dy
    dg = dx * dx + dy * dy + rx * ddx + ry * ddy
    if dg <= 0.0:
        dg = dx * dx + dy * dy
    return -g / dg


@njit(**KERNEL)
def _piece_foot(tab, i, x, y):
    """Nearest point of piece ``i`` (within the piece) to ``(x, y)``: ``(u, distance^2)``."""
    h = 1.0 / tab.data[tab.o_inv_h + i]
    # the piece's end points: its polynomials at t = 0 and t = 1 (Horner's sums, in order)
    c = tab.data
    b = tab.o_coef + 12 * i
    x0, y0 = c[b], c[b + 6]
    x1 = ((((c[b + 5] + c[b + 4]) + c[b + 3]) + c[b + 2]) + c[b + 1]) + c[b]
    y1 = ((((c[b + 11] + c[b + 10]) + c[b + 9]) + c[b + 8]) + c[b + 7]) + c[b + 6]
    cx, cy = x1 - x0, y1 - y0
    cc = cx * cx + cy * cy
    t = 0.0 if cc == 0.0 else ((x - x0) * cx + (y - y0) * cy) / cc
    u = min(max(t, 0.0), 1.0) * h
    for _ in range(30):
        px, py, dx, dy, ddx, ddy = piece_eval(tab, i, u)
        step = _foot_step(x, y, px, py, dx, dy, ddx, ddy)
        new = min(max(u + step, 0.0), h)
        if abs(new - u) <= 4.0 * _EPS * (h + abs(_knot(tab, i)) + abs(x) + abs(y)):
            u = new
            break
        u = new
    px, py, _, _, _, _ = piece_eval(tab, i, u)
    best_u, best = u, (px - x) ** 2 + (py - y) ** 2
    for ue, xe, ye in ((0.0, x0, y0), (h, x1, y1)):
        de = (xe - x) ** 2 + (ye - y) ** 2
        if de < best:
            best_u, best = ue, de
    return best_u, best


@njit(**KERNEL, inline="always")
def _lower_bound(tab, i, x, y):
    """A lower bound of the distance from ``(x, y)`` to piece ``i``: to the piece's bounding
    circle (centre and radius stored in the table)."""
    b = tab.o_arc + 3 * i
    d = tab.data
    ex, ey = d[b] - x, d[b + 1] - y
    return math.sqrt(ex * ex + ey * ey) - d[b + 2]


@njit(**KERNEL)
def _curve_project(tab, x, y, hint):
    n = tab.n
    if math.isnan(hint):  # global search, pruned by the lower bounds
        best_i, best_u, best = 0, 0.0, np.inf
        for i in range(n):
            lb = _lower_bound(tab, i, x, y)
            if lb > 0.0 and lb * lb >= best:
                continue
            u, d2 = _piece_foot(tab, i, x, y)
            if d2 < best:
                best_i, best_u, best = i, u, d2
    else:
        s = wrap_station(tab, hint)
        s = min(max(s, 0.0), tab.length)
        i0 = piece_of(tab, s)
        best_i = i0
        best_u, best = _piece_foot(tab, i0, x, y)
        for direction in (1, -1):
            i = i0
            for _ in range(n):
                i += direction
                if tab.closed:
                    i %= n
                    if i == i0:
                        break
                elif i < 0 or i >= n:
                    break
                lb = _lower_bound(tab, i, x, y)
                if lb > 0.0 and lb * lb >= best:
                    break
                u, d2 = _piece_foot(tab, i, x, y)
                if d2 < best:
                    best_i, best_u, best = i, u, d2
    s = _knot(tab, best_i) + best_u
    if not tab.closed:  # the tangent extensions beyond the ends
        h = 1.0 / tab.data[tab.o_inv_h + best_i]
        if best_i == n - 1 and best_u >= h:
            px, py, dx, dy, _, _ = piece_eval(tab, n - 1, h)
            t = ((x - px) * dx + (y - py) * dy) / (dx * dx + dy * dy)
            if t > 0.0:
                s = tab.length + t
        elif best_i == 0 and best_u <= 0.0:
            px, py, dx, dy, _, _ = piece_eval(tab, 0, 0.0)
            t = ((x - px) * dx + (y - py) * dy) / (dx * dx + dy * dy)
            if t < 0.0:
                s = t
    if tab.closed:
        s = floor_mod(s, tab.length)
    return s


@njit(**KERNEL, inline="always")
def project(tab, x, y, hint):
    """Station [m] of the road point nearest to ``(x, y)``, searched locally from ``hint``
    (NaN: a global search). Lines: signed distance along the line from its point; circles:
    arc length in the travel direction from the point east of the centre, in ``[0, 2 pi R)``;
    curves: the local nearest point (open roads: on the tangent extensions past the ends)."""
    return _project_for(tab, x, y, hint)


@njit(**KERNEL, inline="always")
def _line_project(tab, x, y, hint):
    g = tab.data
    return (x - g[0]) * g[2] + (y - g[1]) * g[3]


@njit(**KERNEL, inline="always")
def _circle_project(tab, x, y, hint):
    g = tab.data
    rx, ry = x - g[0], y - g[1]
    if rx == 0.0 and ry == 0.0:
        rx = 1.0
    a = floor_mod(g[3] * math.atan2(ry, rx), 2.0 * math.pi)
    return g[2] * a


def _project_for(tab, x, y, hint):
    """:func:`project` of the table's kind (compiled code only)."""
    raise TypeError("_project_for is resolved by numba")


@overload(_project_for, jit_options=_OVERLOAD)
def _project_overload(tab, x, y, hint):
    return _for_kind(tab, _line_project, _circle_project, _curve_project)


# ------------------------------------------------------------------------- closed forms


@njit(**KERNEL)
def line_target(x, y, cyaw, syaw, d, x0, y0, ux, uy, fallback_branch):
    """Look-ahead point on the line through ``(x0, y0)`` along ``(ux, uy)`` in the vehicle
    frame of the pose (paper eq. 11, 17, 24-26): ``(tx, ty, fallback)``. Where ``|n| > d``
    (or when the ``fallback_branch`` is forced), the foot point ``n``."""
    c, s = cyaw, syaw
    dx, dy = x0 - x, y0 - y
    px, py = c * dx + s * dy, -s * dx + c * dy
    vx, vy = ux * c + uy * s, uy * c - ux * s
    offset = vx * py - vy * px
    disc = d * d - offset * offset
    if fallback_branch or disc < 0.0:
        return -offset * vy, offset * vx, True
    root = math.sqrt(disc)
    return -offset * vy + root * vx, offset * vx + root * vy, False


@njit(**KERNEL)
def circle_target(x, y, cyaw, syaw, d, xc, yc, r, sense, fallback_branch):
    """Look-ahead point on the circle (paper eq. 40-42, 45, without inverse trigonometry) in
    the vehicle frame: ``(tx, ty, fallback)``. The root ahead in the travel direction; where
    the circles do not meet (or with ``fallback_branch``), the road point on the line through
    the centre whose distance is closest to ``d``."""
    cy_, sy_ = cyaw, syaw
    dx, dy = xc - x, yc - y
    cx, cy = cy_ * dx + sy_ * dy, -sy_ * dx + cy_ * dy
    c = math.sqrt(cx * cx + cy * cy)  # coordinates are bounded (1e7 m): no overflow
    if c <= 1e-12 * r:
        return -(c - r), 0.0, True  # at the centre: the road point straight ahead
    ex, ey = cx / c, cy / c
    a = (c * c + d * d - r * r) / (2.0 * c)
    h2 = d * d - a * a
    if fallback_branch or h2 < 0.0:
        a = c + r if d > c + r else c - r
        return a * ex, a * ey, True
    h = math.sqrt(h2)
    return a * ex + sense * h * ey, a * ey - sense * h * ex, False


@njit(**KERNEL)
def local_frame(model, x, y):
    """The line or circle of a local model (M_LINE or M_CIRCLE, :func:`local_model`) as
    seen from ``(x, y)``: its foot point relative to ``(x, y)`` [m], its unit tangent in the
    travel direction and its signed curvature (left positive) [1/m], ``(fx, fy, tx, ty,
    kappa)``. The differences with the road's absolute coordinates are taken here, once per
    mean pose: what :func:`frame_target` computes from them involves small numbers only."""
    kind, p1, p2, p3, p4, _ = model
    if kind == M_LINE:
        rx, ry = p1 - x, p2 - y
        along = rx * p3 + ry * p4
        return rx - along * p3, ry - along * p4, p3, p4, 0.0
    qx, qy = p1 - x, p2 - y  # to the centre
    c = math.sqrt(qx * qx + qy * qy)
    ex, ey = (qx / c, qy / c) if c > 0.0 else (1.0, 0.0)
    r, sense = p3, p4
    nx, ny = sense * ex, sense * ey  # the left normal: to the centre on a left turn
    return ex * (c - r), ey * (c - r), ny, -nx, sense / r


@njit(**KERNEL)
def frame_target(fx, fy, tx, ty, kappa, ox, oy, cyaw, syaw, d, fallback_branch):
    """Look-ahead point of a pose, in its vehicle frame, on the line or circle through the
    foot point ``(fx, fy)`` with unit tangent ``(tx, ty)`` and signed curvature ``kappa``
    [1/m] (:func:`local_frame`; ``kappa = 0``: a line): ``(tx, ty, fallback)``. The pose is
    at ``(ox, oy)`` from the frame's origin with heading ``(cos, sin) = (cyaw, syaw)``.

    The same intersection as :func:`line_target` (paper eq. 24-26) and
    :func:`circle_target` (eq. 40-42), in the road's frame at the foot point, with the
    pose's offset ``w = (a, b)`` from it (along the tangent and the left normal ``n``):
    the road circle's centre is ``n / kappa`` there, so with ``g = |n - kappa w|`` the
    look-ahead circle's chord midpoint lies ``m / (2 g)``, ``m = kappa (|w|^2 + d^2) - 2b``,
    along ``u = (n - kappa w) / g``, and the target ``h = sqrt(d^2 - (m / 2g)^2)`` ahead of it
    (``R^2 - c^2`` is never formed, which cancels for large radii). Where the circles do
    not meet (or with ``fallback_branch``), the road point on the line through the centre,
    ``(kappa |w|^2 - 2b) / (g + 1)`` along ``u`` (the foot point for a line), or the far
    point ``(g + 1) / kappa`` when ``d`` reaches past it. Every sigma point of UTPP is one
    offset ``(ox, oy)`` of the mean pose: small numbers, whatever the road's coordinates.
    """
    wx, wy = ox - fx, oy - fy
    wa = wx * tx + wy * ty
    wb = wy * tx - wx * ty
    k = kappa
    ua, ub = -k * wa, 1.0 - k * wb  # n - kappa w in (t, n)
    g = math.sqrt(ua * ua + ub * ub)
    if g <= 1e-12:  # at the circle's centre: the road point straight ahead
        return (1.0 - g) / abs(k), 0.0, True
    ua, ub = ua / g, ub / g
    w2 = wa * wa + wb * wb
    half = (k * (w2 + d * d) - 2.0 * wb) / (2.0 * g)
    h2 = d * d - half * half
    if fallback_branch or h2 < 0.0:
        far = d * abs(k) > g + 1.0  # past the far side of a small circle
        along = (g + 1.0) / k if far else (k * w2 - 2.0 * wb) / (g + 1.0)
        ta, tb, fb = along * ua, along * ub, True
    else:
        h = math.sqrt(h2)
        ta, tb, fb = half * ua + h * ub, half * ub - h * ua, False
    qx, qy = ta * tx - tb * ty, ta * ty + tb * tx  # world axes
    return cyaw * qx + syaw * qy, cyaw * qy - syaw * qx, fb


# ------------------------------------------------------------------------- curves, exact


@njit(**KERNEL, inline="always")
def _excess(tab, s, x, y, d, lo, hi):
    if lo < 0:
        px, py, dx, dy, _, _ = curve_eval(tab, s)
    else:
        px, py, dx, dy, _, _ = span_eval(tab, s, lo, hi)
    rx, ry = px - x, py - y
    return rx * rx + ry * ry - d * d, 2.0 * (rx * dx + ry * dy), px, py


@njit(**KERNEL)
def _rtsafe(tab, a, b, s, x, y, d, lo, hi):
    """Root of ``|c(s) - (x, y)|^2 - d^2`` in ``[a, b]`` (negative at a, >= 0 at b) from the
    first guess ``s``: Newton steps safeguarded by bisection (Press et al., Numerical Recipes,
    section 9.4), converged to rounding (the step below 4 ulp of the station)."""
    step_old = b - a
    step = step_old
    for _ in range(200):
        h, slope, _, _ = _excess(tab, s, x, y, d, lo, hi)
        if h == 0.0:
            return s
        if h < 0.0:
            a = s
        else:
            b = s
        tol = 4.0 * _EPS * max(abs(s), 1.0, abs(x) + abs(y))
        newton = h / slope if slope != 0.0 else np.inf
        target = s - newton
        if math.isfinite(newton) and abs(newton) <= tol:
            return target
        if (
            (not math.isfinite(target))
            or target <= a
            or target >= b
            or (abs(2.0 * newton) > abs(step_old))
        ):
            half = 0.5 * (b - a)
            new_step = s - (a + half)
        else:
            new_step = newton
        step_old = step
        step = new_step
        s = s - new_step
        if abs(new_step) <= tol or (b - a) <= tol:
            return s
    return s


@njit(**KERNEL, inline="always")
def _to_vehicle(px, py, x, y, c, s):
    dx, dy = px - x, py - y
    return c * dx + s * dy, -s * dx + c * dy


@njit(**KERNEL)
def curve_exact(tab, x, y, cyaw, syaw, d, s0):
    """Exact look-ahead on a CURVE from the pose's station ``s0``:
    ``(tx, ty, fallback, s_target)`` with the target in the vehicle frame.

    The first crossing of ``|c(s) - x| = d`` ahead of ``s0`` (a march of ``d / 8`` steps up
    to ``8 d``, then :func:`_rtsafe`); where the road at ``s0`` is already farther than
    ``d``, the nearest road point (fallback); where no crossing is found ahead (only on a
    loop smaller than the march), the marched point whose distance is closest to ``d``.
    """
    h0, _, px, py = _excess(tab, s0, x, y, d, -1, -1)
    if h0 >= 0.0:
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, True, s0
    # No road point is farther than e0 + v_max (s - s0) from x (e0 = |c(s0) - x|, v_max the
    # largest |c'|): the march starts where the circle can first be reached.
    e0 = math.sqrt(max(h0 + d * d, 0.0))
    start = s0 + (d - e0) / tab.speed_max
    h_prev, _, _, _ = _excess(tab, start, x, y, d, -1, -1)
    step = d / 8.0
    prev = start
    best_s, best_gap = s0, abs(h0)
    for j in range(1, _MARCH_STEPS + 1):
        s = start + j * step
        h, _, _, _ = _excess(tab, s, x, y, d, -1, -1)
        if h >= 0.0:
            guess = prev + (s - prev) * (-h_prev / (h - h_prev))  # regula falsi
            root = _rtsafe(tab, prev, s, guess, x, y, d, -1, -1)
            px, py, _, _, _, _ = curve_eval(tab, root)
            tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
            return tx, ty, False, root
        if abs(h) < best_gap:
            best_s, best_gap = s, abs(h)
        prev, h_prev = s, h
    px, py, _, _, _, _ = curve_eval(tab, best_s)
    tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
    return tx, ty, True, best_s


@njit(**KERNEL)
def _span_foot(tab, x, y, s, lo, hi):
    """Nearest point of the span model to ``(x, y)`` by Newton iterations from ``s``."""
    for _ in range(30):
        px, py, dx, dy, ddx, ddy = span_eval(tab, s, lo, hi)
        step = _foot_step(x, y, px, py, dx, dy, ddx, ddy)
        s += step
        if abs(step) <= 4.0 * _EPS * max(abs(s), 1.0, abs(x) + abs(y)):
            break
    return s


@njit(**KERNEL)
def span_exact(tab, x, y, cyaw, syaw, d, s_star, lo, hi, s_foot, fallback_branch):
    """The look-ahead point of a pose on the span model ``lo..hi`` (the local model of a
    mean pose whose target is at ``s_star`` and whose nearest road point is at ``s_foot``).

    With ``fallback_branch`` the target is the nearest point of the model; otherwise the root
    of ``|c(s) - x| = d`` next to ``s_star``, bracketed by steps growing from ``d / 64``.
    """
    if fallback_branch:
        s = _span_foot(tab, x, y, s_foot, lo, hi)
        px, py, _, _, _, _ = span_eval(tab, s, lo, hi)
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, True
    h, _, _, _ = _excess(tab, s_star, x, y, d, lo, hi)
    if h == 0.0:
        px, py, _, _, _, _ = span_eval(tab, s_star, lo, hi)
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, False
    # Newton from s_star: a sigma point near the mean converges in two or three steps; the
    # bracketed search below is the safeguard
    sn = s_star
    hn = h
    for _ in range(4):
        hn, slope, _, _ = _excess(tab, sn, x, y, d, lo, hi)
        if slope <= 0.0:
            break
        newton = hn / slope
        sn -= newton
        if abs(newton) <= 4.0 * _EPS * max(abs(sn), 1.0, abs(x) + abs(y)):
            if abs(sn - s_star) <= d / 8.0:
                px, py, _, _, _, _ = span_eval(tab, sn, lo, hi)
                tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
                return tx, ty, False
            break
    step = d / 64.0
    found = False
    if h < 0.0:
        a = s_star
        for _ in range(40):
            b = a + step
            hb, _, _, _ = _excess(tab, b, x, y, d, lo, hi)
            if hb >= 0.0:
                found = True
                break
            a = b
            step *= 2.0
    else:
        b = s_star
        for _ in range(40):
            a = b - step
            ha, _, _, _ = _excess(tab, a, x, y, d, lo, hi)
            if ha < 0.0:
                found = True
                break
            b = a
            step *= 2.0
    if not found:
        s = _span_foot(tab, x, y, s_foot, lo, hi)
        px, py, _, _, _, _ = span_eval(tab, s, lo, hi)
        tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
        return tx, ty, True
    # Newton from the end of the bracket next to s_star: a few steps for nearby sigma points
    root = _rtsafe(tab, a, b, s_star if h < 0.0 else b, x, y, d, lo, hi)
    px, py, _, _, _, _ = span_eval(tab, root, lo, hi)
    tx, ty = _to_vehicle(px, py, x, y, cyaw, syaw)
    return tx, ty, False


# ------------------------------------------------------------------------- osculating


@njit(**KERNEL, inline="always")
def _wp_s(tab, j):
    return tab.data[tab.o_wp_s + j]


@njit(**KERNEL)
def _first_at_or_above(tab, st):
    """``np.searchsorted(wp_s, st)``: the first waypoint index with station >= ``st``."""
    lo, hi = 0, tab.m
    while lo < hi:
        mid = (lo + hi) // 2
        if _wp_s(tab, mid) < st:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(**KERNEL)
def _waypoint_near(tab, station):
    """Index of the waypoint nearest to ``station`` (interior ones on open roads)."""
    n = tab.m
    if tab.closed:
        st = floor_mod(station, tab.length)
        j = _first_at_or_above(tab, st)
        if j < 1:
            j = 1
        if j > n:
            j = n
        upper = tab.length if j == n else _wp_s(tab, j)
        if st - _wp_s(tab, j - 1) <= upper - st:
            return j - 1
        return j % n
    st = min(max(station, 0.0), tab.length)
    j = _first_at_or_above(tab, st)
    if j < 1:
        j = 1
    if j > n - 1:
        j = n - 1
    i = j - 1 if st - _wp_s(tab, j - 1) <= _wp_s(tab, j) - st else j
    return min(max(i, 1), n - 2)


@njit(**KERNEL)
def osculating_model(tab, d, anchor):
    """The paper's reduction at ``anchor + d``: the Menger line or circle through the
    waypoint nearest to that station and its neighbours, as ``(kind, p1, p2, p3, p4)``: a
    line ``(M_LINE, x0, y0, ux, uy)`` or a circle ``(M_CIRCLE, xc, yc, R, sense)``."""
    n = tab.m
    i = _waypoint_near(tab, anchor + d)
    w, o = tab.data, tab.o_wp_xy
    ax, ay = w[o + 2 * ((i - 1) % n)], w[o + 2 * ((i - 1) % n) + 1]
    bx, by = w[o + 2 * i], w[o + 2 * i + 1]
    cx, cy = w[o + 2 * ((i + 1) % n)], w[o + 2 * ((i + 1) % n) + 1]
    abx, aby, bcx, bcy, cax, cay = bx - ax, by - ay, cx - bx, cy - by, ax - cx, ay - cy
    cross = abx * bcy - aby * bcx
    norms = math.hypot(abx, aby) * math.hypot(bcx, bcy) * math.hypot(cax, cay)
    kappa = 2.0 * cross / norms
    if abs(kappa) < tab.straight:
        chx, chy = cx - ax, cy - ay
        norm = math.hypot(chx, chy)
        return M_LINE, bx, by, chx / norm, chy / norm
    ux, uy, vx, vy = ax - bx, ay - by, cx - bx, cy - by
    den = 2.0 * (ux * vy - uy * vx)
    uu, vv = ux * ux + uy * uy, vx * vx + vy * vy
    ox = (vy * uu - uy * vv) / den
    oy = (ux * vv - vx * uu) / den
    return M_CIRCLE, bx + ox, by + oy, math.sqrt(ox * ox + oy * oy), 1.0 if kappa > 0.0 else -1.0


# ------------------------------------------------------------------------- public kernels


@njit(**KERNEL)
def plain_target(tab, x, y, yaw, d, s0):
    """Look-ahead point of one pose with station ``s0`` on the road itself:
    ``(tx, ty, fallback, s_target)`` (vehicle frame, [m])."""
    return _plain_for(tab, x, y, yaw, d, s0)


@njit(**KERNEL, inline="always")
def _line_plain(tab, x, y, yaw, d, s0):
    g = tab.data
    tx, ty, fb = line_target(x, y, math.cos(yaw), math.sin(yaw), d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, s0


@njit(**KERNEL, inline="always")
def _circle_plain(tab, x, y, yaw, d, s0):
    g = tab.data
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    tx, ty, fb = circle_target(x, y, cyaw, syaw, d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, s0


@njit(**KERNEL, inline="always")
def _curve_plain(tab, x, y, yaw, d, s0):
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    if tab.mode == LookaheadPoint.OSCULATING:
        kind, p1, p2, p3, p4 = osculating_model(tab, d, s0)
        if kind == M_LINE:
            tx, ty, fb = line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
        else:
            tx, ty, fb = circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
        return tx, ty, fb, s0
    return curve_exact(tab, x, y, cyaw, syaw, d, s0)


def _plain_for(tab, x, y, yaw, d, s0):
    """:func:`plain_target` of the table's kind (compiled code only)."""
    raise TypeError("_plain_for is resolved by numba")


@overload(_plain_for, jit_options=_OVERLOAD)
def _plain_overload(tab, x, y, yaw, d, s0):
    return _for_kind(tab, _line_plain, _circle_plain, _curve_plain)


@njit(**KERNEL)
def local_model(tab, x, y, yaw, d, s0):
    """Choose the local road model of a mean pose (module docstring): returns the mean
    pose's own target and the model, ``(tx, ty, fallback, model)`` with ``model`` the tuple
    ``(kind, p1, p2, p3, p4, branch)``: kind M_LINE with ``(x0, y0, ux, uy)``, M_CIRCLE with
    ``(xc, yc, R, sense)`` or M_SPAN with ``(s_target, lo, hi, s_foot)``; ``branch`` 1.0 on
    the fallback branch. A tuple, not an array: no allocation per call. A line's model is
    always the line, a circle's the circle.
    """
    return _model_for(tab, x, y, yaw, d, s0)


@njit(**KERNEL, inline="always")
def _line_model(tab, x, y, yaw, d, s0):
    g = tab.data
    tx, ty, fb = line_target(x, y, math.cos(yaw), math.sin(yaw), d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, (M_LINE, g[0], g[1], g[2], g[3], 1.0 if fb else 0.0)


@njit(**KERNEL, inline="always")
def _circle_model(tab, x, y, yaw, d, s0):
    g = tab.data
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    tx, ty, fb = circle_target(x, y, cyaw, syaw, d, g[0], g[1], g[2], g[3], False)
    return tx, ty, fb, (M_CIRCLE, g[0], g[1], g[2], g[3], 1.0 if fb else 0.0)


@njit(**KERNEL, inline="always")
def _curve_model(tab, x, y, yaw, d, s0):
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    if tab.mode == LookaheadPoint.OSCULATING:
        kind, p1, p2, p3, p4 = osculating_model(tab, d, s0)
        if kind == M_LINE:
            tx, ty, fb = line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
        else:
            tx, ty, fb = circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, False)
    else:
        tx, ty, fb, st = curve_exact(tab, x, y, cyaw, syaw, d, s0)
        if tab.closed:
            st = floor_mod(st, tab.length)
        i = piece_of(tab, min(max(st, 0.0), tab.length))
        s_foot = s0
        if tab.closed:  # unwrap the foot station next to the target
            s_foot = st - floor_mod(st - s0, tab.length)
        kind, p1 = M_SPAN, st
        p2, p3, p4 = tab.data[tab.o_span_lo + i], tab.data[tab.o_span_hi + i], s_foot
    return tx, ty, fb, (kind, p1, p2, p3, p4, 1.0 if fb else 0.0)


def _model_for(tab, x, y, yaw, d, s0):
    """:func:`local_model` of the table's kind (compiled code only)."""
    raise TypeError("_model_for is resolved by numba")


@overload(_model_for, jit_options=_OVERLOAD)
def _model_overload(tab, x, y, yaw, d, s0):
    return _for_kind(tab, _line_model, _circle_model, _curve_model)


@njit(**KERNEL)
def model_target(tab, model, x, y, cyaw, syaw, d):
    """Look-ahead point ``(tx, ty, fallback)`` of a pose near the mean pose that chose
    ``model`` (:func:`local_model`), evaluated on that model and branch; the pose's yaw is
    given by its cosine and sine."""
    return _model_target_for(tab, model, x, y, cyaw, syaw, d)


@njit(**KERNEL, inline="always")
def _line_model_target(tab, model, x, y, cyaw, syaw, d):
    _, p1, p2, p3, p4, b = model
    return line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, b != 0.0)


@njit(**KERNEL, inline="always")
def _circle_model_target(tab, model, x, y, cyaw, syaw, d):
    _, p1, p2, p3, p4, b = model
    return circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, b != 0.0)


@njit(**KERNEL, inline="always")
def _curve_model_target(tab, model, x, y, cyaw, syaw, d):
    kind, p1, p2, p3, p4, b = model
    branch = b != 0.0
    if kind == M_LINE:
        return line_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, branch)
    if kind == M_CIRCLE:
        return circle_target(x, y, cyaw, syaw, d, p1, p2, p3, p4, branch)
    return span_exact(tab, x, y, cyaw, syaw, d, p1, int(p2), int(p3), p4, branch)


def _model_target_for(tab, model, x, y, cyaw, syaw, d):
    """:func:`model_target` of the table's kind (compiled code only)."""
    raise TypeError("_model_target_for is resolved by numba")


@overload(_model_target_for, jit_options=_OVERLOAD)
def _model_target_overload(tab, model, x, y, cyaw, syaw, d):
    return _for_kind(tab, _line_model_target, _circle_model_target, _curve_model_target)
