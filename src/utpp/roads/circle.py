"""A circular road (paper, section B "Circles", eq. 45, and section C, eq. 40-42)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.kernels.road import RoadTable
from utpp.roads.base import Lookahead
from utpp.roads.table import circle_table, lookahead_points

__all__ = ["Circle"]


@dataclass(frozen=True)
class Circle:
    """A circular road with centre ``(xc, yc)`` and ``radius``, travelled ``ccw`` or ``cw``.

    Parameters
    ----------
    xc, yc : float
        Centre [m].
    radius : float
        Radius ``R_C`` [m], > 0.
    direction : {"ccw", "cw"}
        Direction of travel: counter-clockwise (centre on the left) or clockwise.
    """

    xc: float
    yc: float
    radius: float
    direction: Literal["ccw", "cw"] = "ccw"

    def __post_init__(self) -> None:
        for name in ("xc", "yc", "radius"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"Circle.{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, value)
        if self.radius <= 0.0:
            raise ValueError(f"Circle.radius must be > 0 m, got {self.radius!r}")
        if self.direction not in ("ccw", "cw"):
            raise ValueError(f"Circle.direction must be 'ccw' or 'cw', got {self.direction!r}")

    @property
    def sense(self) -> float:
        """+1 for counter-clockwise travel, -1 for clockwise."""
        return 1.0 if self.direction == "ccw" else -1.0

    @cached_property
    def table(self) -> RoadTable:
        """The compiled road model (:mod:`utpp.kernels.road`), built once."""
        return circle_table(self.xc, self.yc, self.radius, self.sense)

    def lookahead(
        self, poses: ArrayLike, distance: ArrayLike, station: ArrayLike | None = None
    ) -> Lookahead:
        """Intersection of the look-ahead circle with the road, ahead in the travel direction.

        With the centre ``C^V`` in the vehicle frame (eq. 45), ``c = |C^V|`` and the unit
        vectors ``e = C^V / c``, ``e_perp = (-e_y, e_x)``, the two intersections are
        ``a e -+ h e_perp`` with ``a = (c^2 + d_l^2 - R_C^2) / (2 c)`` and
        ``h = sqrt(d_l^2 - a^2)``. This is eq. 40-42 without inverse trigonometry:
        ``a / d_l = cos(alpha_1)`` is the law-of-cosines ratio of eq. 40 and ``e`` holds
        ``cos`` and ``sin`` of the quadrant-correct ``alpha_2`` of eq. 41. Of the two, the
        root ``a e - s h e_perp`` (``s`` = +1 for ccw, -1 for cw) is the one ahead of the
        vehicle's projection in the direction of travel. When the vehicle runs along the
        road this is also the root with the smaller ``|alpha_2 +- alpha_1|`` that the paper
        takes; unlike the paper's rule it keeps the direction of travel when the vehicle
        points away from the road.

        Parameters
        ----------
        poses : array_like, shape (..., 3)
            Rear-axle poses ``(x, y, yaw)`` [m, m, rad].
        distance : array_like, shape (...) or scalar
            Look-ahead distance ``d_l`` [m], > 0.
        station : array_like, optional
            Not needed on a circle (accepted for the :class:`~utpp.roads.Road` interface).

        Returns
        -------
        Lookahead
            Target points in the vehicle frames. ``fallback`` where the circles do not meet
            (``d_l < |c - R_C|`` or ``d_l > c + R_C``): the target is then the road point
            on the line through the centre whose distance is closest to ``d_l``, i.e.
            ``(c - R_C) e`` or ``(c + R_C) e``. At the centre itself (``c = 0``) every road
            point is equally far and the target is the one straight ahead.

        References
        ----------
        Paper eq. 40-42, 45.
        """
        point, fallback = lookahead_points(self.table, poses, distance, None)
        return Lookahead(point, fallback)

    def _radial(self, points: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        p = np.asarray(points, dtype=np.float64)
        rx, ry = p[..., 0] - self.xc, p[..., 1] - self.yc
        rho = np.hypot(rx, ry)
        # At the centre every road point is nearest; take the one in the +x direction.
        safe = np.where(rho > 0.0, rho, 1.0)
        return np.where(rho > 0.0, rx / safe, 1.0), np.where(rho > 0.0, ry / safe, 0.0), rho

    @property
    def length(self) -> float:
        """Circumference ``2 pi R`` [m]."""
        return 2.0 * math.pi * self.radius

    @property
    def closed(self) -> bool:
        """True: the station wraps at :attr:`length`."""
        return True

    def curvature_at(self, station: ArrayLike) -> NDArray[np.float64]:
        """``+-1 / R`` [1/m] by the sense of travel."""
        return np.full(np.shape(station), self.sense / self.radius)

    def project(self, points: ArrayLike, hint: ArrayLike | None = None) -> NDArray[np.float64]:
        """Station [m] of the nearest road point: arc length in the travel direction from the
        point at angle 0 (east of the centre), in ``[0, 2 pi R)``; ``hint`` is unused."""
        ux, uy, _ = self._radial(points)
        angle = np.mod(self.sense * np.arctan2(uy, ux), 2.0 * math.pi)
        return self.radius * angle

    def lateral_offset(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Signed distance [m] from the road, positive left of the direction of travel
        (inside the circle for ccw travel)."""
        _, _, rho = self._radial(points)
        return self.sense * (self.radius - rho)

    def nearest_point(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """The road point [m] nearest to each global point."""
        return self.with_offset(points, 0.0)

    def heading_at(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Tangent direction of travel [rad] at the road point nearest to each point."""
        ux, uy, _ = self._radial(points)
        return np.arctan2(uy, ux) + self.sense * (math.pi / 2.0)

    def with_offset(
        self, points: ArrayLike, offset: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Move each point radially to the signed lateral ``offset`` [m] (``|offset| < R``)."""
        ux, uy, _ = self._radial(points)
        rho = self.radius - self.sense * np.asarray(offset, dtype=np.float64)
        return np.stack((self.xc + rho * ux, self.yc + rho * uy), axis=-1)

    def outline(self, bounds: tuple[float, float, float, float]) -> NDArray[np.float64]:
        """The whole circle, 721 points [m] (``bounds`` is not needed)."""
        t = np.linspace(0.0, 2.0 * math.pi, 721)
        return np.stack((self.xc + self.radius * np.cos(t), self.yc + self.radius * np.sin(t)), -1)
