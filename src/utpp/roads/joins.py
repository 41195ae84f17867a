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

__all__ = ["JOINT_TOLERANCE", "first_crossing", "join_polylines"]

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


def first_crossing(points: ArrayLike) -> tuple[int, int, FloatArray] | None:
    """The first pair of pieces of a polyline ``(n, 2)`` that meet other than at a shared
    vertex: ``(i, j, point)`` with ``i < j`` the pieces (piece ``i`` joins vertices ``i`` and
    ``i + 1``) and the point where they meet; None for a simple polyline. Consecutive pieces
    are not compared (they share a vertex); pieces that touch or overlap count as meeting.
    Compared in blocks of rows, so the memory stays bounded for long polylines."""
    p = np.asarray(points, dtype=np.float64)
    a, b = p[:-1], p[1:]
    n = len(a)
    if n < 3:
        return None
    d = b - a
    block = max(1, 4_000_000 // n)
    for start in range(0, n, block):
        i = np.arange(start, min(start + block, n))[:, None]
        j = np.arange(n)[None, :]

        # orientations of each piece's ends against the other piece's line
        def cross(o: FloatArray, u: FloatArray, q: FloatArray) -> FloatArray:
            return u[..., 0] * (q[..., 1] - o[..., 1]) - u[..., 1] * (q[..., 0] - o[..., 0])

        ai, di, aj, bj, dj = a[i], d[i], a[j], b[j], d[j]
        o1, o2 = cross(ai, di, aj), cross(ai, di, bj)
        o3, o4 = cross(aj, dj, ai), cross(aj, dj, b[i])
        meet = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0) & (j > i + 1)
        # collinear pieces meet only where their extents overlap
        collinear = (o1 == 0.0) & (o2 == 0.0)
        if np.any(collinear & meet):
            lo_i, hi_i = np.minimum(ai, b[i]), np.maximum(ai, b[i])
            lo_j, hi_j = np.minimum(aj, bj), np.maximum(aj, bj)
            overlap = np.all((lo_i <= hi_j) & (lo_j <= hi_i), axis=-1)
            meet &= ~collinear | overlap
        if p.shape[0] > 3 and np.allclose(p[0], p[-1]):
            meet[:, :] &= ~((i == 0) & (j == n - 1))  # a closed polyline's seam
        if np.any(meet):
            r, c = np.argwhere(meet)[0]
            k, m = int(i[r, 0]), int(c)
            denom = float(d[k, 0] * d[m, 1] - d[k, 1] * d[m, 0])
            w = a[m] - a[k]
            t = 0.0 if denom == 0.0 else float(w[0] * d[m, 1] - w[1] * d[m, 0]) / denom
            return k, m, a[k] + np.clip(t, 0.0, 1.0) * d[k]
    return None
