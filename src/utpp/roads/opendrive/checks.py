"""Checks of an OpenDRIVE road on reading: lane widths, and the discontinuities of its
planView, lane offset and road length (package docstring of :mod:`utpp.roads.opendrive`,
"Validation" and "Discontinuities"), and their report on stderr."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final, TextIO

import numpy as np

from utpp.roads.keys import MAX_COORDINATE, WHERE_FLOATS
from utpp.roads.opendrive.records import (
    JOIN_TOLERANCE,
    KINK_TOLERANCE_DEG,
    FloatArray,
    GeometryRecord,
    Lane,
    LaneOffset,
    LaneSection,
    LaneWidth,
    cubic_minimum,
    cubic_terms,
)

if TYPE_CHECKING:
    from utpp.roads.opendrive.network import OpenDriveNetwork
    from utpp.roads.opendrive.reader import LazyOpenDriveNetwork

_SAME_STATION: Final[float] = 1e-6  # [m] a laneOffset record this close starts with a section


@dataclass(frozen=True)
class Discontinuity:
    """A jump of a road's geometry found on reading (package docstring, "Discontinuities").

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
        size = f"{self.size:.3f} deg" if self.kind == "planView kink" else metres(self.size)
        return f"road {self.road_id}, s = {self.s:.3f} m: {self.kind} {size} {self.where}"


def _check_reach(
    record: Callable[[], str],
    coefs: tuple[float, float, float, float],
    s0: float,
    low: float,
    high: float,
) -> None:
    """A lateral cubic (width or lane offset) of ``record`` starting at road station ``s0``
    must stay within ``MAX_COORDINATE`` on ``ds`` in ``[low, high]`` (its extremes found
    analytically, as the width minimum); ValueError naming the record, the value and the
    station where it reaches furthest."""
    if high < low:
        return
    a, b, c, d = coefs
    ds_low, lowest = cubic_minimum(a, b, c, d, low, high)
    ds_high, negated = cubic_minimum(-a, -b, -c, -d, low, high)
    ds, value = (ds_low, lowest) if -lowest >= -negated else (ds_high, -negated)
    if abs(value) <= MAX_COORDINATE:
        return
    raise ValueError(
        f"{record()} reaches {value:.6g} m at s = {s0 + ds:.6g} m: a lateral offset must stay "
        f"within [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] m ({WHERE_FLOATS})"
    )


def border_jump(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float:
    """Largest difference [m] of the inner and outer borders ``a``, ``b`` (inf if unknown)."""
    if a is None or b is None:
        return math.inf
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def centre_gap(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float:
    """Distance [m] between the centres of the borders ``a``, ``b`` (inf if unknown)."""
    return math.inf if a is None or b is None else 0.5 * abs(sum(a) - sum(b))


def metres(value: float) -> str:
    """A length with 3 decimals, in mm below 1 cm."""
    return f"{value:.3f} m" if abs(value) >= 0.01 else f"{value * 1e3:.3f} mm"


class RoadChecks:
    """The reading checks of :class:`~utpp.roads.opendrive.road.Road` (a base of it)."""

    id: str
    length: float
    geometries: tuple[GeometryRecord, ...]
    lane_offsets: tuple[LaneOffset, ...]
    lane_sections: tuple[LaneSection, ...]
    _section_starts: FloatArray
    _offset_coefs: FloatArray
    _discontinuities: tuple[Discontinuity, ...]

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

                    def record(j: int = j, lane: Lane = lane, k: int = k, w: LaneWidth = w) -> str:
                        return (
                            f"laneSection[{j}] lane {lane.id}: width[{k}] (sOffset = "
                            f"{w.s_offset!r}, a = {w.a!r}, b = {w.b!r}, c = {w.c!r}, d = {w.d!r})"
                        )

                    _check_reach(record, (w.a, w.b, w.c, w.d), section.s + w.s_offset, low, high)
                    ds, width = cubic_minimum(w.a, w.b, w.c, w.d, low, high)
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

    def _check_offsets(self) -> None:
        """Every laneOffset record within ``MAX_COORDINATE`` on the stations it covers (from
        its ``s`` to the next record's, or the road's end)."""
        for k, o in enumerate(self.lane_offsets):
            end = self.length if k + 1 == len(self.lane_offsets) else self.lane_offsets[k + 1].s

            def record(k: int = k, o: LaneOffset = o) -> str:
                return (
                    f"laneOffset[{k}] (s = {o.s!r}, a = {o.a!r}, b = {o.b!r}, c = {o.c!r}, "
                    f"d = {o.d!r})"
                )

            _check_reach(record, (o.a, o.b, o.c, o.d), o.s, 0.0, max(end - o.s, 0.0))

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """The jumps of this road's geometry beyond the tolerances, in increasing ``s``.

        See the package docstring ("Discontinuities"): planView gaps over
        :data:`JOIN_TOLERANCE` and kinks over :data:`KINK_TOLERANCE_DEG`, laneOffset jumps
        over :data:`JOIN_TOLERANCE` (except at lane-section starts) and lane-border jumps over
        :data:`JOIN_TOLERANCE` between lanes linked across lane sections.
        """
        return self._discontinuities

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
            if gap <= JOIN_TOLERANCE and kink <= KINK_TOLERANCE_DEG:
                continue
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
                before = float(cubic_terms(coef, np.asarray(record.s - previous.s))[0])
                where = f"between laneOffset records {k - 1} and {k}"
            jump = abs(record.a - before)
            at_section = np.any(np.abs(self._section_starts - record.s) <= _SAME_STATION)
            if jump > JOIN_TOLERANCE and not at_section:
                found.append(Discontinuity(self.id, record.s, "laneOffset jump", jump, where))
        return found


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
