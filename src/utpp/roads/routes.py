"""Routes of OpenDRIVE lanes: lane centre lines chained end to start into one curve.

:class:`ChainedCurve` chains curves (OpenDRIVE lanes, each possibly driven against its road's
``s`` direction, :class:`ReversedCurve`) one after the other, and
:func:`opendrive_route_curve` builds that chain for the legs of a route
(:meth:`utpp.roads.opendrive.RouteNetwork.route`); the station of piece ``i`` starts where
piece ``i - 1`` ends. Every joint is a breakpoint, and each piece keeps its own breakpoints,
so the compiled table (:func:`utpp.roads.table.curve_table`) keeps both one-sided limits there
and a route is tracked by the same compiled loop as one OpenDRIVE lane. Lanelet routes
(CommonRoad, Lanelet2) are polylines joined by :func:`utpp.roads.joins.join_polylines`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import RouteError
from utpp.frames import wrap_angle
from utpp.roads.curve import FRAME_NAMES, Curve, CurveBase, LaneCurve
from utpp.roads.joins import JOINT_TOLERANCE

if TYPE_CHECKING:
    from utpp.roads.opendrive.routes import RouteLeg

__all__ = [
    "ChainedCurve",
    "ReversedCurve",
    "opendrive_route_curve",
]

FloatArray = NDArray[np.float64]


def _interval_clip(
    u: FloatArray, k: NDArray[np.intp], lo: FloatArray, hi: FloatArray, last: NDArray[np.bool_]
) -> FloatArray:
    """``u`` clipped into the half-open interval ``[lo[k], hi[k])`` (closed for ``last``)."""
    upper = np.where(last[k], hi[k], np.nextafter(hi[k], -np.inf))
    return np.clip(u, lo[k], np.maximum(upper, lo[k]))


@dataclass(frozen=True)
class ReversedCurve(CurveBase):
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

    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """From :meth:`frame`: the original's point and speed, heading turned by pi,
        curvature of the opposite sign."""
        return self._pick(s, names)

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        p, h, k, v = self.curve.frame(self._original(s))
        return p, wrap_angle(h + math.pi), -k, v

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, d1, d2 = self.curve.derivatives(self._original(s))
        return p, -d1, d2

    def breakpoints(self) -> FloatArray:
        return self._breaks.copy()


@dataclass(frozen=True)
class ChainedCurve(CurveBase):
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
    _table: tuple[FloatArray, NDArray[np.intp], FloatArray, FloatArray, NDArray[np.bool_]] = field(
        init=False, repr=False, compare=False
    )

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
    def description(self) -> str:
        """``route of N pieces (FIRST -> ... -> LAST, LENGTH m)``."""
        names = list(self.names)
        shown = " -> ".join(names if len(names) <= 3 else [names[0], "...", names[-1]])
        return f"route of {len(names)} pieces ({shown}, {self.length:.6g} m)"

    @property
    def closed(self) -> bool:
        return False

    @property
    def offsets(self) -> FloatArray:
        """Station [m] where each piece starts, and the route's length last."""
        return self._offsets.copy()

    def _evaluate(self, s: ArrayLike, *names: str) -> list[FloatArray]:
        """Each piece evaluated once for the stations that fall on it: its :meth:`frame` for
        all four quantities, else the one quantity asked for."""
        if names == FRAME_NAMES:
            return self._by_piece(s, "frame")
        return [self._by_piece(s, name)[0] for name in names]

    def _by_piece(self, s: ArrayLike, method: str) -> list[FloatArray]:
        """``method`` of each piece at the stations on it (local stations clipped into the
        piece's breakpoint interval), as arrays over all of ``s``."""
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

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        p, d1, d2 = self._by_piece(s, "derivatives")
        return p, d1, d2

    def breakpoints(self) -> FloatArray:
        return self._table[0].copy()


def opendrive_route_curve(network: object, legs: Sequence[RouteLeg]) -> ChainedCurve:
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
    pieces: list[Curve] = []
    names: list[str] = []
    for leg in legs:
        road = network.road(leg.road_id)  # type: ignore[attr-defined]  # network: object, lazy import
        station = 0.0 if leg.forward else road.length
        lane = LaneCurve(road, leg.entry_lane, closed=False, station=station)
        # closed=False: a LaneCurve's closed is a bool (Curve) once built
        lane_curve = cast(Curve, lane)
        piece: Curve = lane_curve if leg.forward else ReversedCurve(lane_curve)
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
