"""A directed straight road (paper, section B "Straight lines", eq. 8-17 and 24-26)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.kernels.road import RoadTable
from utpp.roads.base import Lookahead
from utpp.roads.table import line_table, lookahead_points

__all__ = ["Line"]


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"Line.{name} must be a finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class Line:
    """A straight road through ``(x0, y0)`` travelled in the direction ``heading``.

    The paper writes the road as ``y = m x + c`` (eq. 8), which cannot hold a road parallel to
    the y axis; a point and a heading hold every direction. :meth:`from_slope_intercept`
    builds the paper's form, travelled towards +x.

    Parameters
    ----------
    x0, y0 : float
        A point of the road [m].
    heading : float
        Direction of travel [rad], measured counter-clockwise from the global x axis.
    """

    x0: float
    y0: float
    heading: float

    def __post_init__(self) -> None:
        for name in ("x0", "y0", "heading"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))

    @classmethod
    def from_slope_intercept(cls, slope: float, intercept: float) -> Line:
        """The paper's road ``y = slope * x + intercept`` (eq. 8), travelled towards +x.

        The heading is ``psi_m = arctan(slope)`` (eq. 10).
        """
        slope = _finite("slope", slope)
        return cls(0.0, _finite("intercept", intercept), math.atan(slope))

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit vector of the direction of travel, shape (2,)."""
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    @cached_property
    def table(self) -> RoadTable:
        """The compiled road model (:mod:`utpp.kernels.road`), built once."""
        return line_table(self.x0, self.y0, self.heading)

    def lookahead(
        self, poses: ArrayLike, distance: ArrayLike, station: ArrayLike | None = None
    ) -> Lookahead:
        """Intersection of the look-ahead circle with the road, ahead in the travel direction.

        In the vehicle frame of each pose (rear axle at the origin) the road passes through
        ``p^V`` with direction ``u^V = (cos(psi_m - psi), sin(psi_m - psi))`` (eq. 11). Its
        foot point is ``n = p^V - (p^V . u^V) u^V`` with ``|n| = |u^V x p^V|``, and the
        intersections with ``|q| = d_l`` are ``n +- sqrt(d_l^2 - |n|^2) u^V``. The ``+``
        root is the one ahead in the direction of travel; when the vehicle heads within 90
        degrees of the road it is also the root with the larger ``x^V``, which is the root
        the paper takes in eq. 26. This form needs no slope, so it also holds where
        ``m^V`` is infinite (the road perpendicular to the vehicle, where eq. 17 fails).

        Parameters
        ----------
        poses : array_like, shape (..., 3)
            Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        distance : array_like, shape (...) or scalar
            Look-ahead distance ``d_l`` [m], > 0.
        station : array_like, optional
            Not needed on a line (accepted for the :class:`~utpp.roads.Road` interface).

        Returns
        -------
        Lookahead
            Target points in the vehicle frames; ``fallback`` where ``|n| > d_l`` (then the
            target is the foot point ``n``, the nearest road point).

        References
        ----------
        Paper eq. 11, 17, 18, 24-26.
        """
        point, fallback = lookahead_points(self.table, poses, distance, None)
        return Lookahead(point, fallback)

    @property
    def length(self) -> float:
        """``inf``: a line has no end."""
        return math.inf

    @property
    def closed(self) -> bool:
        """False."""
        return False

    def curvature_at(self, station: ArrayLike) -> NDArray[np.float64]:
        """0 [1/m] everywhere."""
        return np.zeros(np.shape(station))

    def project(self, points: ArrayLike, hint: ArrayLike | None = None) -> NDArray[np.float64]:
        """Station [m] of the foot point of each point (:meth:`station`; ``hint`` unused)."""
        return self.station(points)

    def lateral_offset(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Signed distance [m] from the road, positive left of the direction of travel."""
        p = np.asarray(points, dtype=np.float64)
        ch, sh = math.cos(self.heading), math.sin(self.heading)
        return ch * (p[..., 1] - self.y0) - sh * (p[..., 0] - self.x0)

    def station(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance [m] along the road from ``(x0, y0)`` to the foot point of each point."""
        p = np.asarray(points, dtype=np.float64)
        ch, sh = math.cos(self.heading), math.sin(self.heading)
        return ch * (p[..., 0] - self.x0) + sh * (p[..., 1] - self.y0)

    def point_at(self, station: ArrayLike, offset: ArrayLike = 0.0) -> NDArray[np.float64]:
        """Global point [m] at ``station`` along the road and signed lateral ``offset``."""
        s = np.asarray(station, dtype=np.float64)
        t = np.asarray(offset, dtype=np.float64)
        ch, sh = math.cos(self.heading), math.sin(self.heading)
        return np.stack((self.x0 + ch * s - sh * t, self.y0 + sh * s + ch * t), axis=-1)

    def nearest_point(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Foot point [m] of each global point on the road."""
        return self.point_at(self.station(points))

    def heading_at(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """The road's heading [rad], the same everywhere."""
        return np.full(np.shape(points)[:-1], self.heading)

    def with_offset(
        self, points: ArrayLike, offset: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Move each point along the road normal to the signed lateral ``offset`` [m]."""
        return self.point_at(self.station(points), offset)

    def outline(self, bounds: tuple[float, float, float, float]) -> NDArray[np.float64]:
        """The part of the road that crosses the box ``(xmin, xmax, ymin, ymax)`` [m]."""
        xmin, xmax, ymin, ymax = bounds
        corners = np.array([[xmin, ymin], [xmin, ymax], [xmax, ymin], [xmax, ymax]])
        s = self.station(corners)
        return self.point_at(np.linspace(s.min(), s.max(), 2))
