"""Joining centre-line polylines end to start (the lanelets of a CommonRoad or Lanelet2 route).

Consecutive lanelets share their joint (the end of a lanelet's bounds are the start of its
successor's), so the first vertex of each successor duplicates the last vertex of its
predecessor: :func:`join_polylines` drops it, and the route has no seam (no zero-length piece,
no repeated station). A joint whose two vertices are farther apart than
:data:`JOINT_TOLERANCE` is refused (:class:`~utpp.errors.RouteError`, naming the two lanelets
and the gap): the lanelets are not successors in space, whatever the file says.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import RouteError

__all__ = ["JOINT_TOLERANCE", "join_polylines"]

FloatArray = NDArray[np.float64]

JOINT_TOLERANCE: Final[float] = 1e-3
"""Largest distance [m] between the end of a lanelet's centre line and the start of its
successor's for the two to be joined (the 1 mm of the centre-line bar)."""


def join_polylines(
    names: Sequence[str], lines: Sequence[ArrayLike], tolerance: float = JOINT_TOLERANCE
) -> FloatArray:
    """Vertices ``(N, 2)`` [m] of polylines joined end to start, the joint vertices once.

    Parameters
    ----------
    names : sequence of str
        A name for each polyline (its lanelet id), for messages.
    lines : sequence of array_like, shape (n_i, 2)
        Vertices in the order of travel.
    tolerance : float
        Largest gap [m] at a joint; the first vertex of each following polyline is dropped
        (it is the last vertex of the previous one, within this distance).

    Raises
    ------
    RouteError
        If a joint has a gap larger than ``tolerance``, naming the two polylines and the gap.
    """
    out: list[FloatArray] = []
    for k, (name, line) in enumerate(zip(names, lines, strict=True)):
        v = np.asarray(line, dtype=np.float64).reshape(-1, 2)
        if k:
            gap = float(np.hypot(*(v[0] - out[-1][-1])))
            if gap > tolerance:
                raise RouteError(
                    f"the route breaks between {names[k - 1]} and {name}: {names[k - 1]} ends "
                    f"at ({out[-1][-1][0]:.6g}, {out[-1][-1][1]:.6g}), {gap:.6g} m from the "
                    f"start of {name} at ({v[0][0]:.6g}, {v[0][1]:.6g}) (at most "
                    f"{tolerance:g} m joins)"
                )
            v = v[1:]
        out.append(v)
    return np.concatenate(out, axis=0)
