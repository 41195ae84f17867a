"""The road interface shared by every road geometry.

Every road is *directed*: it has a direction of travel, and "left" means left of that
direction. All methods are vectorized over leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.kernels.road import RoadTable

__all__ = ["Lookahead", "Road"]


@dataclass(frozen=True)
class Lookahead:
    """Look-ahead points of a batch of poses, in each pose's vehicle frame.

    Attributes
    ----------
    point : ndarray, shape (..., 2)
        The target point ``(x_e^V, y_e^V)`` [m] in the vehicle frame (rear axle origin).
    fallback : ndarray of bool, shape (...)
        True where the look-ahead circle of radius ``d_l`` does not meet the road and the
        documented fallback was used: the target is then the road point whose distance from
        the rear axle is closest to ``d_l`` (the nearest road point when the road is farther
        than ``d_l``). That point is where the intersection ends up at tangency, so the target
        is continuous across the switch.
    """

    point: NDArray[np.float64]
    fallback: NDArray[np.bool_]


@runtime_checkable
class Road(Protocol):
    """A directed road centre line that a vehicle tracks.

    ``station`` arguments are optional road stations [m] (arc length along the road) of the
    poses or points, from :meth:`project`: roads whose projection needs a search (curves,
    polylines) start it there, so that a step of a simulation costs the same on a short and a
    very long road; closed-form roads (lines, circles) ignore them. In :meth:`lookahead` the
    station may belong to a reference pose (UTPP passes the station of the mean pose to all
    of its sigma points).
    """

    @property
    def table(self) -> RoadTable:
        """The compiled road model (:mod:`utpp.kernels.road`) every kernel evaluates."""
        ...

    @property
    def length(self) -> float:
        """Station range [m] (``inf`` for an unbounded line)."""
        ...

    @property
    def closed(self) -> bool:
        """Whether the station wraps (a loop)."""
        ...

    def curvature_at(self, station: ArrayLike) -> NDArray[np.float64]:
        """Signed road curvature [1/m] (left turns positive) at stations [m]."""
        ...

    def project(self, points: ArrayLike, hint: ArrayLike | None = None) -> NDArray[np.float64]:
        """Station [m] of the road point nearest to each global point ``(..., 2)``, searched
        near ``hint`` when given."""
        ...

    def lookahead(
        self, poses: ArrayLike, distance: ArrayLike, station: ArrayLike | None = None
    ) -> Lookahead:
        """Look-ahead point at ``distance`` [m] from the rear axle, ahead in the direction
        of travel, in the vehicle frame of each pose ``(..., 3)``."""
        ...

    def lateral_offset(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Signed distance [m] of global points ``(..., 2)`` from the road, left positive."""
        ...

    def nearest_point(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """The road point ``(..., 2)`` [m] nearest to each global point."""
        ...

    def heading_at(
        self, points: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Road heading [rad] (direction of travel) at the road point nearest to each point."""
        ...

    def with_offset(
        self, points: ArrayLike, offset: ArrayLike, station: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Move each point along the road normal to the signed lateral ``offset`` [m]."""
        ...

    def outline(self, bounds: tuple[float, float, float, float]) -> NDArray[np.float64]:
        """Points ``(N, 2)`` [m] for drawing the road inside ``(xmin, xmax, ymin, ymax)``."""
        ...
