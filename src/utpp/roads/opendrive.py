"""Safe reader of ASAM OpenDRIVE (.xodr) road networks and their lane centre lines.

The reader parses with :mod:`defusedxml` (no DTD, no entity expansion, no external or network
access) and keeps the records a path tracker needs: the planView of each road (ASAM OpenDRIVE
1.8 section "Reference line", geometry records of :mod:`utpp.roads.segments`), its road links
("Road linkage"), its laneOffset records ("Lane offset") and its lane sections with the lane
widths ("Lane sections", "Lane width"). Everything else (elevation, objects, signals,
junction definitions, road marks, user data) is ignored.

Any problem with a file (not well-formed XML, a DTD or entity, a missing or malformed required
record or attribute) raises :class:`OpenDriveError` with a one-line message naming the file, the
road, the record and the attribute, e.g.
``curves.xodr: road 1: planView geometry[2] <arc>: attribute 'curvature' missing``.
Record indices in messages count from 0 in file order.

Coordinates: x, y [m] in the file's inertial frame; the road frame has the station ``s`` [m]
along the reference line and the lateral coordinate ``t`` [m], positive to the left.
"""

from __future__ import annotations

import math
import operator
import os
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException, DTDForbidden, EntitiesForbidden
from numpy.typing import ArrayLike, NDArray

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
    "GeometryRecord",
    "Lane",
    "LaneOffset",
    "LaneSection",
    "LaneWidth",
    "OpenDriveError",
    "OpenDriveNetwork",
    "Road",
    "RoadLink",
    "RoadSummary",
    "SampledLane",
    "follow_successors",
    "read_opendrive",
]

FloatArray = NDArray[np.float64]
Terms = tuple[FloatArray, FloatArray, FloatArray]

_MAX_SAMPLES: Final[int] = 10_000_000
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_GEOMETRY_KINDS: Final[tuple[str, ...]] = ("line", "arc", "spiral", "poly3", "paramPoly3")
_NON_SHAPE_CHILDREN: Final[frozenset[str]] = frozenset({"userData", "include", "dataQuality"})


class OpenDriveError(ValueError):
    """A file is not a readable ASAM OpenDRIVE road network; the message names where."""


# -- data model -----------------------------------------------------------------------------


def _cubic_terms(coef: NDArray[np.float64], ds: FloatArray) -> Terms:
    """Value, first and second derivative of ``a + b ds + c ds^2 + d ds^3``, row-wise coef."""
    a, b, c, d = coef[..., 0], coef[..., 1], coef[..., 2], coef[..., 3]
    value = a + ds * (b + ds * (c + ds * d))
    slope = b + ds * (2.0 * c + 3.0 * d * ds)
    bend = 2.0 * c + 6.0 * d * ds
    return value, slope, bend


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
    """

    id: int
    type: str
    widths: tuple[LaneWidth, ...]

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


@dataclass(frozen=True, eq=False)
class SampledLane:
    """A lane centre line sampled along its road (read-only arrays of equal length).

    Attributes
    ----------
    road_id : str
        Id of the road.
    lane_id : int
        Lane id (0: the reference line).
    s : numpy.ndarray
        Road stations [m], from 0 to the road length inclusive.
    x, y : numpy.ndarray
        Position [m].
    heading : numpy.ndarray
        Heading of the centre line [rad].
    curvature : numpy.ndarray
        Signed curvature of the centre line [1/m].
    """

    road_id: str
    lane_id: int
    s: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    curvature: FloatArray

    def __post_init__(self) -> None:
        for name in ("s", "x", "y", "heading", "curvature"):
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

    _geometry_starts: FloatArray = field(init=False, repr=False, compare=False)
    _section_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_coefs: FloatArray = field(init=False, repr=False, compare=False)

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

    def _lateral_terms(self, s: FloatArray, lane_id: int) -> Terms:
        """``t``, ``dt/ds``, ``d2t/ds2`` of the centre line of lane ``lane_id`` at flat ``s``."""
        t = np.zeros_like(s)
        dt = np.zeros_like(s)
        ddt = np.zeros_like(s)
        if lane_id == 0:
            return t, dt, ddt
        offset = self._lane_offset_terms(s)
        step = 1 if lane_id > 0 else -1
        index = np.clip(_last_at_or_before(self._section_starts, s), 0, None)
        for j in np.unique(index):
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

    def lane_lateral_offset(self, s: ArrayLike, lane_id: int) -> FloatArray:
        """Lateral coordinate ``t`` [m] of the centre line of lane ``lane_id`` at station ``s``.

        For ``k > 0``: ``t = offset + w_1 + ... + w_(k-1) + w_k / 2``; for ``k < 0``:
        ``t = offset - (w_-1 + ... + w_(k+1) + w_k / 2)``, with the lane offset of
        :meth:`lane_offset` and the widths ``w`` of the lane section containing ``s``.
        ``lane_id = 0`` denotes the reference line itself: ``t = 0`` (not shifted by the lane
        offset).
        """
        lane_id = operator.index(lane_id)
        s = self._stations(s)
        return self._lateral_terms(s.reshape(-1), lane_id)[0].reshape(s.shape)

    # -- lane centre lines ------------------------------------------------------------------
    def lane_center(
        self, s: ArrayLike, lane_id: int
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        r"""Centre line of lane ``lane_id`` at road station ``s``.

        Parameters
        ----------
        s : array_like
            Road stations [m], any shape.
        lane_id : int
            Lane id; 0 denotes the reference line itself (``t = 0``, see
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
        :math:`A' = -\sigma (t'\kappa + t\kappa')`. Its curvature
        :math:`(c' \times c'') / |c'|^3` is

        .. math::

            \kappa_c = \frac{\sigma\kappa (A^2 + t'^2) + A t''
                              + \sigma t' (t'\kappa + t\kappa')}{(A^2 + t'^2)^{3/2}},

        which is :math:`\kappa / (1 - t\kappa)` for a constant offset, and its heading is
        :math:`\theta + \operatorname{atan2}(t', A)`. ``t'`` and ``t''`` come from the
        laneOffset and width polynomials; :math:`\kappa' = d\kappa/ds` is analytic for every
        geometry type (:meth:`reference_curvature_rate`). At the start of a width, laneOffset,
        lane-section or geometry record the one-sided values of the record starting there
        are used.
        """
        return self.lane_frame(s, lane_id)[:4]

    def lane_frame(
        self, s: ArrayLike, lane_id: int
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`lane_center` and :meth:`lane_speed` in one evaluation:
        ``x, y, heading, curvature, speed``."""
        lane_id = operator.index(lane_id)
        s = self._stations(s)
        flat = s.reshape(-1)
        point = self.reference_point(flat)
        theta = self.reference_heading(flat)
        kappa = self.reference_curvature(flat)
        dkappa = self.reference_curvature_rate(flat)
        sigma = self.reference_speed(flat)
        t, dt, ddt = self._lateral_terms(flat, lane_id)
        shrink = 1.0 - t * kappa
        if np.any(shrink <= 0.0):
            bad = float(flat[np.argmax(shrink <= 0.0)])
            raise ValueError(
                f"road {self.id}: lane_id {lane_id} passes the centre of curvature of the "
                f"reference line at s = {bad!r} m (1 - t kappa <= 0)"
            )
        a = sigma * shrink
        x = point[:, 0] - t * np.sin(theta)
        y = point[:, 1] + t * np.cos(theta)
        heading = theta + np.arctan2(dt, a)
        speed2 = a * a + dt * dt
        numerator = sigma * (kappa * speed2 + dt * (dt * kappa + t * dkappa)) + a * ddt
        curvature = numerator / speed2**1.5
        shape = s.shape
        speed = np.sqrt(speed2)
        return tuple(v.reshape(shape) for v in (x, y, heading, curvature, speed))  # type: ignore[return-value]

    def lane_speed(self, s: ArrayLike, lane_id: int) -> FloatArray:
        """``|dc/ds|`` [1]: arc length of the centre line of ``lane_id`` per metre of station.

        ``sqrt(A^2 + t'^2)`` with ``A = sigma (1 - t kappa)`` in the notation of
        :meth:`lane_center`; 1 on the reference line of exact records.
        """
        return self.lane_frame(s, lane_id)[4]

    def sample_lane(self, lane_id: int, step: float) -> SampledLane:
        """Sample the centre line of lane ``lane_id`` every ``step`` metres.

        Stations are ``0, step, 2 step, ...`` below the road length, and the road length
        itself (a grid station within ``1e-6 * step`` of the length is replaced by it).

        Parameters
        ----------
        lane_id : int
            Lane id (0: the reference line).
        step : float
            Station spacing [m], > 0.

        Returns
        -------
        SampledLane
        """
        if not (math.isfinite(step) and step > 0.0):
            raise ValueError(f"step must be a finite number > 0 m, got {step!r}")
        count = math.floor(self.length / step) + 1
        if count > _MAX_SAMPLES:
            raise ValueError(f"step = {step!r} m gives {count} samples, more than {_MAX_SAMPLES}")
        grid = step * np.arange(count, dtype=np.float64)
        grid = grid[grid < self.length - 1e-6 * step]
        s = np.append(grid, self.length)
        x, y, heading, curvature = self.lane_center(s, lane_id)
        return SampledLane(self.id, operator.index(lane_id), s, x, y, heading, curvature)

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


# -- reader ---------------------------------------------------------------------------------


def read_opendrive(path: str | os.PathLike[str]) -> OpenDriveNetwork:
    """Read an ASAM OpenDRIVE file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.

    Returns
    -------
    OpenDriveNetwork

    Raises
    ------
    OpenDriveError
        If the file is not well-formed XML, has a DTD or entities, is not an OpenDRIVE
        document or misses or malforms a record or attribute that is read.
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
    return OpenDriveNetwork(path, tuple(roads))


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
    road_id = element.get("id")
    if road_id is None or not road_id.strip():
        raise OpenDriveError(f"{file}: road[{index}] (no id): attribute 'id' missing")
    where = f"{file}: road {road_id}"
    length = _number(element, "length", where, positive=True)
    geometries = _parse_plan_view(element, where, length)
    lane_offsets, lane_sections = _parse_lanes(element, where)
    link = _child(element, "link")
    try:
        return Road(
            id=road_id,
            name=element.get("name", ""),
            length=length,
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
    """The records must tile ``[0, length]`` in s up to S_TOLERANCE."""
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
    overshoot = length - records[-1].end_s
    if overshoot > S_TOLERANCE:
        raise OpenDriveError(
            f"{where}: attribute 'length' = {length!r} exceeds the end of the planView "
            f"({records[-1].end_s!r}) by {overshoot:.6g} m"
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
        try:
            lanes.append(Lane(lane_id, lane_type, widths))
        except ValueError as exc:
            raise OpenDriveError(f"{where}: {exc}") from None
    return lanes
