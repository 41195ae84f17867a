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

:func:`smooth_polyline` replaces the polyline by a natural cubic spline through its vertices
(C2: position, tangent and curvature continuous), parameterized by the polyline's arc length
at the knots. Between two vertices a cubic spline bulges away from the straight piece; where
it leaves the polyline by more than ``max_deviation`` the midpoint of that piece (a point of
the polyline) is added as a knot, and the spline is refitted, until every piece is within the
bound (measured at :data:`SAMPLES` points per knot interval against the nearest of the
polyline's pieces nearby). :func:`steering_jitter` measures the effect on a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

__all__ = ["MAX_ROUNDS", "SAMPLES", "SmoothedCurve", "smooth_polyline", "steering_jitter"]

FloatArray = NDArray[np.float64]

SAMPLES: Final[int] = 32
"""Points per knot interval where the deviation from the polyline is measured."""
MAX_ROUNDS: Final[int] = 40
"""Most refits (each adds knots where the spline leaves the polyline by too much)."""


def _segment_distance(q: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance [m] of points ``q`` from segments ``a b`` (all ``(..., 2)``)."""
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    t = np.clip(np.sum((q - a) * ab, axis=-1) / den, 0.0, 1.0)
    foot = a + t[..., None] * ab
    return np.hypot(*np.moveaxis(q - foot, -1, 0))


@dataclass(frozen=True)
class SmoothedCurve:
    """A natural cubic spline through points of a polyline, as a
    :class:`~utpp.roads.curve.Curve`.

    Parameters
    ----------
    knots : ndarray, shape (m,)
        Stations [m] of the knots: the polyline's arc length at each of them.
    points : ndarray, shape (m, 2)
        The knots [m] (the polyline's vertices and the points added on it).
    deviation : float
        Largest measured distance [m] of the spline from the polyline.
    """

    knots: FloatArray
    points: FloatArray
    deviation: float
    _spline: CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_spline", CubicSpline(self.knots, self.points, bc_type="natural"))

    @property
    def length(self) -> float:
        """Station range [m] (the polyline's length)."""
        return float(self.knots[-1])

    @property
    def closed(self) -> bool:
        return False

    def _s(self, s: ArrayLike) -> FloatArray:
        return np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)

    def derivatives(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``c, c', c''`` [m, 1, 1/m] of the spline at stations ``s``."""
        u = self._s(s)
        return self._spline(u), self._spline(u, 1), self._spline(u, 2)

    def frame(self, s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``point, heading, curvature, speed``: heading ``atan2(c'_y, c'_x)``, curvature
        ``(c' x c'') / |c'|^3``, speed ``|c'|``."""
        p, d1, d2 = self.derivatives(s)
        speed = np.hypot(d1[..., 0], d1[..., 1])
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        return p, np.arctan2(d1[..., 1], d1[..., 0]), cross / speed**3, speed

    def point(self, s: ArrayLike) -> FloatArray:
        return self._spline(self._s(s))

    def heading(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[1]

    def curvature(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[2]

    def speed(self, s: ArrayLike) -> FloatArray:
        return self.frame(s)[3]

    def breakpoints(self) -> FloatArray:
        """The knots (the spline's third derivative jumps there)."""
        return self.knots.copy()


def _deviation(spline: CubicSpline, knots: FloatArray, vertices: FloatArray, sv: FloatArray):
    """Per knot interval: the largest distance of the spline from the polyline."""
    t = np.linspace(0.0, 1.0, SAMPLES + 1)[1:-1]
    u = knots[:-1, None] + t * np.diff(knots)[:, None]
    q = spline(u)  # (m-1, SAMPLES-1, 2)
    # the polyline piece holding each sample's station, and its neighbours
    k = np.clip(np.searchsorted(sv, u, side="right") - 1, 0, len(sv) - 2)
    best = np.full(u.shape, np.inf)
    for off in (-1, 0, 1):
        j = np.clip(k + off, 0, len(sv) - 2)
        best = np.minimum(best, _segment_distance(q, vertices[j], vertices[j + 1]))
    return best.max(axis=1)


def smooth_polyline(vertices: ArrayLike, max_deviation: float) -> SmoothedCurve:
    """A natural cubic spline through the vertices of a polyline, within ``max_deviation``.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        Distinct consecutive vertices [m] (as :class:`~utpp.roads.curve.Polyline` keeps).
    max_deviation : float
        Largest distance [m] of the spline from the polyline, > 0 (for example 0.01).

    Raises
    ------
    ValueError
        For a ``max_deviation`` that is not a finite number > 0, fewer than 2 vertices, or a
        polyline the bound cannot be met on within :data:`MAX_ROUNDS` refits.
    """
    if not (isinstance(max_deviation, int | float) and math.isfinite(max_deviation)):
        raise ValueError(f"smoothing = {max_deviation!r}: must be a finite number of metres > 0")
    if max_deviation <= 0.0:
        raise ValueError(f"smoothing = {max_deviation!r}: must be > 0 m")
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    if len(v) < 2:
        raise ValueError(f"smoothing needs at least 2 vertices, got {len(v)}")
    sv = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(v, axis=0).T))))
    knots, points = sv.copy(), v.copy()
    for _ in range(MAX_ROUNDS):
        spline = CubicSpline(knots, points, bc_type="natural")
        dev = _deviation(spline, knots, v, sv)
        bad = np.flatnonzero(dev > max_deviation)
        if not bad.size:
            return SmoothedCurve(knots, points, float(dev.max()))
        # halve each knot interval that leaves the polyline by too much (a point of the
        # polyline at the mid station)
        mid = 0.5 * (knots[bad] + knots[bad + 1])
        k = np.clip(np.searchsorted(sv, mid, side="right") - 1, 0, len(sv) - 2)
        f = ((mid - sv[k]) / (sv[k + 1] - sv[k]))[:, None]
        new = v[k] + f * (v[k + 1] - v[k])
        order = np.argsort(np.concatenate((knots, mid)), kind="stable")
        knots = np.concatenate((knots, mid))[order]
        points = np.concatenate((points, new))[order]
    raise ValueError(
        f"smoothing = {max_deviation!r} m: the spline still leaves the polyline by "
        f"{float(dev.max()):.3g} m after {MAX_ROUNDS} refits"
    )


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
