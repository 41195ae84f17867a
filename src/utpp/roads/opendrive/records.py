"""The records of an OpenDRIVE road as read: planView geometry, lane offsets, lane widths,
lanes, lane sections, road links, lane chains and sampled lanes, with the tolerances and the
error and warning classes of the reader (package docstring of :mod:`utpp.roads.opendrive`)."""

from __future__ import annotations

import itertools
import math
import operator
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import MapError, UtppWarning
from utpp.roads.segments import Segment

FloatArray = NDArray[np.float64]
Terms = tuple[FloatArray, FloatArray, FloatArray]


JOIN_TOLERANCE: Final[float] = 1e-3
"""Largest jump [m] of a planView joint, the lane offset or a lane border that is not reported."""

KINK_TOLERANCE_DEG: Final[float] = 0.5
"""Largest heading change [deg] at a planView joint that is not reported."""

LENGTH_ROUNDING: Final[float] = 1e-6
"""Largest difference [m] between a road's ``length`` attribute and the end of its planView
that is taken for rounding: silent, and the attribute is kept."""

REFERENCE_LINE: Final[str] = "reference"
"""The lane id of the reference line itself (``t = 0``); lane 0 is the centre lane, which
the lane offset shifts (package docstring, "Lanes by link")."""


def length_tolerance(length: float) -> float:
    """Largest difference [m] between a road's ``length`` attribute and the end of its
    planView that is accepted: max(:data:`JOIN_TOLERANCE` = 1 mm, 1e-6 ``length``)."""
    return max(JOIN_TOLERANCE, 1e-6 * abs(length))


class OpenDriveError(MapError):
    """A file is not a readable ASAM OpenDRIVE road network; the message names where."""


class OpenDriveWarning(UtppWarning):
    """A readable file whose geometry jumps somewhere (a :class:`Discontinuity`)."""


def cubic_terms(coef: NDArray[np.float64], ds: FloatArray) -> Terms:
    """Value, first and second derivative of ``a + b ds + c ds^2 + d ds^3``, row-wise coef."""
    a, b, c, d = coef[..., 0], coef[..., 1], coef[..., 2], coef[..., 3]
    value = a + ds * (b + ds * (c + ds * d))
    slope = b + ds * (2.0 * c + 3.0 * d * ds)
    bend = 2.0 * c + 6.0 * d * ds
    return value, slope, bend


def cubic_minimum(
    a: float, b: float, c: float, d: float, low: float, high: float
) -> tuple[float, float]:
    """``(ds, value)`` of the minimum of ``a + b ds + c ds^2 + d ds^3`` on ``[low, high]``:
    at an end of the interval or at a root of the derivative ``b + 2 c ds + 3 d ds^2``."""
    candidates = [low, high]
    if d != 0.0:
        disc = c * c - 3.0 * b * d  # of 3 d x^2 + 2 c x + b, divided by 4
        if disc >= 0.0:
            root = math.sqrt(disc)
            # the two roots without cancellation: q = -(c + sign(c) root), x = q / 3d, b / q
            q = -(c + math.copysign(root, c))
            candidates += [q / (3.0 * d)] + ([b / q] if q != 0.0 else [])
    elif c != 0.0:
        candidates.append(-b / (2.0 * c))
    inside = [x for x in candidates if low <= x <= high]
    values = [a + x * (b + x * (c + x * d)) for x in inside]
    # the first smallest (the first NaN if any), as np.argmin, without building an array
    nan = any(v != v for v in values)
    k = int(np.argmin(values)) if nan else values.index(min(values))
    return inside[k], values[k]


def last_at_or_before(starts: FloatArray, s: FloatArray) -> NDArray[np.intp]:
    """Index of the last start ``<= s`` (-1 when ``s`` precedes every start)."""
    return np.searchsorted(starts, s, side="right") - 1


@dataclass(frozen=True)
class GeometryRecord:
    """A planView ``<geometry>`` record: a segment placed at road station ``s``.

    Parameters
    ----------
    s : float
        Road station of the start of the record [m].
    segment : Segment
        The shape, evaluated at the local station ``s_road - s``.
    """

    s: float
    segment: Segment

    @property
    def kind(self) -> str:
        """OpenDRIVE element name of the shape (``line``, ``arc``, ``spiral``, ...)."""
        return self.segment.kind

    @property
    def end_s(self) -> float:
        """Road station of the end of the record [m]."""
        return self.s + self.segment.length


@dataclass(frozen=True)
class LaneOffset:
    """A ``<laneOffset>`` record: ``a + b ds + c ds^2 + d ds^3`` [m], ``ds = s_road - s``.

    Parameters
    ----------
    s : float
        Road station where the record starts [m].
    a, b, c, d : float
        Coefficients [m], [1], [1/m], [1/m^2].
    """

    s: float
    a: float
    b: float
    c: float
    d: float


@dataclass(frozen=True)
class LaneWidth:
    """A lane ``<width>`` record (ASAM OpenDRIVE section "Lane width").

    The width is ``a + b ds + c ds^2 + d ds^3`` [m] with ``ds = s_road - s_section - s_offset``.

    Parameters
    ----------
    s_offset : float
        Start of the record relative to the start of its lane section [m] (``@sOffset``).
    a, b, c, d : float
        Coefficients [m], [1], [1/m], [1/m^2].
    """

    s_offset: float
    a: float
    b: float
    c: float
    d: float


@dataclass(frozen=True)
class Lane:
    """A ``<lane>`` of a lane section.

    Parameters
    ----------
    id : int
        Lane id: > 0 left of the centre lane, < 0 right of it, 0 the centre lane.
    type : str
        Lane type (``driving``, ``border``, ``sidewalk``, ...; ``none`` if absent on lane 0).
    widths : tuple of LaneWidth
        Width records in increasing ``s_offset`` (empty for the centre lane).
    predecessors, successors : tuple of int
        Ids named by the lane's ``<link>`` ``<predecessor>`` / ``<successor>`` elements, in file
        order (lanes of the previous / next lane section, or of the linked road at the first /
        last section); empty without a link.
    """

    id: int
    type: str
    widths: tuple[LaneWidth, ...]
    predecessors: tuple[int, ...] = ()
    successors: tuple[int, ...] = ()

    _offsets: FloatArray = field(init=False, repr=False, compare=False)
    _coefs: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        offsets = np.array([w.s_offset for w in self.widths], dtype=np.float64)
        if any(b - a < 0.0 for a, b in itertools.pairwise(offsets.tolist())):  # np.diff < 0
            raise ValueError(f"lane {self.id}: width records must have increasing sOffset")
        coefs = np.array([[w.a, w.b, w.c, w.d] for w in self.widths], dtype=np.float64)
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_coefs", coefs.reshape(-1, 4))

    def width(self, ds: ArrayLike) -> FloatArray:
        """Lane width [m] at ``ds`` [m] from the start of the lane section.

        The record used is the last one with ``s_offset <= ds`` (the first one before it).
        """
        return self._width_terms(np.asarray(ds, dtype=np.float64))[0]

    def _width_terms(self, ds: FloatArray) -> Terms:
        if not self.widths:
            raise ValueError(f"lane {self.id} has no <width> records")
        k = np.maximum(last_at_or_before(self._offsets, ds), 0)
        return cubic_terms(self._coefs[k], ds - self._offsets[k])

    def _width_limit(self, ds: float, *, before: bool) -> float | None:
        """Width [m] at ``ds``: of the record ending there if ``before``, else of the record
        starting there (as :meth:`width`); ``None`` without width records."""
        if not self.widths:
            return None
        side: Literal["left", "right"] = "left" if before else "right"
        k = max(int(np.searchsorted(self._offsets, ds, side=side)) - 1, 0)
        return float(cubic_terms(self._coefs[k], np.asarray(ds - self._offsets[k]))[0])


@dataclass(frozen=True)
class LaneSection:
    """A ``<laneSection>``: the lanes valid from road station ``s`` to the next section.

    Parameters
    ----------
    s : float
        Road station where the section starts [m].
    left : tuple of Lane
        Left lanes ordered from the centre outwards (ids 1, 2, ...).
    center : Lane or None
        The centre lane (id 0), ``None`` if the file has none.
    right : tuple of Lane
        Right lanes ordered from the centre outwards (ids -1, -2, ...).
    """

    s: float
    left: tuple[Lane, ...]
    center: Lane | None
    right: tuple[Lane, ...]

    def __post_init__(self) -> None:
        for side, lanes, sign in (("left", self.left, 1), ("right", self.right, -1)):
            ids = [lane.id for lane in lanes]
            if ids != [sign * (i + 1) for i in range(len(ids))]:
                expected = "1, 2, ..." if sign > 0 else "-1, -2, ..."
                raise ValueError(f"<{side}> lane ids must be {expected} without gaps, got {ids}")
        if self.center is not None and self.center.id != 0:
            raise ValueError(f"<center> lane id must be 0, got {self.center.id}")

    @property
    def lanes(self) -> tuple[Lane, ...]:
        """All lanes, from the leftmost to the rightmost."""
        centre = () if self.center is None else (self.center,)
        return (*reversed(self.left), *centre, *self.right)

    @property
    def lane_ids(self) -> tuple[int, ...]:
        """Lane ids from the leftmost to the rightmost."""
        return tuple(lane.id for lane in self.lanes)

    def lane(self, lane_id: int) -> Lane | None:
        """The lane with id ``lane_id``, or ``None`` if the section has none."""
        if lane_id > 0:
            return self.left[lane_id - 1] if lane_id <= len(self.left) else None
        if lane_id < 0:
            return self.right[-lane_id - 1] if -lane_id <= len(self.right) else None
        return self.center


@dataclass(frozen=True)
class RoadLink:
    """A road's ``<predecessor>`` or ``<successor>`` link (ASAM OpenDRIVE "Road linkage").

    Parameters
    ----------
    element_type : str
        ``road`` or ``junction``.
    element_id : str
        Id of the linked road or junction.
    contact_point : str or None
        ``start`` or ``end`` of the linked road; ``None`` when absent (junction links).
    """

    element_type: str
    element_id: str
    contact_point: str | None


@dataclass(frozen=True)
class RoadSummary:
    """What a CLI listing shows of a road; ``str()`` gives a one-line description."""

    id: str
    name: str
    length: float
    geometry_counts: tuple[tuple[str, int], ...]
    lanes: tuple[tuple[int, str], ...]
    lane_section_count: int

    def __str__(self) -> str:
        counts = ", ".join(f"{n} {kind}" for kind, n in self.geometry_counts)
        total = sum(n for _, n in self.geometry_counts)
        lanes = ", ".join(f"{lane_id} {lane_type}" for lane_id, lane_type in self.lanes)
        return (
            f"road {self.id} {self.name!r}: {self.length:.3f} m; "
            f"{total} geometry records ({counts}); "
            f"{self.lane_section_count} lane section(s); lanes: {lanes}"
        )


@dataclass(frozen=True)
class LaneChain:
    """One lane of a road followed by its lane links: one lane id per lane section.

    Built by :meth:`Road.lane_chain` (see the package docstring for the rules); the evaluation
    methods of :class:`Road` accept it wherever they accept a lane id.

    Parameters
    ----------
    road_id : str
        Id of the road.
    sections : tuple of (int, int)
        ``(section_index, lane_id)`` for consecutive lane sections of the road, in increasing
        ``s``: the lane is numbered ``lane_id`` in ``road.lane_sections[section_index]``.
    s_start, s_end : float
        Road stations [m] the chain covers: the start of its first section (0 for the road's
        first section) and the start of the section after its last one (the road length for
        the road's last section).
    reference : bool
        The reference line itself (:data:`REFERENCE_LINE`, ``t = 0``) rather than the lanes
        of ``sections`` (then all 0, on the whole road); False for lanes, the centre lane 0
        included.
    """

    road_id: str
    sections: tuple[tuple[int, int], ...]
    s_start: float
    s_end: float
    reference: bool = False

    def __post_init__(self) -> None:
        sections = tuple((operator.index(j), operator.index(i)) for j, i in self.sections)
        if not sections:
            raise ValueError(f"road {self.road_id}: LaneChain.sections must not be empty")
        indices = [j for j, _ in sections]
        if indices != list(range(indices[0], indices[0] + len(indices))) or indices[0] < 0:
            raise ValueError(
                f"road {self.road_id}: LaneChain.sections must name consecutive lane sections, "
                f"got indices {indices}"
            )
        if not (math.isfinite(self.s_start) and self.s_end >= self.s_start):
            raise ValueError(
                f"road {self.road_id}: LaneChain needs finite s_start <= s_end, got "
                f"s_start = {self.s_start!r} m, s_end = {self.s_end!r} m"
            )
        if self.reference and any(i for _, i in sections):
            raise ValueError(
                f"road {self.road_id}: a reference-line LaneChain has lane id 0 in every "
                f"section, got {sections}"
            )
        object.__setattr__(self, "sections", sections)

    @property
    def lane_ids(self) -> tuple[int, ...]:
        """The lane id in each section of the chain, in increasing ``s``."""
        return tuple(lane_id for _, lane_id in self.sections)

    @property
    def section_indices(self) -> tuple[int, ...]:
        """Indices of the chain's lane sections in ``Road.lane_sections``."""
        return tuple(j for j, _ in self.sections)

    @property
    def length(self) -> float:
        """``s_end - s_start`` [m] (stations of the reference line, not the lane's arc length)."""
        return self.s_end - self.s_start

    def lane_id_in(self, section_index: int) -> int:
        """The lane id in lane section ``section_index``; ValueError if not in the chain."""
        first = self.sections[0][0]
        k = operator.index(section_index) - first
        if not 0 <= k < len(self.sections):
            raise ValueError(
                f"road {self.road_id}: laneSection[{section_index}] is not in the lane chain "
                f"(laneSection[{first}] to laneSection[{self.sections[-1][0]}])"
            )
        return self.sections[k][1]

    def __str__(self) -> str:
        if self.reference:
            return (
                f"reference line of road {self.road_id} (s = {self.s_start:g} to {self.s_end:g} m)"
            )
        ids = " -> ".join(str(i) for i in self.lane_ids)
        first, last = self.sections[0][0], self.sections[-1][0]
        where = f"laneSection[{first}]" if first == last else f"laneSection[{first}..{last}]"
        return (
            f"lane {ids} of road {self.road_id} ({where}, s = {self.s_start:g} to {self.s_end:g} m)"
        )


@dataclass(frozen=True, eq=False)
class SampledLane:
    """A lane centre line sampled along its road (read-only arrays of equal length).

    Attributes
    ----------
    road_id : str
        Id of the road.
    lane_id : int
        Lane id at the first sample (0: the centre lane, or the reference line for a chain of
        :data:`REFERENCE_LINE`).
    s : numpy.ndarray
        Road stations [m], from the start to the end of the lane's chain inclusive
        (:class:`LaneChain`; 0 to the road length for a lane on the whole road).
    x, y : numpy.ndarray
        Position [m].
    heading : numpy.ndarray
        Heading of the centre line [rad].
    curvature : numpy.ndarray
        Signed curvature of the centre line [1/m].
    lane_ids : numpy.ndarray of int, optional
        The lane's id in the lane section of each sample (it changes where the lane is
        renumbered); ``lane_id`` everywhere if not given.
    """

    road_id: str
    lane_id: int
    s: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    curvature: FloatArray
    lane_ids: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        if self.lane_ids is None:
            object.__setattr__(self, "lane_ids", np.full(self.s.shape, self.lane_id, np.int64))
        for name in ("s", "x", "y", "heading", "curvature", "lane_ids"):
            getattr(self, name).setflags(write=False)

    @property
    def points(self) -> FloatArray:
        """Positions as an ``(n, 2)`` array [m]."""
        return np.column_stack([self.x, self.y])

    def __len__(self) -> int:
        return int(self.s.size)
