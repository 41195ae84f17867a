"""Smoothed centre lines of polylines, within a stated maximum deviation.

Lanelet centre lines (CommonRoad, Lanelet2) are polylines: straight pieces between vertices a
few metres apart, with a kink at every vertex. Pure pursuit on a polyline, at a vertex:

* ``exact`` look-ahead: the target is the first intersection of the look-ahead circle with the
  polyline itself. It moves continuously, but the direction it moves in turns abruptly when
  it passes a vertex, and the vehicle's projection jumps from one piece's normal to the
  next's at the vertex, so the steering angle has a kink (its rate jumps) each time the target
  or the projection crosses a vertex;
* ``osculating`` look-ahead: the Menger circle through the waypoint at the look-ahead
  distance and its two neighbours; the triple changes when the target passes a vertex, so the
  circle, and with it the steering angle, jumps from one vertex to the next.

:func:`smooth_polyline` replaces the polyline by a cubic smoothing spline (C2: position,
tangent and curvature continuous; ``scipy.interpolate.make_smoothing_spline``, the minimiser
of ``sum |c(u_i) - p_i|^2 + lam * integral |c''|^2``, each coordinate in the polyline's arc
length ``u``) through points ``p_i`` of the polyline every :data:`SPACING` m and at every
vertex. The penalty ``lam`` is the largest (the smoothest curve) whose distance from the
polyline stays within ``max_deviation``, found by bisection in ``log lam``; the distance is
measured at :data:`SAMPLES` points per data interval against the nearest of the polyline's
pieces nearby. (A spline *interpolating* the vertices is no answer: between vertices a few
metres apart it bulges away from the straight pieces by up to the sagitta ``h^2 kappa / 8``,
and forcing it back by added points makes it ring at every vertex.) :func:`steering_jitter`
measures the effect on a run.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

__all__ = [
    "MAX_ROUNDS",
    "SAMPLES",
    "SPACING",
    "SmoothedCurve",
    "smooth_polyline",
    "steering_jitter",
]

FloatArray = NDArray[np.float64]

SAMPLES: Final[int] = 8
"""Points per data interval where the deviation from the polyline is measured."""
SPACING: Final[float] = 0.5
"""Largest spacing [m] of the polyline points the spline is fitted to."""
MAX_ROUNDS: Final[int] = 60
"""Bisection steps on ``log lam``."""


def _segment_distance(q: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance [m] of points ``q`` from segments ``a b`` (all ``(..., 2)``)."""
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    t = np.clip(np.sum((q - a) * ab, axis=-1) / den, 0.0, 1.0)
    foot = a + t[..., None] * ab
    return np.hypot(*np.moveaxis(q - foot, -1, 0))


@dataclass(frozen=True)
class SmoothedCurve:
    """A cubic smoothing spline of a polyline, as a :class:`~utpp.roads.curve.Curve`.

    Parameters
    ----------
    spline : scipy.interpolate.BSpline
        The spline ``(x, y)`` in the station ``u`` [m] (the polyline's arc length at the
        data points).
    length : float
        Station range [m] (the polyline's length).
    deviation : float
        Largest measured distance [m] of the spline from the polyline.
    lam : float
        The smoothing penalty used.
    """

    spline: BSpline
    length_: float
    deviation: float
    lam: float

    @property
    def length(self) -> float:
        """Station range [m] (the polyline's length)."""
        return float(self.length_)

    @property
    def closed(self) -> bool:
        return False

    def _s(self, s: ArrayLike) -> FloatArray:
        return np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``c, c', c''`` [m, 1, 1/m] of the spline at stations ``s``."""
        u = self._s(s)
        return self.spline(u), self.spline(u, 1), self.spline(u, 2)

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed``: heading ``atan2(c'_y, c'_x)``, curvature
        ``(c' x c'') / |c'|^3``, speed ``|c'|``."""
        p, d1, d2 = self.derivatives(s)
        speed = np.hypot(d1[..., 0], d1[..., 1])
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        return p, np.arctan2(d1[..., 1], d1[..., 0]), cross / speed**3, speed

    def point(self, s: ArrayLike) -> FloatArray:
        return self.spline(self._s(s))

    def heading(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[1]

    def curvature(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[2]

    def speed(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[3]

    def breakpoints(self) -> FloatArray:
        """The spline's distinct knots in ``[0, length]`` (its third derivative jumps)."""
        t = np.unique(np.clip(self.spline.t, 0.0, self.length))
        return t


def _deviation(spline: BSpline, u: FloatArray, vertices: FloatArray, sv: FloatArray) -> float:
    """Largest distance [m] of the spline from the polyline, at SAMPLES points per data
    interval (against the piece holding each sample's station and its neighbours)."""
    t = np.linspace(0.0, 1.0, SAMPLES + 1)[:-1]
    w = np.append((u[:-1, None] + t * np.diff(u)[:, None]).reshape(-1), u[-1])
    q = spline(w)
    k = np.clip(np.searchsorted(sv, w, side="right") - 1, 0, len(sv) - 2)
    best = np.full(w.shape, np.inf)
    for off in (-2, -1, 0, 1, 2):
        j = np.clip(k + off, 0, len(sv) - 2)
        best = np.minimum(best, _segment_distance(q, vertices[j], vertices[j + 1]))
    return float(best.max())


def _fit(u: FloatArray, p: FloatArray, lam: float) -> BSpline:
    # scipy.interpolate (0.8 s to import) only where a centre line is smoothed
    from scipy.interpolate import BSpline, make_smoothing_spline

    sx = make_smoothing_spline(u, p[:, 0], lam=lam)
    sy = make_smoothing_spline(u, p[:, 1], lam=lam)
    return BSpline(sx.t, np.column_stack((sx.c, sy.c)), sx.k, extrapolate=True)


def smooth_polyline(vertices: ArrayLike, max_deviation: float) -> SmoothedCurve:
    """The smoothest cubic smoothing spline of a polyline within ``max_deviation``.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        Distinct consecutive vertices [m] (as :class:`~utpp.roads.curve.Polyline` keeps).
    max_deviation : float
        Largest distance [m] of the spline from the polyline, > 0 (for example 0.01).

    Raises
    ------
    ValueError
        For a ``max_deviation`` that is not a finite number > 0, or fewer than 2 vertices.
    """
    if isinstance(max_deviation, bool) or not (
        isinstance(max_deviation, int | float) and math.isfinite(max_deviation)
    ):
        raise ValueError(f"smoothing = {max_deviation!r}: must be a finite number of metres > 0")
    if max_deviation <= 0.0:
        raise ValueError(f"smoothing = {max_deviation!r}: must be > 0 m")
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    if len(v) < 2:
        raise ValueError(f"smoothing needs at least 2 vertices, got {len(v)}")
    sv = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(v, axis=0).T))))
    # data: every vertex, and points of each piece every SPACING m at most
    parts = [
        np.linspace(a, b, max(2, math.ceil((b - a) / SPACING) + 1))[:-1]
        for a, b in itertools.pairwise(sv)
    ]
    u = np.append(np.concatenate(parts), sv[-1])
    k = np.clip(np.searchsorted(sv, u, side="right") - 1, 0, len(sv) - 2)
    f = ((u - sv[k]) / (sv[k + 1] - sv[k]))[:, None]
    p = v[k] + f * (v[k + 1] - v[k])
    if len(u) < 5:  # too few points to smooth: the polyline's own points (a line)
        u = np.linspace(0.0, sv[-1], 5)
        k = np.clip(np.searchsorted(sv, u, side="right") - 1, 0, len(sv) - 2)
        f = ((u - sv[k]) / (sv[k + 1] - sv[k]))[:, None]
        p = v[k] + f * (v[k + 1] - v[k])
    lo, hi = -12.0, 12.0  # log10 lam: lo (almost interpolating) always meets the bound
    best = None
    for _ in range(MAX_ROUNDS):
        mid = 0.5 * (lo + hi)
        spline = _fit(u, p, 10.0**mid)
        dev = _deviation(spline, u, v, sv)
        if dev <= max_deviation:
            lo, best = mid, (spline, dev, 10.0**mid)
        else:
            hi = mid
        if hi - lo < 0.05:
            break
    if best is None:
        spline = _fit(u, p, 10.0**lo)
        dev = _deviation(spline, u, v, sv)
        if dev > max_deviation:
            raise ValueError(
                f"smoothing = {max_deviation!r} m: even the least smoothed spline leaves the "
                f"polyline by {dev:.3g} m"
            )
        best = (spline, dev, 10.0**lo)
    return SmoothedCurve(best[0], float(sv[-1]), best[1], best[2])


def steering_jitter(steer: ArrayLike, dt: float) -> dict[str, float]:
    """Steering jitter of a run: statistics of the steering rate's changes.

    Parameters
    ----------
    steer : array_like, shape (n,)
        Steering angles [rad] of consecutive steps (NaN rows after the run's end dropped).
    dt : float
        Period [s].

    Returns
    -------
    dict
        ``rms_rate`` [rad/s], the RMS steering rate ``diff(steer) / dt``; ``rms_jerk`` and
        ``max_jerk`` [rad/s^2], the RMS and largest change of that rate per period
        (``diff(steer, 2) / dt^2``): a kink of the steering angle at a vertex shows up there.
    """
    d = np.asarray(steer, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size < 3:
        raise ValueError(f"steering_jitter needs at least 3 finite steps, got {d.size}")
    rate = np.diff(d) / dt
    jerk = np.diff(d, 2) / dt**2
    return {
        "rms_rate": float(np.sqrt(np.mean(rate**2))),
        "rms_jerk": float(np.sqrt(np.mean(jerk**2))),
        "max_jerk": float(np.max(np.abs(jerk))),
    }
