"""Build the compiled road model (:class:`utpp.kernels.road.RoadTable`) of a road, once.

Lines and circles keep their closed forms. Every other centre line is approximated by
piecewise quintic Hermite polynomials in its station: at each knot the polynomial takes the
exact curve's position, first and second derivative (``Curve.derivatives``), so the model is
C2 inside a smooth stretch and reproduces straight pieces exactly. Knots sit at every
breakpoint of the source geometry (``Curve.breakpoints``: record boundaries, where the curve
may jump or kink; both one-sided limits are kept) and subdivide each analytic stretch until
the polynomial is within :data:`TOLERANCE` of the exact curve at the quarter points of every
piece (the error of a quintic Hermite piece of length ``h`` is ``O(h^6)``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Final

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from utpp.errors import MapError
from utpp.kernels.codes import LookaheadPoint, RoadKind
from utpp.kernels.jit import BatchKernel
from utpp.kernels.lookahead import plain_target
from utpp.kernels.road import RoadTable, frame_at, pack_table, project
from utpp.roads.keys import coordinate, first_outside

if TYPE_CHECKING:
    from utpp.roads.curve import Curve

__all__ = [
    "MAX_PIECE",
    "MAX_PIECES",
    "MAX_SAMPLES",
    "TOLERANCE",
    "RoadTableError",
    "build_table",
    "check_samples",
    "circle_table",
    "curve_table",
    "frames",
    "hermite_coefficients",
    "line_table",
    "lookahead_points",
    "project_points",
    "start_stations",
]

TOLERANCE: Final[float] = 1e-12
"""Largest distance [m] between the compiled polynomial and the exact curve, checked at the
quarter points of every piece (or 16 ulp of the coordinates where they exceed about 280 m:
the rounding of the evaluation itself)."""
MAX_PIECE: Final[float] = 2.0
"""Longest piece [m] of station."""
MAX_SAMPLES: Final[int] = 10_000_000
"""Most waypoints of one road (also the bound of ``utpp roads --csv``'s samples): 5000 km of
road at the 0.5 m waypoint spacing, refused (:func:`check_samples`) before its waypoints are
allocated. A road that is simulated meets the bound of its table's pieces first,
:data:`MAX_PIECES` (about 1,000 km)."""
MAX_PIECES: Final[int] = 1 << 19
"""Most pieces of one table (524,288: 1,000 km of straight road, or a road turning by
2.6e5 rad; building one takes about 420 MB at its peak and the table keeps 80 MB)."""
_TURN_PER_PIECE: Final[float] = 0.5
"""More than any piece turns [rad] (at the largest curvature, 1e3 1/m, a piece within
:data:`TOLERANCE` turns by about 0.18 rad): the turning of a road over this bounds its pieces
from below."""
_MIN_PIECE: Final[float] = 1e-6
_STALLED: Final[float] = 0.25  # a halved piece whose error is not below this share of its
# parent's (a smooth piece's falls 64-fold, h^6) is not halved again
_TURN_START: Final[float] = 1.0  # [rad] most turning of a piece when the halving starts
_WORST: Final[float] = 1e-6  # [m] largest error of a table that is kept
_KINK_POSITION: Final[float] = 1e-9  # [m] a jump of position larger than this starts a span
_KINK_TANGENT: Final[float] = 1e-9  # [rad] a turn of the tangent larger than this, too

FloatArray = NDArray[np.float64]


def hermite_coefficients(
    h: FloatArray,
    p0: FloatArray,
    d0: FloatArray,
    a0: FloatArray,
    p1: FloatArray,
    d1: FloatArray,
    a1: FloatArray,
) -> FloatArray:
    """Coefficients ``(..., 6)`` in ``t = u / h`` of the quintic with the given value, first
    and second derivative (per unit of ``u``) at ``u = 0`` and ``u = h``.

    The standard quintic Hermite basis: with ``V = h d``, ``A = h^2 a``,
    ``c3 = 10 dP - 6 V0 - 4 V1 - (3 A0 - A1) / 2``,
    ``c4 = -15 dP + 8 V0 + 7 V1 + (3 A0 - 2 A1) / 2``,
    ``c5 = 6 dP - 3 V0 - 3 V1 - (A0 - A1) / 2``.
    """
    v0, v1 = h * d0, h * d1
    q0, q1 = h * h * a0, h * h * a1
    dp = p1 - p0
    c3 = 10.0 * dp - 6.0 * v0 - 4.0 * v1 - 0.5 * (3.0 * q0 - q1)
    c4 = -15.0 * dp + 8.0 * v0 + 7.0 * v1 + 0.5 * (3.0 * q0 - 2.0 * q1)
    c5 = 6.0 * dp - 3.0 * v0 - 3.0 * v1 - 0.5 * (q0 - q1)
    return np.stack((p0, v0, 0.5 * q0, c3, c4, c5), axis=-1)


def _horner(c: FloatArray, t: FloatArray) -> FloatArray:
    out = c[..., 5]
    for k in range(4, -1, -1):
        out = out * t + c[..., k]
    return out


def _left_limit(s: FloatArray) -> FloatArray:
    """Stations 4 ulp below ``s``: where the curve is evaluated for its one-sided limit at
    the end of a stretch (the exact evaluation takes the record starting at ``s``)."""
    return s - 4.0 * np.spacing(np.maximum(np.abs(s), 1.0))


def _closed_form(kind: int, closed: bool, length: float, geo: FloatArray) -> RoadTable:
    one = np.zeros(1)
    return pack_table(
        kind, closed, length, LookaheadPoint.EXACT, 0.0, 0.0, 1.0, geo, np.array([0.0, 1.0]),
        np.zeros((1, 12)), np.ones(1), one, one, one, one, np.zeros((1, 2)),
    )  # fmt: skip


def line_table(x0: float, y0: float, heading: float) -> RoadTable:
    """The table of a straight road through ``(x0, y0)`` along ``heading`` [rad]."""
    geo = np.array([x0, y0, math.cos(heading), math.sin(heading)])
    return _closed_form(RoadKind.LINE, False, math.inf, geo)


def circle_table(xc: float, yc: float, radius: float, sense: float) -> RoadTable:
    """The table of a circular road (``sense`` +1 ccw, -1 cw)."""
    geo = np.array([xc, yc, radius, sense])
    return _closed_form(RoadKind.CIRCLE, True, 2.0 * math.pi * radius, geo)


def _pieces(curve: Curve, lo: FloatArray, hi: FloatArray, last: NDArray[np.bool_]) -> FloatArray:
    """Coefficient rows ``(n, 12)`` of the pieces ``[lo, hi]``; where ``last`` (the piece
    ends a stretch at a breakpoint) the end values are the one-sided limits from below."""
    ends = np.where(last, _left_limit(hi), hi)
    p0, d0, a0 = curve.derivatives(lo)
    p1, d1, a1 = curve.derivatives(ends)
    h = hi - lo
    cx = hermite_coefficients(h, p0[:, 0], d0[:, 0], a0[:, 0], p1[:, 0], d1[:, 0], a1[:, 0])
    cy = hermite_coefficients(h, p0[:, 1], d0[:, 1], a0[:, 1], p1[:, 1], d1[:, 1], a1[:, 1])
    return np.concatenate((cx, cy), axis=1)


def check_samples(length: float, spacing: float, what: str = "waypoints") -> int:
    """The number of ``what`` ``spacing`` [m] apart over ``length`` [m] (both ends
    included), refused above :data:`MAX_SAMPLES` before anything is allocated.

    Raises
    ------
    ValueError
        ``"a road of length L m needs N waypoints S m apart, more than the M of one road (at
        most K km at this spacing)"``.
    """
    count = max(3, math.ceil(length / spacing) + 1)
    if count > MAX_SAMPLES:
        longest = (MAX_SAMPLES - 1) * spacing / 1000.0
        raise ValueError(
            f"a road of length {length:.6g} m needs {count} {what} {spacing:g} m apart, more "
            f"than the {MAX_SAMPLES} of one road (at most {longest:.6g} km at this spacing)"
        )
    return count


class RoadTableError(MapError):
    """A road whose compiled table would exceed :data:`MAX_PIECES` pieces."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(
            f"{name}: its road table needs more than {MAX_PIECES:,} pieces ({reason}); the "
            f"compiled model follows a road within {TOLERANCE:g} m with pieces of at most "
            f"{MAX_PIECE:g} m, shorter where it bends, and a table is bounded to about 420 MB "
            "while it is built: split the road, or check its lengths and curvatures"
        )


def _too_many(name: str, count: float, reason: str) -> None:
    if count > MAX_PIECES:
        raise RoadTableError(name, reason)


def _check_reach(name: str, lo: FloatArray, rows: FloatArray) -> None:
    """The start of every piece within the shared coordinate range (``|x|, |y| <= 1e7`` m,
    :data:`utpp.roads.keys.MAX_COORDINATE`): whatever record put the road beyond it (a
    polynomial's coefficients, an offset), it is refused here, naming the station."""
    bad = first_outside(rows[:, [0, 6]], coordinate)
    if bad is not None:
        index, value, problem = bad
        raise MapError(
            f"{name}: the road reaches {'xy'[index % 2]} = {value:.6g} at station "
            f"{float(lo[index // 2]):.6g} m: {problem}"
        )


def _subdivide(
    curve: Curve, breaks: FloatArray, name: str = "road"
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Pieces of every analytic stretch between consecutive ``breaks``, all stretches at
    once: at most :data:`MAX_PIECE` long, each halved while its quarter points miss the exact
    curve by more than :data:`TOLERANCE` (or 16 ulp of the coordinates where they are large:
    the rounding of the evaluation itself) and the last halving cut its error (a curve
    evaluated with noise above the tolerance, such as a poly3 whose parameter inversion
    loses digits, keeps pieces at that noise instead of halving them to 1e-6 m). Returns
    the piece starts, ends, coefficient rows and the largest error."""
    a, b = breaks[:-1], breaks[1:]
    keep = b > a
    a, b = a[keep], b[keep]
    length = float(np.sum(b - a))
    _too_many(name, len(a), f"{len(a):,} stretches between its breakpoints, one piece each")
    ideal = np.maximum(1.0, np.ceil((b - a) / MAX_PIECE))
    _too_many(name, float(np.sum(ideal)), f"{length:.6g} m in pieces of at most {MAX_PIECE:g} m")
    counts = ideal.astype(np.int64)
    stretch = np.repeat(np.arange(len(a)), counts)
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    k = np.arange(len(stretch)) - first[stretch]
    width = (b - a)[stretch] / counts[stretch]
    lo = a[stretch] + k * width
    hi = np.where(k == counts[stretch] - 1, b[stretch], lo + width)
    last = k == counts[stretch] - 1
    t = np.array([0.25, 0.5, 0.75])
    eps = np.finfo(np.float64).eps
    # the turning of each piece (its curvature at the middle over its length) bounds the
    # count from below before any point is evaluated
    bend = np.abs(curve.curvature(0.5 * (lo + hi))) * (hi - lo)
    _too_many(
        name,
        float(np.sum(np.maximum(1.0, np.ceil(bend / _TURN_PER_PIECE)))),
        f"it turns by about {float(np.sum(bend)):.3g} rad, at most {_TURN_PER_PIECE:g} rad per "
        "piece",
    )
    # pieces that turn by more than a radian are cut into equal parts of at most one before
    # halving starts (no map bends that tightly in 2 m: their tables are unchanged), so the
    # halving below sees every piece where its error falls with its length
    split = np.maximum(1, np.ceil(bend / _TURN_START)).astype(np.int64)
    if np.any(split > 1):
        lo, hi, last = _cut(lo, hi, last, split)
    before = np.full(len(lo), np.inf)  # the error of each piece's parent
    err = np.zeros(len(lo))
    for _ in range(40):
        rows = _pieces(curve, lo, hi, last)
        _check_reach(name, lo, rows)
        h = hi - lo
        exact = curve.derivatives((lo[:, None] + t * h[:, None]).reshape(-1))[0]
        exact = exact.reshape(len(lo), 3, 2)
        approx = np.stack((_horner(rows[:, None, 0:6], t), _horner(rows[:, None, 6:12], t)), -1)
        err = np.max(np.hypot(*np.moveaxis(exact - approx, -1, 0)), axis=1)
        tol = np.maximum(TOLERANCE, 16.0 * eps * np.max(np.abs(exact), axis=(1, 2)))
        # a piece whose error halving did not cut (a smooth piece's falls 64-fold) is at the
        # noise of the curve's own evaluation: halving it further only multiplies pieces
        # (only below _WORST: a larger error is halved on, to _MIN_PIECE if need be)
        converging = (err < _STALLED * before) | (err > _WORST)
        bad = (err > tol) & (h > 2.0 * _MIN_PIECE) & converging
        if not np.any(bad):
            break
        mid = 0.5 * (lo[bad] + hi[bad])
        # split each bad piece [lo, hi] into [lo, mid] and [mid, hi], keeping the order
        reps = np.where(bad, 2, 1)
        _too_many(name, len(lo) + int(np.count_nonzero(bad)), "where it is halved to tolerance")
        new_lo = np.repeat(lo, reps)
        new_hi = np.repeat(hi, reps)
        new_last = np.repeat(last, reps)
        before = np.repeat(err, reps)  # a piece kept whole keeps its own: it stays whole
        at = np.cumsum(reps) - 1  # index of the second half (or the piece itself)
        second = at[bad]
        new_lo[second] = mid
        new_hi[second - 1] = mid
        new_last[second - 1] = False
        lo, hi, last = new_lo, new_hi, new_last
    worst = int(np.argmax(err))
    if err[worst] > _WORST:
        raise MapError(
            f"{name}: the compiled road misses the curve by {float(err[worst]):.3g} m at "
            f"station {float(lo[worst] + 0.5 * (hi[worst] - lo[worst])):.6g} m, more than "
            f"{_WORST:g} m: the geometry there is not smooth enough to follow (a bend far "
            "tighter than its record's curvature says, or a lane folded over itself)"
        )
    return lo, hi, rows, float(err[worst])


def _cut(
    lo: FloatArray, hi: FloatArray, last: NDArray[np.bool_], parts: NDArray[np.int64]
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Each piece ``[lo, hi]`` cut into ``parts`` equal pieces (``last`` kept on the last)."""
    piece = np.repeat(np.arange(len(lo)), parts)
    first = np.concatenate(([0], np.cumsum(parts)[:-1]))
    k = np.arange(len(piece)) - first[piece]
    width = (hi - lo)[piece] / parts[piece]
    end = k == parts[piece] - 1
    new_lo = lo[piece] + k * width
    new_hi = np.where(end, hi[piece], new_lo + width)
    return new_lo, new_hi, end & last[piece]


def curve_table(
    curve: Curve,
    mode: str = "exact",
    waypoints: tuple[FloatArray, FloatArray] | None = None,
    straight_curvature: float = 1e-4,
    name: str = "road",
) -> RoadTable:
    """The compiled model of a centre line with ``length``, ``closed``, ``derivatives(s)``
    and ``breakpoints()`` (:class:`utpp.roads.curve.Curve`).

    Parameters
    ----------
    curve : Curve
    mode : {"exact", "osculating"}
        Look-ahead method (:class:`utpp.roads.curve.CurveRoad`).
    waypoints : (stations (m,), points (m, 2)), optional
        Waypoints of the osculating reduction (default: none needed for exact).
    straight_curvature : float
        Menger curvature [1/m] below which the osculating reduction uses a line.
    name : str
        What the road is, for messages (``"OpenDRIVE road 1, lane -1"``).

    Raises
    ------
    RoadTableError
        A MapError naming the road, before the table grows past :data:`MAX_PIECES` pieces.
    """
    length = float(curve.length)
    breaks = np.unique(np.clip(np.asarray(curve.breakpoints(), dtype=np.float64), 0.0, length))
    breaks = np.union1d(breaks, [0.0, length])
    lo, _, coef, worst = _subdivide(curve, breaks, name)
    knots = np.concatenate([lo, [length]])
    coef = np.ascontiguousarray(coef)
    h = np.diff(knots)
    n = len(h)
    # bounding circle of each piece (for the local projection search): the centre of the
    # polyline through 17 points of the piece, the radius the farthest of them plus the
    # polyline's largest deviation from the curve (bounded by a quarter of the longest chord)
    t = np.linspace(0.0, 1.0, 17)
    px = _horner(coef[:, None, 0:6], t)
    py = _horner(coef[:, None, 6:12], t)
    cx, cy = 0.5 * (px.min(axis=1) + px.max(axis=1)), 0.5 * (py.min(axis=1) + py.max(axis=1))
    reach = np.max(np.hypot(px - cx[:, None], py - cy[:, None]), axis=1)
    chord = np.max(np.hypot(np.diff(px, axis=1), np.diff(py, axis=1)), axis=1)
    arc = np.column_stack((cx, cy, reach + 0.25 * chord + 1e-9))
    # |dc/ds| bound: the largest chord per station over the samples, with a margin
    speed_max = float(np.max(chord * (len(t) - 1) / h)) * 1.05 + 1e-9
    # smooth spans: a new span where the end of piece i and the start of piece i + 1 differ
    end_x = np.sum(coef[:, 0:6], axis=1)
    end_y = np.sum(coef[:, 6:12], axis=1)
    end_dx = coef[:, 1] + 2 * coef[:, 2] + 3 * coef[:, 3] + 4 * coef[:, 4] + 5 * coef[:, 5]
    end_dy = coef[:, 7] + 2 * coef[:, 8] + 3 * coef[:, 9] + 4 * coef[:, 10] + 5 * coef[:, 11]
    gap = np.hypot(end_x[:-1] - coef[1:, 0], end_y[:-1] - coef[1:, 6])
    turn = np.abs(
        np.arctan2(
            end_dx[:-1] * coef[1:, 7] - end_dy[:-1] * coef[1:, 1],
            end_dx[:-1] * coef[1:, 1] + end_dy[:-1] * coef[1:, 7],
        )
    )
    starts = np.concatenate(([True], (gap > _KINK_POSITION) | (turn > _KINK_TANGENT)))
    span_id = np.cumsum(starts) - 1
    first = np.nonzero(starts)[0]
    last = np.concatenate((first[1:] - 1, [n - 1]))
    span_lo = first[span_id].astype(np.int64)
    span_hi = last[span_id].astype(np.int64)
    if waypoints is None:
        wp_s, wp_xy = np.zeros(1), np.zeros((1, 2))
    else:
        wp_s = np.ascontiguousarray(waypoints[0], dtype=np.float64)
        wp_xy = np.ascontiguousarray(waypoints[1], dtype=np.float64)
    return pack_table(
        RoadKind.CURVE, bool(curve.closed), length,
        LookaheadPoint.OSCULATING if mode == "osculating" else LookaheadPoint.EXACT,
        float(straight_curvature), worst, speed_max, np.zeros(4), knots, coef, 1.0 / h, arc,
        span_lo,
        span_hi, wp_s, wp_xy,
    )  # fmt: skip


@njit(cache=True)
def _project_all(tab: RoadTable, xy: FloatArray, out: FloatArray) -> None:
    # serial: one or a few distinct start positions per experiment; a parallel loop would
    # add a second of compile time to every first run
    for i in range(xy.shape[0]):
        out[i] = project(tab, xy[i, 0], xy[i, 1], np.nan)


def start_stations(table: RoadTable, starts: FloatArray) -> FloatArray:
    """Stations [m] of start poses ``(runs, 3)`` by a global search, done once per distinct
    start position (the runs of an experiment usually share one)."""
    xy = np.ascontiguousarray(starts[:, :2], dtype=np.float64)
    unique, inverse = np.unique(xy, axis=0, return_inverse=True)
    out = np.empty(len(unique))
    _project_all(table, np.ascontiguousarray(unique), out)
    return out[inverse.reshape(-1)]


def build_table(road: object) -> RoadTable:
    """The :class:`RoadTable` of a :class:`~utpp.roads.Road` (its ``table``), with a clear
    error for anything else."""
    try:
        table = road.table  # type: ignore[attr-defined]  # any object; refused just below
    except AttributeError:
        table = None
    if isinstance(table, RoadTable):
        return table
    raise ValueError(
        f"road must be a Line, Circle or CurveRoad (a Road with a compiled table), got "
        f"{type(road).__name__}"
    )


# --- batch evaluation for the public road objects -------------------------------------------


def _project_loop(tab: RoadTable, xy: FloatArray, hint: FloatArray, out: FloatArray) -> None:
    for i in prange(xy.shape[0]):
        out[i] = project(tab, xy[i, 0], xy[i, 1], hint[i])


_project_many = BatchKernel(_project_loop)


def _frame_loop(tab: RoadTable, s: FloatArray, out: FloatArray) -> None:
    for i in prange(s.shape[0]):
        x, y, tx, ty, kappa = frame_at(tab, s[i])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = x, y, tx, ty, kappa


_frame_many = BatchKernel(_frame_loop)


def _lookahead_loop(
    tab: RoadTable, q: FloatArray, d: FloatArray, s0: FloatArray, out: FloatArray
) -> None:
    for i in prange(q.shape[0]):
        s = s0[i]
        if np.isnan(s):
            s = project(tab, q[i, 0], q[i, 1], np.nan)
        else:
            s = project(tab, q[i, 0], q[i, 1], s)
        tx, ty, fb, _ = plain_target(tab, q[i, 0], q[i, 1], q[i, 2], d[i], s)
        out[i, 0], out[i, 1], out[i, 2] = tx, ty, 1.0 if fb else 0.0


_lookahead_many = BatchKernel(_lookahead_loop)


def _flat(values: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=np.float64), shape))


def project_points(table: RoadTable, points: ArrayLike, hint: ArrayLike | None) -> FloatArray:
    """Stations [m] of the nearest road points of ``points`` ``(..., 2)``, searched from
    ``hint`` (broadcast; None or NaN: a global search)."""
    p = np.asarray(points, dtype=np.float64)
    shape = p.shape[:-1]
    xy = np.ascontiguousarray(p.reshape(-1, 2))
    h = _flat(np.nan if hint is None else hint, shape).reshape(-1)
    out = np.empty(xy.shape[0])
    _project_many(xy.shape[0], table, xy, np.ascontiguousarray(h), out)
    return out.reshape(shape)


def frames(table: RoadTable, stations: ArrayLike) -> FloatArray:
    """``(..., 5)``: road point ``x, y`` [m], unit tangent ``tx, ty`` and curvature [1/m] at
    the stations (open roads: on the tangent extensions beyond the ends)."""
    s = np.asarray(stations, dtype=np.float64)
    out = np.empty((s.size, 5))
    _frame_many(s.size, table, np.ascontiguousarray(s.reshape(-1)), out)
    return out.reshape(*s.shape, 5)


def lookahead_points(
    table: RoadTable, poses: ArrayLike, distance: ArrayLike, station: ArrayLike | None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Look-ahead points ``(..., 2)`` (vehicle frames) and fallback flags of poses
    ``(..., 3)`` at distances ``d_l`` [m] (broadcast), the projection searched from
    ``station`` (broadcast; None: a global search)."""
    q = np.asarray(poses, dtype=np.float64)
    shape = q.shape[:-1]
    flat = np.ascontiguousarray(q.reshape(-1, 3))
    d = _flat(distance, shape).reshape(-1)
    s0 = _flat(np.nan if station is None else station, shape).reshape(-1)
    out = np.empty((flat.shape[0], 3))
    d, s0 = np.ascontiguousarray(d), np.ascontiguousarray(s0)
    _lookahead_many(flat.shape[0], table, flat, d, s0, out)
    return out[:, :2].reshape(*shape, 2), (out[:, 2] == 1.0).reshape(shape)
