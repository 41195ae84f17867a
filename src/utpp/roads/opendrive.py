"""Safe reader of ASAM OpenDRIVE (.xodr) road networks and their lane centre lines.

The reader parses with :mod:`defusedxml` (no DTD, no entity expansion, no external or network
access) and keeps the records a path tracker needs: the planView of each road (ASAM OpenDRIVE
1.8 section "Reference line", geometry records of :mod:`utpp.roads.segments`), its road links
("Road linkage"), its laneOffset records ("Lane offset") and its lane sections with the lane
widths ("Lane sections", "Lane width") and lane links ("Lane linkage"). Everything else
(elevation, objects, signals, junction definitions, road marks, user data) is ignored.

Any problem with a file (not well-formed XML, a DTD or entity, a missing or malformed required
record or attribute) raises :class:`OpenDriveError` with a one-line message naming the file, the
road, the record and the attribute, e.g.
``curves.xodr: road 1: planView geometry[2] <arc>: attribute 'curvature' missing``.
Record indices in messages count from 0 in file order.

Coordinates: x, y [m] in the file's inertial frame; the road frame has the station ``s`` [m]
along the reference line and the lateral coordinate ``t`` [m], positive to the left.

Lanes by link
-------------
A lane keeps its id only within one lane section: across sections it is renumbered where lanes
appear or end, and the ``<link>`` of each ``<lane>`` names its ``<predecessor>`` and
``<successor>`` in the neighbouring sections of the same road. A :class:`LaneChain` is one lane
followed by these links, one lane id per lane section (:meth:`Road.lane_chain`, which names the
lane by its id in the section containing a given station). Between sections ``j`` and ``j + 1``:

* a lane's ``<successor id>`` or the next lane's ``<predecessor id>`` connects the two (either
  side suffices; of several candidates, the one whose centre line is nearest at the section
  start is followed, so a split or merge continues straight on);
* a lane without any link information at that section start (it names no successor, and no
  lane of the next section names it as predecessor) continues as the lane with the same id in
  the next section only if that lane has no link information either and both borders of the
  two lanes meet within :data:`JOIN_TOLERANCE`. This is how the CARLA towns are written: their
  lanes of type ``none`` carry no ``<link>`` (220 such section starts in Town03: 198 join
  within 1 mm and continue, 22 jump by 0.1-2.9 m and end), while esmini treats an absent link
  as no connection (esmini's two_plus_one.xodr links every lane);
* otherwise the lane ends at the section start (or begins there, seen backwards), and so does
  its chain: a chain covers the road stations ``[s_start, s_end]`` of its sections only.

Lane ids given as a plain ``int`` to the evaluation methods (:meth:`Road.lane_center`,
:meth:`Road.lane_frame`, ...) mean the lane numbered so in the lane section of each station,
without following links; pass a :class:`LaneChain` to evaluate a lane that is renumbered.

Lane 0 is the centre lane, as in ASAM OpenDRIVE: the reference line shifted by the lane offset
(``t = laneOffset(s)``), with no width. It has no ``<link>`` either, so its chain continues
into the next lane section only where the lane offset does not jump there by more than
:data:`JOIN_TOLERANCE` (CARLA shifts it at some section starts, see "Discontinuities"). The
reference line itself (``t = 0``) is :data:`REFERENCE_LINE` (``"reference"``), accepted
wherever a lane id is (:meth:`Road.lane_chain`, the evaluation methods).

Validation
----------
Besides the record syntax, reading checks two things that would make the lanes wrong:

* lane widths: each ``<width>`` polynomial must stay ``>= -``:data:`JOIN_TOLERANCE` over the
  stations it covers (its minimum found analytically, at the ends of the interval or where
  the derivative of the cubic vanishes); a negative width puts the lane's outer border on the
  other side of its inner one, and :class:`OpenDriveError` names the road, lane section,
  lane, record, the station and the width there;
* the road length: the ``length`` attribute must equal the end of the planView (the sum of
  its record lengths) within :func:`length_tolerance` = max(:data:`JOIN_TOLERANCE`, 1e-6 of
  the length), else :class:`OpenDriveError` (before, a longer planView was silently cut at
  ``length``). A mismatch within the tolerance but over :data:`LENGTH_ROUNDING` = 1 um is
  reported once as a ``length mismatch`` (below) and the planView's end is used as the
  road's length, as esmini does.

Discontinuities
---------------
Reading checks the joints that make a centre line jump and reports each finding once, as an
:class:`OpenDriveWarning` (``read_opendrive(..., strict=True)`` refuses the file instead):

* planView: the end of each geometry record (at the start station of the next one) must meet
  the start of the next record within :data:`JOIN_TOLERANCE` = 1 mm in position and
  :data:`KINK_TOLERANCE_DEG` = 0.5 deg in heading;
* laneOffset: the offset at a record start must equal the preceding record's value there (0
  before the first record) within 1 mm. A jump at the start of a lane section is not reported
  by itself: CARLA shifts the lane offset there by the width of a lane it inserts next to the
  centre lane (61 times in Town03), and the lanes that continue are checked by the next rule;
* lane links: both borders of a lane and of the lane it continues as in the next lane section
  (as followed by :meth:`Road.lane_chain`) must meet within 1 mm at the section start;
* road length: a ``length`` attribute that differs from the end of the planView by more than
  :data:`LENGTH_ROUNDING` (and at most the tolerance of "Validation" above); the planView's
  end is used. Not a jump of the geometry, but strict mode refuses it too: the file's own
  length is replaced.

Gaps in the station ``s`` between planView records (more than
:data:`utpp.roads.segments.S_TOLERANCE`) remain errors (:class:`OpenDriveError`): stations in
such a gap would belong to no record.

Big maps
--------
:func:`read_opendrive` parses the whole file and builds every road. For big maps,
:func:`stream_roads` yields the roads one at a time (the XML of each ``<road>`` dropped once
it is built) and :func:`scan_opendrive` reads only the road ids in one streaming pass and
builds the roads asked for (:class:`LazyOpenDriveNetwork`); both use the same safe parser
(``defusedxml.ElementTree.iterparse``) and run the validation and the discontinuity checks
above on each road they build, and only on those.
"""

from __future__ import annotations

import heapq
import math
import operator
import os
import re
import sys
import warnings
from collections import Counter
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Final, TextIO

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException, DTDForbidden, EntitiesForbidden
from numpy.typing import ArrayLike, NDArray

from utpp.errors import MapError, UtppWarning
from utpp.roads.routes import RouteError
from utpp.roads.segments import (
    S_TOLERANCE,
    ArcSegment,
    LineSegment,
    ParamPoly3Segment,
    Poly3Segment,
    Segment,
    SpiralSegment,
    as_stations,
)

if TYPE_CHECKING:
    from xml.etree.ElementTree import Element

__all__ = [
    "JOIN_TOLERANCE",
    "KINK_TOLERANCE_DEG",
    "LENGTH_ROUNDING",
    "REFERENCE_LINE",
    "Discontinuity",
    "GeometryRecord",
    "Lane",
    "LaneChain",
    "LaneOffset",
    "LaneSection",
    "LaneWidth",
    "LazyOpenDriveNetwork",
    "OpenDriveError",
    "OpenDriveNetwork",
    "OpenDriveWarning",
    "Road",
    "RoadLink",
    "RoadSummary",
    "RouteLeg",
    "RouteNetwork",
    "SampledLane",
    "follow_successors",
    "length_tolerance",
    "read_opendrive",
    "report_discontinuities",
    "scan_opendrive",
    "stream_roads",
]

FloatArray = NDArray[np.float64]
Terms = tuple[FloatArray, FloatArray, FloatArray]

_MAX_SAMPLES: Final[int] = 10_000_000
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_SAME_STATION: Final[float] = 1e-6  # [m] a laneOffset record this close starts with a section
_GEOMETRY_KINDS: Final[tuple[str, ...]] = ("line", "arc", "spiral", "poly3", "paramPoly3")
_NON_SHAPE_CHILDREN: Final[frozenset[str]] = frozenset({"userData", "include", "dataQuality"})


JOIN_TOLERANCE: Final[float] = 1e-3
"""Largest jump [m] of a planView joint, the lane offset or a lane border that is not reported."""

KINK_TOLERANCE_DEG: Final[float] = 0.5
"""Largest heading change [deg] at a planView joint that is not reported."""

LENGTH_ROUNDING: Final[float] = 1e-6
"""Largest difference [m] between a road's ``length`` attribute and the end of its planView
that is taken for rounding: silent, and the attribute is kept."""

REFERENCE_LINE: Final[str] = "reference"
"""The lane id of the reference line itself (``t = 0``); lane 0 is the centre lane, which
the lane offset shifts (module docstring, "Lanes by link")."""


def length_tolerance(length: float) -> float:
    """Largest difference [m] between a road's ``length`` attribute and the end of its
    planView that is accepted: max(:data:`JOIN_TOLERANCE` = 1 mm, 1e-6 ``length``)."""
    return max(JOIN_TOLERANCE, 1e-6 * abs(length))


class OpenDriveError(MapError):
    """A file is not a readable ASAM OpenDRIVE road network; the message names where."""


class OpenDriveWarning(UtppWarning):
    """A readable file whose geometry jumps somewhere (a :class:`Discontinuity`)."""


# -- data model -----------------------------------------------------------------------------


def _cubic_terms(coef: NDArray[np.float64], ds: FloatArray) -> Terms:
    """Value, first and second derivative of ``a + b ds + c ds^2 + d ds^3``, row-wise coef."""
    a, b, c, d = coef[..., 0], coef[..., 1], coef[..., 2], coef[..., 3]
    value = a + ds * (b + ds * (c + ds * d))
    slope = b + ds * (2.0 * c + 3.0 * d * ds)
    bend = 2.0 * c + 6.0 * d * ds
    return value, slope, bend


def _cubic_minimum(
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
    k = int(np.argmin(values))
    return inside[k], values[k]


def _last_at_or_before(starts: FloatArray, s: FloatArray) -> NDArray[np.intp]:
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
        if np.any(np.diff(offsets) < 0.0):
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
        k = np.maximum(_last_at_or_before(self._offsets, ds), 0)
        return _cubic_terms(self._coefs[k], ds - self._offsets[k])

    def _width_limit(self, ds: float, *, before: bool) -> float | None:
        """Width [m] at ``ds``: of the record ending there if ``before``, else of the record
        starting there (as :meth:`width`); ``None`` without width records."""
        if not self.widths:
            return None
        side = "left" if before else "right"
        k = max(int(np.searchsorted(self._offsets, ds, side=side)) - 1, 0)
        return float(_cubic_terms(self._coefs[k], np.asarray(ds - self._offsets[k]))[0])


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

    Built by :meth:`Road.lane_chain` (see the module docstring for the rules); the evaluation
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


@dataclass(frozen=True)
class Discontinuity:
    """A jump of a road's geometry found on reading (module docstring, "Discontinuities").

    ``str()`` gives one line, e.g.
    ``road 7, s = 12.300 m: planView gap 1.000 m between records 2 and 3``.

    Parameters
    ----------
    road_id : str
        Id of the road.
    s : float
        Road station of the jump [m].
    kind : str
        ``planView gap``, ``planView kink``, ``laneOffset jump``, ``lane border jump`` or
        ``length mismatch`` (the road's ``length`` attribute against the end of its planView,
        at ``s``; the planView's end is used).
    size : float
        Size of the jump: [m], or [deg] for a kink.
    where : str
        The records involved, e.g. ``between records 2 and 3``.
    """

    road_id: str
    s: float
    kind: str
    size: float
    where: str

    def __str__(self) -> str:
        size = f"{self.size:.3f} deg" if self.kind == "planView kink" else _metres(self.size)
        return f"road {self.road_id}, s = {self.s:.3f} m: {self.kind} {size} {self.where}"


def _border_jump(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float:
    """Largest difference [m] of the inner and outer borders ``a``, ``b`` (inf if unknown)."""
    if a is None or b is None:
        return math.inf
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def _centre_gap(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float:
    """Distance [m] between the centres of the borders ``a``, ``b`` (inf if unknown)."""
    return math.inf if a is None or b is None else 0.5 * abs(sum(a) - sum(b))


def _metres(value: float) -> str:
    """A length with 3 decimals, in mm below 1 cm."""
    return f"{value:.3f} m" if abs(value) >= 0.01 else f"{value * 1e3:.3f} mm"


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


@dataclass(frozen=True)
class Road:
    """A ``<road>``: reference line, lane offset and lane sections, evaluated at stations.

    Parameters
    ----------
    id, name : str
        Road id and name.
    length : float
        Road length [m].
    junction : str
        Id of the junction the road belongs to, ``"-1"`` for none.
    geometries : tuple of GeometryRecord
        The planView records in increasing ``s``; the record containing a station is the
        last one starting at or before it, and the last record covers up to ``length``.
    lane_offsets : tuple of LaneOffset
        laneOffset records in increasing ``s`` (the offset is 0 before the first one).
    lane_sections : tuple of LaneSection
        Lane sections in increasing ``s`` (the first one also covers stations before it).
    predecessor, successor : RoadLink or None
        Road links.
    declared_length : float or None
        The file's ``length`` attribute [m] where it differs from ``length`` (the end of the
        planView, used instead; reported as a ``length mismatch``); None otherwise.

    Raises
    ------
    ValueError
        Besides malformed records, for a lane width below ``-JOIN_TOLERANCE`` anywhere on the
        stations its ``<width>`` record covers (module docstring, "Validation").

    Notes
    -----
    All evaluation methods take road stations ``s`` [m] of any shape within
    ``[0, length]`` (up to :data:`utpp.roads.segments.S_TOLERANCE` outside) and raise
    :class:`ValueError` otherwise.
    """

    id: str
    name: str
    length: float
    junction: str
    geometries: tuple[GeometryRecord, ...]
    lane_offsets: tuple[LaneOffset, ...]
    lane_sections: tuple[LaneSection, ...]
    predecessor: RoadLink | None
    successor: RoadLink | None
    declared_length: float | None = None

    _geometry_starts: FloatArray = field(init=False, repr=False, compare=False)
    _section_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_coefs: FloatArray = field(init=False, repr=False, compare=False)
    _forward: tuple[dict[int, int], ...] = field(init=False, repr=False, compare=False)
    _backward: tuple[dict[int, int], ...] = field(init=False, repr=False, compare=False)
    _discontinuities: tuple[Discontinuity, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and self.length > 0.0):
            raise ValueError(f"Road.length must be > 0 m, got {self.length!r}")
        if not self.geometries:
            raise ValueError("Road.geometries must hold at least one record")
        if not self.lane_sections:
            raise ValueError("Road.lane_sections must hold at least one lane section")
        starts = {
            "geometries": ("_geometry_starts", [g.s for g in self.geometries]),
            "lane_sections": ("_section_starts", [sec.s for sec in self.lane_sections]),
            "lane_offsets": ("_offset_starts", [o.s for o in self.lane_offsets]),
        }
        for name, (attribute, values) in starts.items():
            array = np.array(values, dtype=np.float64)
            if np.any(np.diff(array) < 0.0):
                raise ValueError(f"Road.{name} must be in increasing s, got s = {values}")
            object.__setattr__(self, attribute, array)
        coefs = np.array([[o.a, o.b, o.c, o.d] for o in self.lane_offsets], dtype=np.float64)
        object.__setattr__(self, "_offset_coefs", coefs.reshape(-1, 4))
        self._check_widths()
        forward, backward, border_jumps = self._link_sections()
        object.__setattr__(self, "_forward", forward)
        object.__setattr__(self, "_backward", backward)
        found = [*self._plan_view_jumps(), *self._lane_offset_jumps(), *border_jumps]
        declared = self.declared_length
        if declared is not None and declared != self.length:
            where = (
                f"between attribute 'length' = {declared!r} m and the end of the planView "
                "(used as the length)"
            )
            size = abs(declared - self.length)
            found.append(Discontinuity(self.id, self.length, "length mismatch", size, where))
        object.__setattr__(self, "_discontinuities", tuple(sorted(found, key=lambda d: d.s)))

    def _check_widths(self) -> None:
        """Every width record ``>= -JOIN_TOLERANCE`` where it is used (class docstring)."""
        for j, section in enumerate(self.lane_sections):
            end = self.length if j + 1 == len(self.lane_sections) else self.lane_sections[j + 1].s
            span = max(end - section.s, 0.0)
            for lane in section.lanes:
                offsets = [w.s_offset for w in lane.widths]
                for k, w in enumerate(lane.widths):
                    # the first record also covers the stations before its sOffset
                    low = -w.s_offset if k == 0 else 0.0
                    high = min(offsets[k + 1] if k + 1 < len(offsets) else span, span) - w.s_offset
                    if high <= low:
                        continue  # a record the section never reaches (or only at a point)
                    ds, width = _cubic_minimum(w.a, w.b, w.c, w.d, low, high)
                    if width < -JOIN_TOLERANCE:
                        at = section.s + w.s_offset + ds
                        raise ValueError(
                            f"laneSection[{j}] lane {lane.id}: width[{k}] (sOffset = "
                            f"{w.s_offset!r}, a = {w.a!r}, b = {w.b!r}, c = {w.c!r}, d = "
                            f"{w.d!r}) is {width:.6g} m at s = {at:.6g} m (ds = {ds:.6g} m): "
                            f"a lane width must be >= 0 on the stations its record covers, "
                            f"s = {section.s + w.s_offset + low:.6g} to "
                            f"{section.s + w.s_offset + high:.6g} m (a negative width puts "
                            "the lane's outer border on the other side of its inner one)"
                        )

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """The jumps of this road's geometry beyond the tolerances, in increasing ``s``.

        See the module docstring ("Discontinuities"): planView gaps over
        :data:`JOIN_TOLERANCE` and kinks over :data:`KINK_TOLERANCE_DEG`, laneOffset jumps
        over :data:`JOIN_TOLERANCE` (except at lane-section starts) and lane-border jumps over
        :data:`JOIN_TOLERANCE` between lanes linked across lane sections.
        """
        return self._discontinuities

    # -- checks and lane links --------------------------------------------------------------
    def _plan_view_jumps(self) -> list[Discontinuity]:
        """Position gaps and heading kinks where a planView record meets the next one."""
        found = []
        for i in range(len(self.geometries) - 1):
            record, following = self.geometries[i], self.geometries[i + 1]
            ds = np.asarray(following.s - record.s)  # the joint as stations see it
            end = record.segment._point(ds)
            start = following.segment._point(np.asarray(0.0))
            gap = float(np.hypot(*(end - start)))
            turn = float(following.segment._heading(np.asarray(0.0)) - record.segment._heading(ds))
            kink = math.degrees(abs((turn + math.pi) % (2.0 * math.pi) - math.pi))
            where = f"between records {i} and {i + 1}"
            if gap > JOIN_TOLERANCE:
                found.append(Discontinuity(self.id, following.s, "planView gap", gap, where))
            if kink > KINK_TOLERANCE_DEG:
                found.append(Discontinuity(self.id, following.s, "planView kink", kink, where))
        return found

    def _lane_offset_jumps(self) -> list[Discontinuity]:
        """laneOffset records that do not start at the value the previous one reaches."""
        found = []
        for k, record in enumerate(self.lane_offsets):
            if k == 0:
                if record.s <= 0.0:
                    continue
                before, where = 0.0, "at laneOffset[0] (the offset is 0 before it)"
            else:
                previous = self.lane_offsets[k - 1]
                coef = self._offset_coefs[k - 1]
                before = float(_cubic_terms(coef, np.asarray(record.s - previous.s))[0])
                where = f"between laneOffset records {k - 1} and {k}"
            jump = abs(record.a - before)
            at_section = np.any(np.abs(self._section_starts - record.s) <= _SAME_STATION)
            if jump > JOIN_TOLERANCE and not at_section:
                found.append(Discontinuity(self.id, record.s, "laneOffset jump", jump, where))
        return found

    def _offset_limit(self, s: float, *, before: bool) -> float:
        """Lane offset [m] at ``s``: of the record ending there if ``before``."""
        side = "left" if before else "right"
        k = int(np.searchsorted(self._offset_starts, s, side=side)) - 1
        if k < 0:
            return 0.0
        return float(_cubic_terms(self._offset_coefs[k], np.asarray(s - self._offset_starts[k]))[0])

    def _borders(self, j: int, s: float, *, before: bool) -> dict[int, tuple[float, float]]:
        """Inner and outer border ``t`` [m] of the lanes of section ``j`` at station ``s``
        (of the records ending at ``s`` if ``before``); lanes from one without width records
        outwards are left out."""
        section = self.lane_sections[j]
        offset = self._offset_limit(s, before=before)
        borders: dict[int, tuple[float, float]] = {}
        for lanes, sign in ((section.left, 1.0), (section.right, -1.0)):
            t = offset
            for lane in lanes:
                width = lane._width_limit(s - section.s, before=before)
                if width is None:
                    break
                borders[lane.id] = (t, t + sign * width)
                t += sign * width
        return borders

    def _link_sections(
        self,
    ) -> tuple[tuple[dict[int, int], ...], tuple[dict[int, int], ...], list[Discontinuity]]:
        """Per section start: the lane each lane continues as (forward) and came from
        (backward), by the rules of the module docstring, and the lane-border jumps."""
        forward: list[dict[int, int]] = []
        backward: list[dict[int, int]] = []
        found: list[Discontinuity] = []
        for j in range(len(self.lane_sections) - 1):
            here, there = self.lane_sections[j], self.lane_sections[j + 1]
            s = float(there.s)
            end = self._borders(j, s, before=True)
            start = self._borders(j + 1, s, before=False)

            pairs = {
                (lane.id, k)
                for lane in here.lanes
                for k in lane.successors
                if lane.id and k and there.lane(k) is not None
            }
            pairs |= {
                (i, lane.id)
                for lane in there.lanes
                for i in lane.predecessors
                if lane.id and i and here.lane(i) is not None
            }
            ahead: dict[int, int] = {}
            behind: dict[int, int] = {}
            for i in sorted({i for i, _ in pairs}):
                candidates = sorted(k for i2, k in pairs if i2 == i)
                ahead[i] = min(candidates, key=lambda k: _centre_gap(end.get(i), start.get(k)))
            for k in sorted({k for _, k in pairs}):
                candidates = sorted(i for i, k2 in pairs if k2 == k)
                behind[k] = min(candidates, key=lambda i: _centre_gap(end.get(i), start.get(k)))
            linked = {i for i, _ in pairs}, {k for _, k in pairs}
            for lane in here.lanes:
                i = lane.id
                if i == 0 or i in linked[0] or i in linked[1] or there.lane(i) is None:
                    continue
                # no links either way: the same id continues if both borders join
                if _border_jump(end.get(i), start.get(i)) <= JOIN_TOLERANCE:
                    ahead[i] = behind[i] = i
            # the centre lane has no link either: it continues where the lane offset joins
            offset_jump = self._offset_limit(s, before=True) - self._offset_limit(s, before=False)
            if abs(offset_jump) <= JOIN_TOLERANCE:
                ahead[0] = behind[0] = 0
            followed = set(ahead.items()) | {(i, k) for k, i in behind.items()}
            for i, k in sorted(followed, key=lambda pair: (-pair[0], -pair[1])):
                size = _border_jump(end.get(i), start.get(k))
                if JOIN_TOLERANCE < size < math.inf:
                    where = f"from laneSection[{j}] lane {i} to laneSection[{j + 1}] lane {k}"
                    found.append(Discontinuity(self.id, s, "lane border jump", size, where))
            forward.append(ahead)
            backward.append(behind)
        return tuple(forward), tuple(backward), found

    def lane_chain(self, lane_id: int | str, s: float = 0.0) -> LaneChain:
        """Lane ``lane_id`` of the lane section containing station ``s``, followed by links.

        The chain extends backwards through predecessors and forwards through successors
        across the road's lane sections (module docstring, "Lanes by link") and ends where
        the lane begins or ends. Lane 0 is the centre lane (the reference line shifted by the
        lane offset), which ends where the lane offset jumps by more than
        :data:`JOIN_TOLERANCE` at a lane-section start; :data:`REFERENCE_LINE` is the
        reference line itself, on the whole road.

        Parameters
        ----------
        lane_id : int or str
            Id of the lane in the lane section containing ``s``, or :data:`REFERENCE_LINE`.
        s : float
            Road station [m] where the lane is named, in ``[0, length]``.

        Returns
        -------
        LaneChain

        Raises
        ------
        ValueError
            If ``s`` is out of range or that lane section has no lane ``lane_id``.
        """
        station = float(self._stations(s))
        n = len(self.lane_sections)
        if isinstance(lane_id, str):
            return self._reference_chain(lane_id)
        lane_id = operator.index(lane_id)
        named = max(int(np.searchsorted(self._section_starts, station, side="right")) - 1, 0)
        section = self.lane_sections[named]
        if lane_id != 0 and section.lane(lane_id) is None:
            raise ValueError(
                f"road {self.id}: lane_id {lane_id} is not in laneSection[{named}] "
                f"(s = {section.s:g} m), whose lanes are {list(section.lane_ids)}"
            )
        sections = [(named, lane_id)]
        j, i = named, lane_id
        while j > 0 and (k := self._backward[j - 1].get(i)) is not None:
            j, i = j - 1, k
            sections.insert(0, (j, i))
        j, i = named, lane_id
        while j < n - 1 and (k := self._forward[j].get(i)) is not None:
            j, i = j + 1, k
            sections.append((j, i))
        first, last = sections[0][0], sections[-1][0]
        s_start = 0.0 if first == 0 else float(self._section_starts[first])
        s_end = self.length if last == n - 1 else float(self._section_starts[last + 1])
        return LaneChain(self.id, tuple(sections), s_start, s_end)

    def _reference_chain(self, name: str) -> LaneChain:
        """The chain of :data:`REFERENCE_LINE` (``name`` must be it)."""
        if name != REFERENCE_LINE:
            raise ValueError(
                f"road {self.id}: lane_id {name!r} must be an integer lane id or "
                f"{REFERENCE_LINE!r} (the reference line)"
            )
        sections = tuple((j, 0) for j in range(len(self.lane_sections)))
        return LaneChain(self.id, sections, 0.0, self.length, reference=True)

    def _as_chain(self, lane: int | str | LaneChain) -> LaneChain:
        """A chain as given (checked against this road), for :data:`REFERENCE_LINE` the
        reference line, or for an ``int`` the lane of that id in every lane section (no
        link following)."""
        if isinstance(lane, str):
            return self._reference_chain(lane)
        if isinstance(lane, LaneChain):
            last = lane.sections[-1][0]
            if lane.road_id != self.id or last >= len(self.lane_sections):
                raise ValueError(
                    f"road {self.id}: the lane chain {lane} does not belong to this road "
                    f"({len(self.lane_sections)} lane sections)"
                )
            return lane
        lane_id = operator.index(lane)
        sections = tuple((j, lane_id) for j in range(len(self.lane_sections)))
        return LaneChain(self.id, sections, 0.0, self.length)

    def _chain_sections(self, s: FloatArray, chain: LaneChain) -> NDArray[np.intp]:
        """Index of the lane section of each flat station, within the chain's sections."""
        first, last = chain.sections[0][0], chain.sections[-1][0]
        return np.clip(_last_at_or_before(self._section_starts, s), first, last)

    def _chain_stations(self, s: ArrayLike, chain: LaneChain) -> FloatArray:
        """Checked road stations within the chain's range (up to S_TOLERANCE outside)."""
        s = self._stations(s)
        if chain.s_start > 0.0 or chain.s_end < self.length:
            outside = (s < chain.s_start - S_TOLERANCE) | (s > chain.s_end + S_TOLERANCE)
            if np.any(outside):
                bad = float(s.reshape(-1)[np.argmax(outside.reshape(-1))])
                raise ValueError(f"road {self.id}: s = {bad!r} m is outside {chain}")
        return s

    # -- reference line ---------------------------------------------------------------------
    def _stations(self, s: ArrayLike) -> FloatArray:
        return as_stations(s, self.length, "s")

    def _by_record(
        self, s: FloatArray, evaluate: Callable[[Segment, FloatArray], FloatArray], width: int = 0
    ) -> FloatArray:
        """Evaluate each station on the geometry record containing it."""
        flat = s.reshape(-1)
        index = np.clip(_last_at_or_before(self._geometry_starts, flat), 0, None)
        out = np.empty((flat.size, width) if width else flat.size)
        for i in np.unique(index):
            mask = index == i
            record = self.geometries[i]
            out[mask] = evaluate(record.segment, flat[mask] - record.s)
        return out.reshape(s.shape + ((width,) if width else ()))

    def reference_point(self, s: ArrayLike) -> FloatArray:
        """Point of the reference line (t = 0) at road station ``s``, shape ``(..., 2)`` [m]."""
        return self._by_record(self._stations(s), lambda seg, ds: seg._point(ds), width=2)

    def reference_heading(self, s: ArrayLike) -> FloatArray:
        """Heading of the reference line at road station ``s`` [rad]."""
        return self._by_record(self._stations(s), lambda seg, ds: seg._heading(ds))

    def reference_curvature(self, s: ArrayLike) -> FloatArray:
        """Signed curvature of the reference line at road station ``s`` [1/m]."""
        return self._by_record(self._stations(s), lambda seg, ds: seg._curvature(ds))

    def reference_curvature_rate(self, s: ArrayLike) -> FloatArray:
        """Derivative of the reference-line curvature along ``s`` [1/m^2] (analytic)."""
        return self._by_record(self._stations(s), lambda seg, ds: seg._curvature_rate(ds))

    def reference_speed(self, s: ArrayLike) -> FloatArray:
        """Arc length of the reference line per metre of station, ``|dp_ref/ds|`` [1].

        1 except on paramPoly3 records whose length attribute differs from the curve's arc
        length (see :class:`utpp.roads.segments.ParamPoly3Segment`).
        """
        return self._by_record(
            self._stations(s), lambda seg, ds: np.full_like(ds, seg.arc_length_scale)
        )

    # -- lateral offsets --------------------------------------------------------------------
    def _lane_offset_terms(self, s: FloatArray) -> Terms:
        zeros = np.zeros_like(s)
        if not self.lane_offsets:
            return zeros, zeros.copy(), zeros.copy()
        k = _last_at_or_before(self._offset_starts, s)
        before = k < 0
        k = np.maximum(k, 0)
        terms = _cubic_terms(self._offset_coefs[k], s - self._offset_starts[k])
        return tuple(np.where(before, 0.0, term) for term in terms)  # type: ignore[return-value]

    def lane_offset(self, s: ArrayLike) -> FloatArray:
        """Lateral offset of the centre lane from the reference line [m] ("Lane offset").

        0 without laneOffset records and before the first one.
        """
        s = self._stations(s)
        return self._lane_offset_terms(s.reshape(-1))[0].reshape(s.shape)

    def _lateral_terms(self, s: FloatArray, chain: LaneChain) -> Terms:
        """``t``, ``dt/ds``, ``d2t/ds2`` of the centre line of the chain's lane at flat ``s``:
        in each lane section, of the lane id the chain has there (the lane offset for the
        centre lane 0, zero for the reference line)."""
        if chain.reference:
            return np.zeros_like(s), np.zeros_like(s), np.zeros_like(s)
        t, dt, ddt = (np.array(term, dtype=np.float64) for term in self._lane_offset_terms(s))
        if not any(chain.lane_ids):
            return t, dt, ddt
        offset = (t.copy(), dt.copy(), ddt.copy())
        index = self._chain_sections(s, chain)
        for j in np.unique(index):
            lane_id = chain.lane_id_in(int(j))
            if lane_id == 0:
                continue  # the centre lane: the lane offset
            step = 1 if lane_id > 0 else -1
            mask = index == j
            section = self.lane_sections[j]
            ds = s[mask] - section.s
            total = [term[mask] for term in offset]
            for k in range(step, lane_id + step, step):
                lane = section.lane(k)
                if lane is None:
                    raise ValueError(
                        f"road {self.id}: lane_id {lane_id} is not in laneSection[{j}] "
                        f"(s = {section.s} m), whose lanes are {list(section.lane_ids)}"
                    )
                try:
                    width = lane._width_terms(ds)
                except ValueError as exc:
                    raise ValueError(f"road {self.id}: laneSection[{j}]: {exc}") from None
                share = 0.5 if k == lane_id else 1.0
                for total_term, width_term in zip(total, width, strict=True):
                    total_term += step * share * width_term
            t[mask], dt[mask], ddt[mask] = total
        return t, dt, ddt

    def lane_lateral_offset(self, s: ArrayLike, lane: int | str | LaneChain) -> FloatArray:
        """Lateral coordinate ``t`` [m] of the centre line of a lane at station ``s``.

        For ``k > 0``: ``t = offset + w_1 + ... + w_(k-1) + w_k / 2``; for ``k < 0``:
        ``t = offset - (w_-1 + ... + w_(k+1) + w_k / 2)``, with the lane offset of
        :meth:`lane_offset` and the widths ``w`` of the lane section containing ``s``, and
        ``k`` the lane id there: ``lane`` itself if an ``int``, the chain's id in that section
        for a :class:`LaneChain` (whose stations must lie within its ``[s_start, s_end]``).
        Lane 0 is the centre lane: ``t = offset``; :data:`REFERENCE_LINE` the reference line
        itself: ``t = 0``.
        """
        chain = self._as_chain(lane)
        s = self._chain_stations(s, chain)
        return self._lateral_terms(s.reshape(-1), chain)[0].reshape(s.shape)

    # -- lane centre lines ------------------------------------------------------------------
    def lane_center(
        self, s: ArrayLike, lane: int | str | LaneChain
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        r"""Centre line of a lane at road station ``s``.

        Parameters
        ----------
        s : array_like
            Road stations [m], any shape (within the chain's ``[s_start, s_end]`` for a
            :class:`LaneChain`).
        lane : int, str or LaneChain
            A lane followed by its links (:meth:`lane_chain`), or a lane id: the lane with
            that id in the lane section of each station; 0 is the centre lane (``t`` the lane
            offset) and :data:`REFERENCE_LINE` the reference line itself (``t = 0``, see
            :meth:`lane_lateral_offset`).

        Returns
        -------
        x, y : numpy.ndarray
            Position ``p_ref(s) + t(s) n(s)`` [m], ``n`` the left normal of the reference line.
        heading : numpy.ndarray
            Heading of the centre line, ``theta + atan2(t', 1 - t kappa)`` [rad].
        curvature : numpy.ndarray
            Signed curvature of the centre line [1/m].

        Raises
        ------
        ValueError
            If ``s`` is out of range, the lane is missing from a lane section, or the centre
            line passes the reference line's centre of curvature (``1 - t kappa <= 0``).

        Notes
        -----
        With the unit tangent :math:`T` and left normal :math:`n` of the reference line and its
        speed :math:`\sigma = |p'|` (1 except on inexact paramPoly3 records, constant per
        record, :meth:`reference_speed`), :math:`p' = \sigma T`, :math:`T' = \sigma\kappa n`,
        :math:`n' = -\sigma\kappa T` (primes: d/ds). The offset curve :math:`c = p + t n` has
        :math:`c' = A T + B n` with :math:`A = \sigma (1 - t\kappa)`, :math:`B = t'`, and
        :math:`c'' = (A' - \sigma\kappa B) T + (\sigma\kappa A + B') n` with
        :math:`A' = -\sigma (t'\kappa + t\kappa')` (:meth:`lane_derivatives`). Its curvature
        :math:`(c' \times c'') / |c'|^3` is

        .. math::

            \kappa_c = \frac{\sigma\kappa (A^2 + t'^2) + A t''
                              + \sigma t' (t'\kappa + t\kappa')}{(A^2 + t'^2)^{3/2}},

        which is :math:`\kappa / (1 - t\kappa)` for a constant offset, and its heading is
        :math:`\theta + \operatorname{atan2}(t', A)`. ``t'`` and ``t''`` come from the
        laneOffset and width polynomials; :math:`\kappa' = d\kappa/ds` is analytic for every
        geometry type (:meth:`reference_curvature_rate`). At the start of a width, laneOffset,
        lane-section or geometry record the one-sided values of the record starting there
        are used (at the end of a chain, those of its last lane section).
        """
        return self.lane_frame(s, lane)[:4]

    def _lane_terms(self, s: FloatArray, chain: LaneChain) -> tuple[FloatArray, ...]:
        """``point, theta, kappa, dkappa, sigma, t, dt, ddt, A`` at flat stations ``s``."""
        point = self.reference_point(s)
        theta = self.reference_heading(s)
        kappa = self.reference_curvature(s)
        dkappa = self.reference_curvature_rate(s)
        sigma = self.reference_speed(s)
        t, dt, ddt = self._lateral_terms(s, chain)
        shrink = 1.0 - t * kappa
        if np.any(shrink <= 0.0):
            bad = int(np.argmax(shrink <= 0.0))
            lane_id = chain.lane_id_in(int(self._chain_sections(s[bad : bad + 1], chain)[0]))
            raise ValueError(
                f"road {self.id}: lane_id {lane_id} passes the centre of curvature of the "
                f"reference line at s = {float(s[bad])!r} m (1 - t kappa <= 0)"
            )
        return point, theta, kappa, dkappa, sigma, t, dt, ddt, sigma * shrink

    def lane_frame(
        self, s: ArrayLike, lane: int | str | LaneChain
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`lane_center` and :meth:`lane_speed` in one evaluation:
        ``x, y, heading, curvature, speed``."""
        chain = self._as_chain(lane)
        s = self._chain_stations(s, chain)
        flat = s.reshape(-1)
        point, theta, kappa, dkappa, sigma, t, dt, ddt, a = self._lane_terms(flat, chain)
        x = point[:, 0] - t * np.sin(theta)
        y = point[:, 1] + t * np.cos(theta)
        heading = theta + np.arctan2(dt, a)
        speed2 = a * a + dt * dt
        numerator = sigma * (kappa * speed2 + dt * (dt * kappa + t * dkappa)) + a * ddt
        curvature = numerator / speed2**1.5
        shape = s.shape
        speed = np.sqrt(speed2)
        return tuple(v.reshape(shape) for v in (x, y, heading, curvature, speed))  # type: ignore[return-value]

    def lane_derivatives(
        self, s: ArrayLike, lane: int | str | LaneChain
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        r"""Centre line ``c(s)`` of a lane and its first two derivatives along ``s``, exact.

        Parameters
        ----------
        s : array_like
            Road stations [m], any shape (as :meth:`lane_center`).
        lane : int or LaneChain
            As :meth:`lane_center`.

        Returns
        -------
        point, d1, d2 : numpy.ndarray
            ``c`` [m], ``dc/ds`` [1] and ``d2c/ds2`` [1/m], each of shape ``s.shape + (2,)``:
            :math:`c' = A T + t' n` and
            :math:`c'' = (A' - \sigma\kappa t') T + (\sigma\kappa A + t'') n` in the notation of
            :meth:`lane_center`, from the analytic terms of the records (no finite
            differences). At a record start, the one-sided values of the record starting
            there.
        """
        chain = self._as_chain(lane)
        s = self._chain_stations(s, chain)
        flat = s.reshape(-1)
        point, theta, kappa, dkappa, sigma, t, dt, ddt, a = self._lane_terms(flat, chain)
        cos, sin = np.cos(theta), np.sin(theta)
        along = -sigma * (dt * kappa + t * dkappa) - sigma * kappa * dt
        across = sigma * kappa * a + ddt
        centre = np.column_stack([point[:, 0] - t * sin, point[:, 1] + t * cos])
        d1 = np.column_stack([a * cos - dt * sin, a * sin + dt * cos])
        d2 = np.column_stack([along * cos - across * sin, along * sin + across * cos])
        shape = (*s.shape, 2)
        return centre.reshape(shape), d1.reshape(shape), d2.reshape(shape)

    def lane_breakpoints(self, lane: int | str | LaneChain) -> FloatArray:
        """Road stations [m] where a record entering the lane's centre line starts.

        Sorted and unique, within the chain's ``[s_start, s_end]`` and including both: the
        planView geometry records; unless the lane is the reference line
        (:data:`REFERENCE_LINE`), the laneOffset records; and for lanes other than the centre
        lane 0, the lane sections and the width records of every lane from the centre lane to
        the lane (in each lane section, with its id there). Between two consecutive
        breakpoints the centre line is analytic.
        """
        chain = self._as_chain(lane)
        points = [chain.s_start, chain.s_end, *self._geometry_starts.tolist()]
        if not chain.reference:
            points += self._offset_starts.tolist()
        if any(chain.lane_ids):
            n = len(self.lane_sections)
            for j, lane_id in chain.sections:
                section = self.lane_sections[j]
                end = math.inf if j == n - 1 else float(self._section_starts[j + 1])
                points.append(section.s)
                step = 1 if lane_id > 0 else -1
                for k in range(step, lane_id + step, step) if lane_id else ():
                    inner = section.lane(k)
                    starts = [] if inner is None else [section.s + w.s_offset for w in inner.widths]
                    points += [p for p in starts if p < end]
        stations = np.unique(np.asarray(points, dtype=np.float64))
        inside = (stations >= chain.s_start) & (stations <= chain.s_end)
        return stations[inside]

    def lane_speed(self, s: ArrayLike, lane: int | str | LaneChain) -> FloatArray:
        """``|dc/ds|`` [1]: arc length of the centre line of a lane per metre of station.

        ``sqrt(A^2 + t'^2)`` with ``A = sigma (1 - t kappa)`` in the notation of
        :meth:`lane_center`; 1 on the reference line of exact records.
        """
        return self.lane_frame(s, lane)[4]

    def sample_lane(self, lane: int | str | LaneChain, step: float) -> SampledLane:
        """Sample the centre line of a lane every ``step`` metres, along its links.

        An ``int`` lane id names the lane at ``s = 0`` and follows it by its links
        (:meth:`lane_chain`); the samples cover the chain's stations: ``s_start``,
        ``s_start + step``, ... below ``s_end``, and ``s_end`` itself (a grid station within
        ``1e-6 * step`` of it is replaced by it). ``s_start = 0`` and ``s_end`` the road
        length for a lane on the whole road.

        Parameters
        ----------
        lane : int, str or LaneChain
            Lane id at ``s = 0`` (0: the centre lane; :data:`REFERENCE_LINE`: the reference
            line), or a chain.
        step : float
            Station spacing [m], > 0.

        Returns
        -------
        SampledLane
            With the lane's id in the section of each sample in ``lane_ids``.
        """
        if not (math.isfinite(step) and step > 0.0):
            raise ValueError(f"step must be a finite number > 0 m, got {step!r}")
        chain = self._as_chain(lane) if isinstance(lane, LaneChain) else self.lane_chain(lane)
        count = math.floor(chain.length / step) + 1
        if count > _MAX_SAMPLES:
            raise ValueError(f"step = {step!r} m gives {count} samples, more than {_MAX_SAMPLES}")
        grid = step * np.arange(count, dtype=np.float64)
        if chain.s_start != 0.0:
            grid = chain.s_start + grid
        grid = grid[grid < chain.s_end - 1e-6 * step]
        s = np.append(grid, chain.s_end)
        x, y, heading, curvature = self.lane_center(s, chain)
        ids = np.asarray(chain.lane_ids, dtype=np.int64)
        lane_ids = ids[self._chain_sections(s, chain) - chain.sections[0][0]]
        return SampledLane(self.id, chain.lane_ids[0], s, x, y, heading, curvature, lane_ids)

    # -- listing ----------------------------------------------------------------------------
    def summary(self) -> RoadSummary:
        """Id, name, length, geometry record counts by type and lane ids with their types."""
        counts = Counter(record.kind for record in self.geometries)
        types: dict[int, list[str]] = {}
        for section in self.lane_sections:
            for lane in section.lanes:
                seen = types.setdefault(lane.id, [])
                if lane.type not in seen:
                    seen.append(lane.type)
        lanes = tuple(
            (lane_id, "/".join(types[lane_id])) for lane_id in sorted(types, key=lambda i: -i)
        )
        return RoadSummary(
            id=self.id,
            name=self.name,
            length=self.length,
            geometry_counts=tuple(counts.items()),
            lanes=lanes,
            lane_section_count=len(self.lane_sections),
        )


@dataclass(frozen=True)
class OpenDriveNetwork:
    """The roads read from one OpenDRIVE file.

    Parameters
    ----------
    path : pathlib.Path
        The file read.
    roads : tuple of Road
        Roads in file order, with unique ids.
    """

    path: Path
    roads: tuple[Road, ...]

    _index: dict[str, Road] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index: dict[str, Road] = {}
        for road in self.roads:
            if road.id in index:
                raise ValueError(f"duplicate road id {road.id!r}")
            index[road.id] = road
        object.__setattr__(self, "_index", index)

    @property
    def road_ids(self) -> tuple[str, ...]:
        """Road ids in file order."""
        return tuple(self._index)

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """:attr:`Road.discontinuities` of every road, in file order."""
        return tuple(d for road in self.roads for d in road.discontinuities)

    def warning_lines(self) -> list[str]:
        """One line per discontinuity: ``FILE: road ID, s = S m: KIND SIZE WHERE``."""
        return [f"{self.path.name}: {d}" for d in self.discontinuities]

    def __contains__(self, road_id: object) -> bool:
        return road_id in self._index

    def road(self, road_id: str) -> Road:
        """The road with id ``road_id``.

        Raises
        ------
        KeyError
            If there is no such road; the message lists the available ids.
        """
        try:
            return self._index[road_id]
        except KeyError:
            available = ", ".join(self._index)
            raise KeyError(
                f"road_id {road_id!r} not in {self.path.name}; available road ids: {available}"
            ) from None


def follow_successors(network: OpenDriveNetwork, road_id: str) -> list[str]:
    """Optional route helper: road ids reached by following road-to-road links.

    Starts at ``road_id`` and follows ``successor`` links of element type ``road``. A link
    entering the next road at its ``end`` contact point means that road is driven against
    its s direction, so the walk continues with that road's ``predecessor`` link. The walk
    stops at a link to a junction, a missing link, a link to a road not in the network, or a
    road already on the route (loops).

    Parameters
    ----------
    network : OpenDriveNetwork
        The network.
    road_id : str
        Id of the first road.

    Returns
    -------
    list of str
        Road ids in driving order, starting with ``road_id``.
    """
    road = network.road(road_id)
    route = [road.id]
    forward = True
    while True:
        link = road.successor if forward else road.predecessor
        if link is None or link.element_type != "road" or link.element_id not in network:
            return route
        if link.element_id in route:
            return route
        road = network.road(link.element_id)
        route.append(road.id)
        forward = link.contact_point != "end"


# -- routes ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RouteLeg:
    """One road of an OpenDRIVE route: a lane followed by its links, driven one way.

    Parameters
    ----------
    road_id : str
        The road.
    chain : LaneChain
        The lane on this road (:meth:`Road.lane_chain`), named at the road end where the
        route enters it.
    forward : bool
        True if the route drives the road in increasing ``s``.
    """

    road_id: str
    chain: LaneChain
    forward: bool

    @property
    def entry_lane(self) -> int:
        """The lane id at the road end where the route enters the road."""
        return self.chain.lane_ids[0] if self.forward else self.chain.lane_ids[-1]

    @property
    def exit_lane(self) -> int:
        """The lane id at the road end where the route leaves the road."""
        return self.chain.lane_ids[-1] if self.forward else self.chain.lane_ids[0]

    def __str__(self) -> str:
        way = "+s" if self.forward else "-s"
        return f"road {self.road_id} lane {self.entry_lane} ({way})"


class RouteNetwork:
    """Road and junction connectivity of an OpenDRIVE network, for routes of lanes.

    A road's end connects to a road named by its ``<link>`` at that end (contact point
    ``start``: the next road is driven in increasing ``s``; ``end``: decreasing), or, where
    the link names a junction, to each road of that junction (``junction`` attribute) whose
    own ``<predecessor>`` / ``<successor>`` names the road at that contact end. The lane
    continues across the joint as the lane named by the exit lane's ``<successor>`` (driving
    forward) or ``<predecessor>`` (backward) where the link is to the next road itself, or as
    the lane of the next road's entry lane section whose ``<predecessor>`` / ``<successor>``
    names the exit lane where the next road's link names this road (connecting roads of
    junctions carry these); of several, the one whose centre line is nearest to the exit
    point. Junction ``<connection>`` records are not read: the connecting roads' own links
    carry the same information in the maps of this project (CARLA, esmini).
    """

    def __init__(self, network: OpenDriveNetwork) -> None:
        self.network = network
        members: dict[str, list[Road]] = {}
        for road in network.roads:
            if road.junction != "-1":
                members.setdefault(road.junction, []).append(road)
        self._members = members

    def _road(self, road_id: str) -> Road:
        if road_id not in self.network:
            raise RouteError(
                f"{self.network.path.name}: route: no road {road_id!r}; roads: "
                + ", ".join(self.network.road_ids)
            )
        return self.network.road(road_id)

    def _next_roads(self, road: Road, forward: bool) -> list[tuple[Road, bool]]:
        """Roads reachable from the exit end of ``road``, each with its direction."""
        link = road.successor if forward else road.predecessor
        end = "end" if forward else "start"
        out: list[tuple[Road, bool]] = []
        if link is not None and link.element_type == "road" and link.element_id in self.network:
            out.append((self.network.road(link.element_id), link.contact_point != "end"))
        elif link is not None and link.element_type == "junction":
            for other in self._members.get(link.element_id, []):
                for back, fwd in ((other.predecessor, True), (other.successor, False)):
                    if (
                        back is not None
                        and back.element_type == "road"
                        and back.element_id == road.id
                        and back.contact_point in (None, end)
                    ):
                        out.append((other, fwd))
        return out

    def _entry_lanes(self, leg: RouteLeg, road: Road, nxt: Road, fwd: bool) -> list[int]:
        """Lanes of ``nxt`` (at its entry end) the exit lane of ``leg`` continues as."""
        e = leg.exit_lane
        exit_section = road.lane_sections[-1 if leg.forward else 0]
        entry_section = nxt.lane_sections[0 if fwd else -1]
        link = road.successor if leg.forward else road.predecessor
        found: set[int] = set()
        lane = exit_section.lane(e)
        direct = link is not None and link.element_type == "road" and link.element_id == nxt.id
        if lane is not None and direct:
            named = lane.successors if leg.forward else lane.predecessors
            found |= {k for k in named if k and entry_section.lane(k) is not None}
        back = nxt.predecessor if fwd else nxt.successor
        if back is not None and back.element_type == "road" and back.element_id == road.id:
            for other in entry_section.lanes:
                named = other.predecessors if fwd else other.successors
                if other.id and e in named:
                    found.add(other.id)
        if len(found) > 1:
            s_exit = road.length if leg.forward else 0.0
            x, y, _, _ = road.lane_center(np.array(s_exit), leg.chain)
            s_in = np.array(0.0 if fwd else nxt.length)

            def gap(k: int) -> float:
                xk, yk, _, _ = nxt.lane_center(s_in, k)
                return math.hypot(float(xk - x), float(yk - y))

            return sorted(found, key=lambda k: (gap(k), abs(k)))
        return sorted(found)

    def leg(self, road_id: str, lane_id: int, forward: bool) -> RouteLeg:
        """The lane ``lane_id`` of a road, named at the end where a route enters it."""
        road = self._road(road_id)
        if isinstance(lane_id, str) or lane_id == 0:
            raise RouteError(
                f"road {road_id}: a route follows a lane by its lane links; lane_id must be a "
                f"non-zero lane id, got {lane_id!r} (the centre lane and the reference line "
                "carry no links)"
            )
        section = road.lane_sections[0 if forward else -1]
        if section.lane(lane_id) is None:
            where = "first" if forward else "last"
            raise RouteError(
                f"road {road_id}: lane {lane_id} is not in the {where} lane section, where the "
                f"route enters the road driving {'+s' if forward else '-s'} (lanes: "
                f"{list(section.lane_ids)})"
            )
        chain = road.lane_chain(lane_id, 0.0 if forward else road.length)
        return RouteLeg(road.id, chain, forward)

    def successors(self, leg: RouteLeg) -> list[RouteLeg]:
        """The legs a route can continue with after ``leg`` (none if its lane ends early)."""
        road = self.network.road(leg.road_id)
        if (leg.chain.s_end < road.length) if leg.forward else (leg.chain.s_start > 0.0):
            return []
        out = []
        for nxt, fwd in self._next_roads(road, leg.forward):
            for k in self._entry_lanes(leg, road, nxt, fwd)[:1]:
                out.append(RouteLeg(nxt.id, nxt.lane_chain(k, 0.0 if fwd else nxt.length), fwd))
        return out

    def start_direction(self, road_id: str, lane_id: int, following: str | None) -> bool:
        """Whether a route starting on ``road_id`` drives it in increasing ``s``: towards
        the end linked to ``following`` if given and linked at one end only, otherwise by
        the lane's side (right-hand traffic: lanes right of the centre, ids < 0, forward)."""
        road = self._road(road_id)
        if following is not None:
            ends = [
                fwd
                for fwd in (True, False)
                if following in {r.id for r, _ in self._next_roads(road, fwd)}
            ]
            if len(ends) == 1:
                return ends[0]
        return not (isinstance(lane_id, int) and lane_id > 0)

    def route(self, road_ids: Sequence[str], lane_id: int) -> tuple[RouteLeg, ...]:
        """The legs of a route through the roads ``road_ids`` in driving order, starting in
        lane ``lane_id`` of the first road.

        Raises
        ------
        RouteError
            Naming the first break: an unknown road, a road not linked to the next one
            (directly or through a junction), a lane without a lane link into the next road,
            or a lane that ends before the end of its road.
        """
        ids = [str(r) for r in road_ids]
        if not ids:
            raise RouteError("route: names no road")
        for r in ids:
            self._road(r)
        forward = self.start_direction(ids[0], lane_id, ids[1] if len(ids) > 1 else None)
        legs = [self.leg(ids[0], lane_id, forward)]
        for name in ids[1:]:
            here = legs[-1]
            road = self.network.road(here.road_id)
            if not any(nxt.id == name for nxt, _ in self._next_roads(road, here.forward)):
                end = "end" if here.forward else "start"
                raise RouteError(
                    f"route breaks after {here}: its {end} does not link to road {name} "
                    "(directly or through a junction)"
                )
            if (here.chain.s_end < road.length) if here.forward else (here.chain.s_start > 0.0):
                raise RouteError(
                    f"route breaks after {here}: the lane ends inside the road ({here.chain}), "
                    f"before it reaches road {name}"
                )
            nxt = [leg for leg in self.successors(here) if leg.road_id == name]
            if not nxt:
                raise RouteError(
                    f"route breaks after {here}: lane {here.exit_lane} has no lane link into "
                    f"road {name}"
                )
            legs.append(nxt[0])
        return tuple(legs)

    def shortest_route(self, road_id: str, lane_id: int, target: str) -> tuple[RouteLeg, ...]:
        """The shortest route (sum of the lane lengths in reference-line stations) from lane
        ``lane_id`` of ``road_id`` to any lane of road ``target`` (Dijkstra's algorithm over
        the legs, so every route found is drivable by lane links).

        Raises
        ------
        RouteError
            If ``target`` is no road or cannot be reached.
        """
        self._road(target)
        start = self.leg(str(road_id), lane_id, self.start_direction(str(road_id), lane_id, None))
        key = (start.road_id, start.forward, start.entry_lane)
        best: dict[tuple[str, bool, int], float] = {key: 0.0}
        back: dict[tuple[str, bool, int], tuple[tuple[str, bool, int], RouteLeg] | None] = {
            key: None
        }
        legs = {key: start}
        heap: list[tuple[float, int, tuple[str, bool, int]]] = [(0.0, 0, key)]
        count = 1
        while heap:
            cost, _, k = heapq.heappop(heap)
            if cost > best[k]:
                continue
            leg = legs[k]
            if leg.road_id == target and k != key:
                out = [leg]
                while (prev := back[k]) is not None:
                    k, leg = prev[0], legs[prev[0]]
                    out.append(leg)
                return tuple(reversed(out))
            if leg.road_id == target:  # the start is on the target road
                return (leg,)
            for nxt in self.successors(leg):
                nk = (nxt.road_id, nxt.forward, nxt.entry_lane)
                c = cost + leg.chain.length
                if c < best.get(nk, math.inf):
                    best[nk], back[nk], legs[nk] = c, (k, nxt), nxt
                    heapq.heappush(heap, (c, count, nk))
                    count += 1
        raise RouteError(
            f"route_to = {target!r}: road {target} cannot be reached from {start} by lane links"
        )


# -- reader ---------------------------------------------------------------------------------


def read_opendrive(
    path: str | os.PathLike[str], *, strict: bool = False, warn: bool = True
) -> OpenDriveNetwork:
    """Read an ASAM OpenDRIVE file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.
    strict : bool
        Refuse a file with discontinuities (module docstring, "Discontinuities"): planView
        gaps over :data:`JOIN_TOLERANCE` = 1 mm or kinks over :data:`KINK_TOLERANCE_DEG` =
        0.5 deg, laneOffset jumps over 1 mm (except at lane-section starts), lane-border jumps
        over 1 mm between linked lanes of consecutive lane sections, and road lengths that
        differ from the end of their planView by more than :data:`LENGTH_ROUNDING` = 1 um.
    warn : bool
        Without ``strict``, issue one :class:`OpenDriveWarning` per discontinuity (the
        message is :meth:`OpenDriveNetwork.warning_lines`); they are always available as
        :attr:`OpenDriveNetwork.discontinuities`.

    Returns
    -------
    OpenDriveNetwork

    Raises
    ------
    OpenDriveError
        If the file is not well-formed XML, has a DTD or entities, is not an OpenDRIVE
        document or misses or malforms a record or attribute that is read, has a negative
        lane width or a road length that disagrees with its planView (module docstring,
        "Validation"); with ``strict``, also if it has a discontinuity (the message names the
        first one and the count).
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    name = path.name
    root = _parse_xml(path.read_bytes(), name)
    if _local(root.tag) != "OpenDRIVE":
        raise OpenDriveError(f"{name}: root element is <{_local(root.tag)}>, not <OpenDRIVE>")
    elements = _children(root, "road")
    if not elements:
        raise OpenDriveError(f"{name}: no <road> records")
    roads: list[Road] = []
    for index, element in enumerate(elements):
        road = _parse_road(element, index, name)
        if any(other.id == road.id for other in roads):
            raise OpenDriveError(f"{name}: road {road.id}: duplicate road id")
        roads.append(road)
    network = OpenDriveNetwork(path, tuple(roads))
    lines = network.warning_lines()
    if strict and lines:
        more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
        raise OpenDriveError(f"{lines[0]}{more}; refused by strict mode")
    if warn:
        for line in lines:
            warnings.warn(line, OpenDriveWarning, stacklevel=2)
    return network


# -- streaming reader (big maps) ------------------------------------------------------------


def stream_roads(path: str | os.PathLike[str]) -> Iterator[Road]:
    """The roads of an OpenDRIVE file in file order, parsed one ``<road>`` at a time.

    The file is read with the safe streaming parser (``defusedxml.ElementTree.iterparse``: no
    DTD, no entities, no external access) and each ``<road>`` element is dropped once its
    :class:`Road` is built, so memory stays that of one road (plus the caller's). Each road is
    validated as by :func:`read_opendrive`, which raises the same :class:`OpenDriveError`;
    discontinuities are not reported here (see :attr:`Road.discontinuities`). As the file is
    not parsed first, a road error is raised before a syntax error later in the file.
    """
    path = Path(path)
    seen: set[str] = set()
    for index, element in _iter_road_elements(path):
        road = _parse_road(element, index, path.name)
        if road.id in seen:
            raise OpenDriveError(f"{path.name}: road {road.id}: duplicate road id")
        seen.add(road.id)
        yield road


class LazyOpenDriveNetwork:
    """The road ids of one OpenDRIVE file, with each :class:`Road` built when first asked for.

    Made by :func:`scan_opendrive`. It answers as :class:`OpenDriveNetwork` does
    (:attr:`road_ids`, ``in``, :meth:`road`), but only the roads built so far
    (:attr:`built_ids`) are parsed, validated and checked for discontinuities: those of a road
    are checked (``strict`` refuses it, ``warn`` issues its warnings) when it is built, and
    :attr:`discontinuities` and :meth:`warning_lines` cover the built roads only. Building a
    road not built during the scan reads the file again (streaming) up to that road.
    """

    def __init__(
        self, path: Path, road_ids: tuple[str, ...], *, strict: bool = False, warn: bool = True
    ) -> None:
        self.path = path
        self._ids = road_ids
        self._index = {road_id: i for i, road_id in enumerate(road_ids)}
        self._built: dict[str, Road] = {}
        self._strict = strict
        self._warn = warn

    @property
    def road_ids(self) -> tuple[str, ...]:
        """Road ids in file order."""
        return self._ids

    @property
    def built_ids(self) -> tuple[str, ...]:
        """Ids of the roads built so far, in file order."""
        return tuple(i for i in self._ids if i in self._built)

    @property
    def roads(self) -> tuple[Road, ...]:
        """Every road in file order (builds the roads not built yet)."""
        missing = [i for i in self._ids if i not in self._built]
        if missing:
            self._build(set(missing))
        return tuple(self._built[i] for i in self._ids)

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """:attr:`Road.discontinuities` of the built roads, in file order."""
        return tuple(d for i in self.built_ids for d in self._built[i].discontinuities)

    def warning_lines(self) -> list[str]:
        """One line per discontinuity of the built roads, as
        :meth:`OpenDriveNetwork.warning_lines`."""
        return [f"{self.path.name}: {d}" for d in self.discontinuities]

    def __contains__(self, road_id: object) -> bool:
        return road_id in self._index

    def road(self, road_id: str) -> Road:
        """The road with id ``road_id``, built (and kept) on first use.

        Raises
        ------
        KeyError
            If there is no such road; the message lists the available ids.
        OpenDriveError
            If the road is malformed, or with ``strict`` has a discontinuity.
        """
        if road_id not in self._index:
            available = ", ".join(self._ids)
            raise KeyError(
                f"road_id {road_id!r} not in {self.path.name}; available road ids: {available}"
            )
        if road_id not in self._built:
            self._build({road_id})
        return self._built[road_id]

    def _build(self, wanted: set[str]) -> None:
        found: list[Road] = []
        for index, element in _iter_road_elements(self.path):
            road_id = _road_id(element, index, self.path.name)
            if road_id in wanted:
                found.append(_parse_road(element, index, self.path.name))
                wanted.discard(road_id)
                if not wanted:
                    break
        self._add(found)

    def _add(self, roads: Sequence[Road]) -> None:
        """Check the new roads (strict, warn) and keep them."""
        lines = [f"{self.path.name}: {d}" for road in roads for d in road.discontinuities]
        if self._strict and lines:
            more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
            raise OpenDriveError(f"{lines[0]}{more}; refused by strict mode")
        for road in roads:
            self._built[road.id] = road
        if self._warn:
            for line in lines:
                warnings.warn(line, OpenDriveWarning, stacklevel=4)


def scan_opendrive(
    path: str | os.PathLike[str],
    build: Collection[str] = (),
    *,
    first: bool = False,
    strict: bool = False,
    warn: bool = True,
) -> LazyOpenDriveNetwork:
    """Read the road ids of an OpenDRIVE file in one streaming pass, building only some roads.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.
    build : collection of str
        Ids of the roads to build during the pass (ids not in the file are ignored).
    first : bool
        Also build the first road of the file.
    strict, warn : bool
        As for :func:`read_opendrive`, for each road when it is built.

    Returns
    -------
    LazyOpenDriveNetwork

    Raises
    ------
    OpenDriveError
        As :func:`read_opendrive` for the file (syntax, DTD or entities, root element, no
        roads, a road without id, duplicate ids) and for the roads built; the other roads are
        not validated.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    name = path.name
    wanted = set(build)
    ids: list[str] = []
    seen: set[str] = set()
    built: list[Road] = []
    for index, element in _iter_road_elements(path):
        road_id = _road_id(element, index, name)
        if road_id in seen:
            raise OpenDriveError(f"{name}: road {road_id}: duplicate road id")
        seen.add(road_id)
        ids.append(road_id)
        if road_id in wanted or (first and index == 0):
            built.append(_parse_road(element, index, name))
    network = LazyOpenDriveNetwork(path, tuple(ids), strict=strict, warn=warn)
    network._add(built)
    return network


def _road_id(element: Element, index: int, file: str) -> str:
    road_id = element.get("id")
    if road_id is None or not road_id.strip():
        raise OpenDriveError(f"{file}: road[{index}] (no id): attribute 'id' missing")
    return road_id


def _iter_road_elements(path: Path) -> Iterator[tuple[int, Element]]:
    """``(index, element)`` of each ``<road>`` child of the root, parsed safely and streaming;
    each element is cleared once the consumer moves on."""
    name = path.name
    with path.open("rb") as source:
        yield from _road_events(source, name)


def _road_events(source: BinaryIO, name: str) -> Iterator[tuple[int, Element]]:
    index = 0
    depth = 0
    root: Element | None = None
    try:
        events = SafeET.iterparse(
            source,
            events=("start", "end"),
            forbid_dtd=True,
            forbid_entities=True,
            forbid_external=True,
        )
        for event, element in events:
            if event == "start":
                depth += 1
                if depth == 1:
                    root = element
                    if _local(root.tag) != "OpenDRIVE":
                        raise OpenDriveError(
                            f"{name}: root element is <{_local(root.tag)}>, not <OpenDRIVE>"
                        )
                continue
            depth -= 1
            if depth != 1:
                continue
            if _local(element.tag) == "road":
                yield index, element
                index += 1
            element.clear()
            if root is not None:
                root.clear()
    except DTDForbidden:
        raise OpenDriveError(
            f"{name}: XML document type declaration (DTD) rejected: DTDs and entities are not "
            "allowed"
        ) from None
    except EntitiesForbidden as exc:
        raise OpenDriveError(f"{name}: XML entity {exc.name!r} rejected: not allowed") from None
    except DefusedXmlException as exc:
        raise OpenDriveError(f"{name}: unsafe XML rejected: {exc}") from None
    except SafeET.ParseError as exc:
        raise OpenDriveError(f"{name}: not well-formed XML: {exc}") from None
    if index == 0:
        raise OpenDriveError(f"{name}: no <road> records")


_REPORTED: set[tuple[str, str]] = set()


def report_discontinuities(
    network: OpenDriveNetwork | LazyOpenDriveNetwork,
    stream: TextIO | None = None,
    *,
    once: bool = False,
) -> int:
    """Write ``warning: LINE`` for each of :meth:`OpenDriveNetwork.warning_lines`.

    Parameters
    ----------
    network : OpenDriveNetwork or LazyOpenDriveNetwork
        A network read with ``warn=False`` (of a lazy one, the roads built so far).
    stream : text stream, optional
        Where to write; ``sys.stderr`` by default.
    once : bool
        Skip lines already reported with ``once`` by this process for the same file (for
        roads built repeatedly, e.g. once per run of a comparison).

    Returns
    -------
    int
        Number of lines written.
    """
    stream = sys.stderr if stream is None else stream
    key = str(network.path.resolve())
    written = 0
    for line in network.warning_lines():
        if once:
            if (key, line) in _REPORTED:
                continue
            _REPORTED.add((key, line))
        stream.write(f"warning: {line}\n")
        written += 1
    return written


def _parse_xml(data: bytes, name: str) -> Element:
    try:
        return SafeET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DTDForbidden:
        raise OpenDriveError(
            f"{name}: XML document type declaration (DTD) rejected: DTDs and entities are not "
            "allowed"
        ) from None
    except EntitiesForbidden as exc:
        raise OpenDriveError(f"{name}: XML entity {exc.name!r} rejected: not allowed") from None
    except DefusedXmlException as exc:
        raise OpenDriveError(f"{name}: unsafe XML rejected: {exc}") from None
    except SafeET.ParseError as exc:
        raise OpenDriveError(f"{name}: not well-formed XML: {exc}") from None


def _local(tag: str) -> str:
    """Tag name without an XML namespace."""
    return tag.rpartition("}")[2]


def _children(element: Element, tag: str) -> list[Element]:
    return [child for child in element if _local(child.tag) == tag]


def _child(element: Element | None, tag: str) -> Element | None:
    if element is None:
        return None
    found = _children(element, tag)
    return found[0] if found else None


def _text(element: Element, attribute: str, where: str) -> str:
    value = element.get(attribute)
    if value is None:
        raise OpenDriveError(f"{where}: attribute '{attribute}' missing")
    return value


def _number(element: Element, attribute: str, where: str, *, positive: bool = False) -> float:
    """A finite float attribute (``> 0`` if ``positive``)."""
    text = _text(element, attribute, where)
    value = float(text) if _NUMBER.fullmatch(text.strip()) else math.nan
    if positive and not (math.isfinite(value) and value > 0.0):
        raise OpenDriveError(f"{where}: attribute '{attribute}' must be a number > 0, got {text!r}")
    if not math.isfinite(value):
        raise OpenDriveError(
            f"{where}: attribute '{attribute}' must be a finite number, got {text!r}"
        )
    return value


def _integer(element: Element, attribute: str, where: str) -> int:
    text = _text(element, attribute, where)
    if not _INTEGER.fullmatch(text.strip()):
        raise OpenDriveError(f"{where}: attribute '{attribute}' must be an integer, got {text!r}")
    return int(text)


def _numbers(element: Element, attributes: Sequence[str], where: str) -> list[float]:
    return [_number(element, attribute, where) for attribute in attributes]


def _parse_road(element: Element, index: int, file: str) -> Road:
    road_id = _road_id(element, index, file)
    where = f"{file}: road {road_id}"
    length = _number(element, "length", where, positive=True)
    geometries = _parse_plan_view(element, where, length)
    declared = None
    if abs(geometries[-1].end_s - length) > LENGTH_ROUNDING:  # within length_tolerance
        declared, length = length, geometries[-1].end_s
    lane_offsets, lane_sections = _parse_lanes(element, where)
    link = _child(element, "link")
    try:
        return Road(
            id=road_id,
            name=element.get("name", ""),
            length=length,
            declared_length=declared,
            junction=element.get("junction", "-1"),
            geometries=geometries,
            lane_offsets=lane_offsets,
            lane_sections=lane_sections,
            predecessor=_parse_link(_child(link, "predecessor"), f"{where}: link <predecessor>"),
            successor=_parse_link(_child(link, "successor"), f"{where}: link <successor>"),
        )
    except ValueError as exc:
        raise OpenDriveError(f"{where}: {exc}") from None


def _parse_link(element: Element | None, where: str) -> RoadLink | None:
    if element is None:
        return None
    return RoadLink(
        element_type=_text(element, "elementType", where),
        element_id=_text(element, "elementId", where),
        contact_point=element.get("contactPoint"),
    )


def _parse_plan_view(element: Element, where: str, length: float) -> tuple[GeometryRecord, ...]:
    plan_view = _child(element, "planView")
    if plan_view is None:
        raise OpenDriveError(f"{where}: <planView> missing")
    geometries = _children(plan_view, "geometry")
    if not geometries:
        raise OpenDriveError(f"{where}: <planView> has no <geometry> records")
    records = tuple(
        _parse_geometry(geometry, f"{where}: planView geometry[{i}]")
        for i, geometry in enumerate(geometries)
    )
    _check_stations(records, length, where)
    return records


def _parse_geometry(element: Element, where: str) -> GeometryRecord:
    shapes = [child for child in element if _local(child.tag) not in _NON_SHAPE_CHILDREN]
    if not shapes:
        raise OpenDriveError(f"{where}: no geometry type (expected one of {_GEOMETRY_KINDS})")
    kind = _local(shapes[0].tag)
    if kind not in _GEOMETRY_KINDS:
        raise OpenDriveError(
            f"{where}: unknown geometry type <{kind}> (expected one of {_GEOMETRY_KINDS})"
        )
    if len(shapes) > 1:
        raise OpenDriveError(f"{where} <{kind}>: more than one geometry type")
    where = f"{where} <{kind}>"
    shape = shapes[0]
    s = _number(element, "s", where)
    pose = _numbers(element, ("x", "y", "hdg"), where)
    length = _number(element, "length", where, positive=True)
    try:
        return GeometryRecord(s, _make_segment(kind, shape, pose, length, where))
    except ValueError as exc:
        if isinstance(exc, OpenDriveError):
            raise
        raise OpenDriveError(f"{where}: {exc}") from None


def _make_segment(
    kind: str, shape: Element, pose: list[float], length: float, where: str
) -> Segment:
    x, y, hdg = pose
    if kind == "line":
        return LineSegment(x, y, hdg, length)
    if kind == "arc":
        return ArcSegment(x, y, hdg, length, _number(shape, "curvature", where))
    if kind == "spiral":
        curv_start, curv_end = _numbers(shape, ("curvStart", "curvEnd"), where)
        return SpiralSegment(x, y, hdg, length, curv_start, curv_end)
    if kind == "poly3":
        return Poly3Segment(x, y, hdg, length, *_numbers(shape, "abcd", where))
    names = ("aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV")
    p_range = _text(shape, "pRange", where)
    if p_range not in ParamPoly3Segment.P_RANGES:
        raise OpenDriveError(
            f"{where}: attribute 'pRange' must be one of {ParamPoly3Segment.P_RANGES}, "
            f"got {p_range!r}"
        )
    return ParamPoly3Segment(x, y, hdg, length, *_numbers(shape, names, where), p_range=p_range)


def _check_stations(records: tuple[GeometryRecord, ...], length: float, where: str) -> None:
    """The records must tile ``[0, length]`` in s up to S_TOLERANCE, and end at ``length``
    within :func:`length_tolerance`."""
    if abs(records[0].s) > S_TOLERANCE:
        raise OpenDriveError(
            f"{where}: planView geometry[0]: attribute 's' must be 0, got {records[0].s!r}"
        )
    for i in range(1, len(records)):
        previous, record = records[i - 1], records[i]
        gap = record.s - previous.end_s
        if record.s < previous.s or gap > S_TOLERANCE:
            raise OpenDriveError(
                f"{where}: planView geometry[{i}]: attribute 's' = {record.s!r} does not follow "
                f"geometry[{i - 1}] (s + length = {previous.end_s!r})"
            )
    end = records[-1].end_s
    tolerance = length_tolerance(length)
    if abs(length - end) > tolerance:
        longer = "exceeds" if length > end else "falls short of"
        raise OpenDriveError(
            f"{where}: attribute 'length' = {length!r} m {longer} the end of the planView at "
            f"s = {end!r} m (geometry[{len(records) - 1}] s + length) by "
            f"{abs(length - end):.6g} m; must agree within {_metres(tolerance)} (max(1 mm, "
            "1e-6 of the length))"
        )


def _parse_lanes(
    element: Element, where: str
) -> tuple[tuple[LaneOffset, ...], tuple[LaneSection, ...]]:
    lanes = _child(element, "lanes")
    if lanes is None:
        raise OpenDriveError(f"{where}: <lanes> missing")
    offsets = tuple(
        LaneOffset(*_numbers(record, ("s", "a", "b", "c", "d"), f"{where}: laneOffset[{i}]"))
        for i, record in enumerate(_children(lanes, "laneOffset"))
    )
    sections = _children(lanes, "laneSection")
    if not sections:
        raise OpenDriveError(f"{where}: <lanes> has no <laneSection>")
    return offsets, tuple(
        _parse_section(section, f"{where}: laneSection[{j}]") for j, section in enumerate(sections)
    )


def _parse_section(element: Element, where: str) -> LaneSection:
    s = _number(element, "s", where)
    left = _parse_side(element, "left", where)
    right = _parse_side(element, "right", where)
    center = _parse_side(element, "center", where)
    if len(center) > 1:
        raise OpenDriveError(f"{where}: <center> has more than one lane")
    try:
        return LaneSection(
            s=s,
            left=tuple(sorted(left, key=lambda lane: lane.id)),
            center=center[0] if center else None,
            right=tuple(sorted(right, key=lambda lane: -lane.id)),
        )
    except ValueError as exc:
        raise OpenDriveError(f"{where}: {exc}") from None


def _parse_side(section: Element, side: str, where: str) -> list[Lane]:
    container = _child(section, side)
    if container is None:
        return []
    lanes = []
    for i, element in enumerate(_children(container, "lane")):
        lane_id = _integer(element, "id", f"{where}: <{side}> lane[{i}]")
        lane_where = f"{where}: <{side}> lane {lane_id}"
        sign = {"left": 1, "right": -1, "center": 0}[side]
        if (lane_id > 0) - (lane_id < 0) != sign:
            raise OpenDriveError(f"{lane_where}: attribute 'id' has the wrong sign for <{side}>")
        lane_type = element.get("type", "none") if side == "center" else None
        if lane_type is None:
            lane_type = _text(element, "type", lane_where)
        widths = tuple(
            LaneWidth(
                *_numbers(record, ("sOffset", "a", "b", "c", "d"), f"{lane_where}: width[{k}]")
            )
            for k, record in enumerate(_children(element, "width"))
        )
        link = _child(element, "link")
        links = {
            kind: tuple(
                _integer(item, "id", f"{lane_where}: link <{kind}>[{m}]")
                for m, item in enumerate(_children(link, kind) if link is not None else ())
            )
            for kind in ("predecessor", "successor")
        }
        try:
            lanes.append(Lane(lane_id, lane_type, widths, links["predecessor"], links["successor"]))
        except ValueError as exc:
            raise OpenDriveError(f"{where}: {exc}") from None
    return lanes
