"""The OpenDRIVE :class:`Road`: its reference line, lane offset and lane centre lines,
evaluated at road stations (package docstring of :mod:`utpp.roads.opendrive`)."""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from utpp.roads.opendrive.checks import Discontinuity, RoadChecks
from utpp.roads.opendrive.links import LaneLinks
from utpp.roads.opendrive.records import (
    FloatArray,
    GeometryRecord,
    LaneChain,
    LaneOffset,
    LaneSection,
    RoadLink,
    RoadSummary,
    SampledLane,
    Terms,
    cubic_terms,
    last_at_or_before,
)
from utpp.roads.segments import Segment, as_stations

_MAX_SAMPLES: Final[int] = 10_000_000


@dataclass(frozen=True)
class Road(LaneLinks, RoadChecks):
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
    rule : {"RHT", "LHT"}
        The road's traffic rule (attribute ``rule``, right-hand traffic by default): under
        RHT the lanes right of the centre line (ids < 0) are driven in increasing ``s``,
        under LHT those left of it (:meth:`travels_forward`).

    Raises
    ------
    ValueError
        Besides malformed records, for a lane width below ``-JOIN_TOLERANCE`` anywhere on the
        stations its ``<width>`` record covers (package docstring, "Validation").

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
    rule: str = "RHT"

    _geometry_starts: FloatArray = field(init=False, repr=False, compare=False)
    _section_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_starts: FloatArray = field(init=False, repr=False, compare=False)
    _offset_coefs: FloatArray = field(init=False, repr=False, compare=False)
    _forward: tuple[dict[int, int], ...] = field(init=False, repr=False, compare=False)
    _backward: tuple[dict[int, int], ...] = field(init=False, repr=False, compare=False)
    _discontinuities: tuple[Discontinuity, ...] = field(init=False, repr=False, compare=False)

    def travels_forward(self, lane_id: int) -> bool:
        """Whether lane ``lane_id`` is driven in increasing ``s`` under the road's
        :attr:`rule` (the lane's ``direction`` attribute of OpenDRIVE 1.7 is not read)."""
        return (lane_id < 0) == (self.rule == "RHT")

    def __post_init__(self) -> None:
        if self.rule not in ("RHT", "LHT"):
            raise ValueError(f"Road.rule must be 'RHT' or 'LHT', got {self.rule!r}")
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
            if any(b - a < 0.0 for a, b in itertools.pairwise(array.tolist())):  # np.diff < 0
                raise ValueError(f"Road.{name} must be in increasing s, got s = {values}")
            object.__setattr__(self, attribute, array)
        coefs = np.array([[o.a, o.b, o.c, o.d] for o in self.lane_offsets], dtype=np.float64)
        object.__setattr__(self, "_offset_coefs", coefs.reshape(-1, 4))
        self._check_offsets()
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

    # -- reference line ---------------------------------------------------------------------
    def _stations(self, s: ArrayLike) -> FloatArray:
        return as_stations(s, self.length, "s")

    def _by_record(
        self, s: FloatArray, evaluate: Callable[[Segment, FloatArray], FloatArray], width: int = 0
    ) -> FloatArray:
        """Evaluate each station on the geometry record containing it."""
        flat = s.reshape(-1)
        index = np.clip(last_at_or_before(self._geometry_starts, flat), 0, None)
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
    def _lane_offset_terms(self, s: FloatArray, end: float = math.inf) -> Terms:
        """The lane offset's terms at flat ``s``; from ``end`` on, those of the record in
        force just below ``end`` (the end of a lane whose section ends there: a record
        starting at the next section belongs to that section, not to the lane)."""
        zeros = np.zeros_like(s)
        if not self.lane_offsets:
            return zeros, zeros.copy(), zeros.copy()
        k = last_at_or_before(self._offset_starts, s)
        if end < self.length:
            below = int(np.searchsorted(self._offset_starts, end, side="left")) - 1
            k = np.where(s >= end, np.minimum(k, below), k)
        before = k < 0
        k = np.maximum(k, 0)
        terms = cubic_terms(self._offset_coefs[k], s - self._offset_starts[k])
        return tuple(np.where(before, 0.0, term) for term in terms)  # type: ignore[return-value]  # 3 arrays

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
        # a chain that ends before the road does is evaluated at its end in its own section
        terms = self._lane_offset_terms(s, chain.s_end)
        t, dt, ddt = (np.array(term, dtype=np.float64) for term in terms)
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
        are used (at the end of a chain that ends before the road, those of its last lane section
        and of the laneOffset record in force in it, not of a record starting at the next
        section).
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
        return tuple(v.reshape(shape) for v in (x, y, heading, curvature, speed))  # type: ignore[return-value]  # 5 arrays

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
