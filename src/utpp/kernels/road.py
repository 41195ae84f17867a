"""Roads as data for compiled code: one table, the kernels that evaluate and project on it.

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
  the road (piece lookup by a uniform grid of stations, at most two cells per piece, then
  a step or two: :func:`piece_of`).
* An open road is extended beyond its ends along its end tangents, for the look-ahead and
  the projection, like Nav2's regulated pure pursuit and Autoware's pure pursuit do; a run
  still ends at the end (station >= length). The look-ahead circle therefore always meets
  an open road ahead and the steering stays continuous up to the last step.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from utpp.kernels.angles import floor_mod
from utpp.kernels.codes import RoadKind
from utpp.kernels.jit import KERNEL

__all__ = [
    "EPS",
    "OVERLOAD",
    "TABLE_CLASSES",
    "CircleTable",
    "CurveTable",
    "LineTable",
    "RoadTable",
    "curve_eval",
    "curve_point",
    "foot_step",
    "for_kind",
    "frame_at",
    "lateral_at",
    "pack_table",
    "piece_grid",
    "piece_of",
    "project",
    "span_eval",
    "span_point",
    "wrap_station",
]

EPS = 2.220446049250313e-16
"""The float64 machine epsilon."""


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
    o_knots, o_coef, o_inv_h, o_arc, o_span_lo, o_span_hi, o_wp_s, o_wp_xy, o_grid : int
        Offsets into ``data`` of: the piece boundaries ``(n + 1,)`` [m] (ascending, from 0 to
        ``length``); the quintic coefficients ``(n, 12)`` of x (0-5) and y (6-11) [m] in
        ``t = (s - knot_i) / h_i``; ``1 / h_i`` [1/m]; an upper bound of each piece's arc
        length [m] (for the local projection search); the first and last piece of the smooth
        span holding each piece; the waypoint stations ``(m,)`` [m] and points ``(m, 2)`` [m]
        of the osculating reduction; the piece index at the start of each cell of a uniform
        grid of stations (``grid_scale`` cells per metre, one more entry than cells), the
        first guess of :func:`piece_of`.
    grid_scale : float
        Cells of that grid per metre of station [1/m].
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
    o_grid: int
    grid_scale: float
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
(:func:`for_kind`)."""


OVERLOAD: Any = KERNEL  # numba's overload() types its options without _nrt


def for_kind(tab: Any, line: Any, circle: Any, curve: Any) -> Any:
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


def piece_grid(knots: np.ndarray) -> tuple[np.ndarray, float]:
    """The uniform grid of :func:`piece_of`'s first guess for ascending ``knots`` (from 0):
    ``(grid, scale)`` with ``grid[c]`` the piece holding station ``c / scale`` and ``scale``
    cells per metre. A cell is no longer than the shortest piece (at most ``2 n`` cells), so
    the guess is the piece itself or its neighbour."""
    knots = np.asarray(knots, dtype=np.float64)
    n = len(knots) - 1
    span = float(knots[-1] - knots[0])
    shortest = float(np.min(np.diff(knots)))
    cells = 1
    if n > 1 and math.isfinite(span) and span > 0.0 and shortest > 0.0:
        cells = int(min(math.ceil(span / shortest), 2 * n))
    scale = cells / span if cells > 1 else 0.0
    at = knots[0] + np.arange(cells + 1) * (span / cells if cells > 1 else 0.0)
    grid = np.clip(np.searchsorted(knots, at, side="right") - 1, 0, n - 1)
    return grid.astype(np.float64), scale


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
    grid, scale = piece_grid(knots)
    parts = [geo, knots, coef.reshape(-1), inv_h, arc, span_lo, span_hi, wp_s, wp_xy.reshape(-1)]
    parts = [np.asarray(p, dtype=np.float64).reshape(-1) for p in [*parts, grid]]
    offsets = np.concatenate(([0], np.cumsum([p.size for p in parts])))
    data = np.concatenate(parts)
    o_knots, o_coef, o_inv_h, o_arc, o_lo, o_hi, o_wp_s, o_wp_xy, o_grid = (
        int(v) for v in offsets[1:-1]
    )
    return TABLE_CLASSES[int(kind)](
        int(kind), bool(closed), float(length), int(mode), float(straight), float(error),
        float(speed_max), len(inv_h), len(wp_s),
        o_knots, o_coef, o_inv_h, o_arc, o_lo, o_hi, o_wp_s, o_wp_xy, o_grid, scale, data,
    )  # fmt: skip


# ------------------------------------------------------------------------- pieces


@njit(**KERNEL, inline="always")
def _knot(tab, i):
    return tab.data[tab.o_knots + i]


@njit(**KERNEL, inline="always")
def piece_of(tab, s):
    """Index of the piece holding station ``s`` (clamped to the first and last piece): the
    last knot at or below ``s``. The first guess is the table's uniform grid of pieces
    (:func:`piece_grid`: the piece itself or its neighbour), a short walk finds it;
    bisection only where the walk is long (never on a table of :func:`pack_table`). Every
    search gives the same index, the guess only how soon."""
    n = tab.n
    if s < _knot(tab, 1):
        return 0
    if not s < _knot(tab, n - 1):  # NaN included: no grid cell
        return n - 1
    i = int(tab.data[tab.o_grid + int(s * tab.grid_scale)])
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
def piece_point(tab, i, u):
    """Point and first derivative (d/ds) of piece ``i`` at ``u = s - knots[i]`` (the first
    four values of :func:`piece_eval`, the same arithmetic)."""
    d = tab.data
    ih = d[tab.o_inv_h + i]
    t = u * ih
    b = tab.o_coef + 12 * i
    c0, c1, c2, c3, c4, c5 = d[b], d[b + 1], d[b + 2], d[b + 3], d[b + 4], d[b + 5]
    e0, e1, e2, e3, e4, e5 = d[b + 6], d[b + 7], d[b + 8], d[b + 9], d[b + 10], d[b + 11]
    x = ((((c5 * t + c4) * t + c3) * t + c2) * t + c1) * t + c0
    dx = (((5.0 * c5 * t + 4.0 * c4) * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
    y = ((((e5 * t + e4) * t + e3) * t + e2) * t + e1) * t + e0
    dy = (((5.0 * e5 * t + 4.0 * e4) * t + 3.0 * e3) * t + 2.0 * e2) * t + e1
    return x, y, dx * ih, dy * ih


@njit(**KERNEL, inline="always")
def piece_eval(tab, i, u):
    """Point, first and second derivative (d/ds) of piece ``i`` at ``u = s - knots[i]``.

    ``u`` may lie outside ``[0, h_i]``: the polynomial is then extrapolated.
    """
    x, y, dx, dy = piece_point(tab, i, u)
    d = tab.data
    ih = d[tab.o_inv_h + i]
    t = u * ih
    b = tab.o_coef + 12 * i
    c2, c3, c4, c5 = d[b + 2], d[b + 3], d[b + 4], d[b + 5]
    e2, e3, e4, e5 = d[b + 8], d[b + 9], d[b + 10], d[b + 11]
    ddx = ((20.0 * c5 * t + 12.0 * c4) * t + 6.0 * c3) * t + 2.0 * c2
    ddy = ((20.0 * e5 * t + 12.0 * e4) * t + 6.0 * e3) * t + 2.0 * e2
    return x, y, dx, dy, ddx * ih * ih, ddy * ih * ih


@njit(**KERNEL, inline="always")
def _edge(tab, s, at_end):
    """Where an open curve's tangent line beyond its end (``at_end``) or before its start
    takes ``s``: ``(i, u, True, beyond)``, the edge at ``u`` of piece ``i``, ``s`` lying
    ``beyond`` metres past it along the tangent."""
    if at_end:
        i = tab.n - 1
        s_edge = _knot(tab, tab.n)
    else:
        i = 0
        s_edge = _knot(tab, 0)
    return i, s_edge - _knot(tab, i), True, s - s_edge


@njit(**KERNEL, inline="always")
def _curve_locate(tab, s):
    """Where :func:`curve_eval` evaluates ``s``: ``(i, u, tangent, beyond)`` (piece, offset
    in it, whether on an end's tangent line and how far along it, :func:`_edge`)."""
    length = tab.length
    if tab.closed:
        s = floor_mod(s, length)
    elif s > length:
        return _edge(tab, s, True)
    elif s < 0.0:
        return _edge(tab, s, False)
    i = piece_of(tab, s)
    return i, s - _knot(tab, i), False, 0.0


@njit(**KERNEL, inline="always")
def _span_locate(tab, s, lo, hi):
    """Where :func:`span_eval` evaluates ``s`` (as :func:`_curve_locate`)."""
    n = tab.n
    if s > _knot(tab, hi + 1):
        if hi == n - 1 and not tab.closed:
            return _edge(tab, s, True)
        return hi, s - _knot(tab, hi), False, 0.0
    if s < _knot(tab, lo):
        if lo == 0 and not tab.closed:
            return _edge(tab, s, False)
        return lo, s - _knot(tab, lo), False, 0.0
    i = piece_of(tab, s)
    if i < lo:
        i = lo
    elif i > hi:
        i = hi
    return i, s - _knot(tab, i), False, 0.0


@njit(**KERNEL, inline="always")
def _eval_at(tab, i, u, tangent, beyond):
    if tangent:
        x, y, dx, dy = piece_point(tab, i, u)
        return x + beyond * dx, y + beyond * dy, dx, dy, 0.0, 0.0
    return piece_eval(tab, i, u)


@njit(**KERNEL, inline="always")
def _point_at(tab, i, u, tangent, beyond):
    x, y, dx, dy = piece_point(tab, i, u)
    if tangent:
        return x + beyond * dx, y + beyond * dy, dx, dy
    return x, y, dx, dy


@njit(**KERNEL)
def curve_eval(tab, s):
    """``x, y, x', y', x'', y''`` of a CURVE at station ``s`` [m] (wrapped on loops,
    extended along the end tangents of open roads)."""
    i, u, tangent, beyond = _curve_locate(tab, s)
    return _eval_at(tab, i, u, tangent, beyond)


@njit(**KERNEL)
def curve_point(tab, s):
    """``x, y, x', y'`` of a CURVE at station ``s`` [m]: the first four values of
    :func:`curve_eval`, bit for bit, without the second derivatives."""
    i, u, tangent, beyond = _curve_locate(tab, s)
    return _point_at(tab, i, u, tangent, beyond)


@njit(**KERNEL)
def span_eval(tab, s, lo, hi):
    """Like :func:`curve_eval`, on the smooth span of pieces ``lo..hi`` only: beyond the span
    the span's end polynomial is extrapolated (or, at the ends of an open road, its tangent
    line). ``s`` is not wrapped: on a loop it is unwrapped around the span."""
    i, u, tangent, beyond = _span_locate(tab, s, lo, hi)
    return _eval_at(tab, i, u, tangent, beyond)


@njit(**KERNEL)
def span_point(tab, s, lo, hi):
    """The first four values of :func:`span_eval` (as :func:`curve_point`)."""
    i, u, tangent, beyond = _span_locate(tab, s, lo, hi)
    return _point_at(tab, i, u, tangent, beyond)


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


@overload(_frame_for, jit_options=OVERLOAD)
def _frame_overload(tab, s):
    return for_kind(tab, _line_frame, _circle_frame, _curve_frame)


@njit(**KERNEL, inline="always")
def frame_at(tab, s):
    """Road point, unit tangent and curvature at station ``s``: ``x, y, tx, ty, kappa``."""
    return _frame_for(tab, s)


@njit(**KERNEL, inline="always")
def _line_tangent(tab, s):
    x, y, tx, ty, _ = _line_frame(tab, s)
    return x, y, tx, ty


@njit(**KERNEL, inline="always")
def _circle_tangent(tab, s):
    x, y, tx, ty, _ = _circle_frame(tab, s)
    return x, y, tx, ty


@njit(**KERNEL, inline="always")
def _curve_tangent(tab, s):
    # _curve_frame's point and tangent, from the point and first derivative only
    x, y, dx, dy = curve_point(tab, s)
    v = math.sqrt(dx * dx + dy * dy)
    return x, y, dx / v, dy / v


def _tangent_for(tab, s):
    """The road point and unit tangent of :func:`frame_at` (compiled code only)."""
    raise TypeError("_tangent_for is resolved by numba")


@overload(_tangent_for, jit_options=OVERLOAD)
def _tangent_overload(tab, s):
    return for_kind(tab, _line_tangent, _circle_tangent, _curve_tangent)


@njit(**KERNEL, inline="always")
def lateral_at(tab, x, y, s):
    """Signed lateral offset [m] of ``(x, y)`` from the road point at station ``s`` (left
    positive), and the road heading [rad] there."""
    px, py, tx, ty = _tangent_for(tab, s)
    return tx * (y - py) - ty * (x - px), math.atan2(ty, tx)


# ------------------------------------------------------------------------- projection


@njit(**KERNEL, inline="always")
def foot_step(x, y, px, py, dx, dy, ddx, ddy):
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
        step = foot_step(x, y, px, py, dx, dy, ddx, ddy)
        new = min(max(u + step, 0.0), h)
        if abs(new - u) <= 4.0 * EPS * (h + abs(_knot(tab, i)) + abs(x) + abs(y)):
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


@overload(_project_for, jit_options=OVERLOAD)
def _project_overload(tab, x, y, hint):
    return for_kind(tab, _line_project, _circle_project, _curve_project)
