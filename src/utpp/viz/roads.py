"""Logic of ``utpp roads``: road listings, lane descriptions and lane CSV of OpenDRIVE maps.

The functions turn an :class:`~utpp.roads.opendrive.OpenDriveNetwork` into text (one line per
road, a short description of one lane, the CSV of a sampled lane centre line); the lane
figure of ``utpp plot-road`` is :mod:`utpp.viz.road_figure`, which alone imports matplotlib.
Every problem with the user's arguments (a missing file, road or lane, a bad step or output
path) raises :class:`RoadToolError` with a one-line message naming the value and what exists
instead; problems inside the file raise :class:`~utpp.roads.opendrive.OpenDriveError`
(from the reader).

Lane ids follow ASAM OpenDRIVE (> 0 left, < 0 right of the centre lane); lane 0 is the centre
lane, the reference line shifted by the laneOffset, as in
:meth:`~utpp.roads.opendrive.Road.lane_center`, and is available on every road. The reference
line itself (``t = 0``) is :data:`~utpp.roads.opendrive.REFERENCE_LINE` (``--reference-line``
on the command line). A lane id names the lane in the first lane section (at
``s = 0``); the lane is then followed by its ``<link>`` successors across the lane sections
(:meth:`~utpp.roads.opendrive.Road.lane_chain`), so its id may change from section to
section (the CSV's ``lane_id`` column gives it per row). Where the lane ends before the road
does (no successor), its samples stop there and a ``note:`` line on stderr says so.

Discontinuities of the file (planView gaps and kinks, laneOffset and lane-border jumps beyond
the tolerances of :mod:`utpp.roads.opendrive`) are written to stderr as one ``warning:`` line
each; with ``strict`` the file is refused instead (:class:`~utpp.roads.opendrive.OpenDriveError`).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Final

import numpy as np

from utpp.errors import MapError
from utpp.roads.opendrive import (
    REFERENCE_LINE,
    LaneChain,
    OpenDriveError,
    OpenDriveNetwork,
    Road,
    SampledLane,
    read_opendrive,
    report_discontinuities,
    stream_roads,
)

__all__ = [
    "DEFAULT_STEP",
    "RECORD_KINDS",
    "RoadToolError",
    "check_lane",
    "find_road",
    "lane_chain",
    "lane_csv",
    "lane_description",
    "lane_end_notes",
    "lane_ids_on_road",
    "lane_type",
    "naming_errors",
    "parse_lane_id",
    "parse_step",
    "print_lane_notes",
    "read_network",
    "road_line",
    "road_listing",
    "roads_command",
    "sample_lane",
    "stream_listing",
]

RECORD_KINDS: Final[tuple[str, ...]] = ("line", "arc", "spiral", "poly3", "paramPoly3")
"""planView geometry record types, in the order the listing counts them."""

DEFAULT_STEP: Final[float] = 0.5
"""Default station spacing of a sampled centre line [m]."""

CSV_COLUMNS: Final[tuple[str, ...]] = ("s", "x", "y", "heading", "curvature", "lane_id")


class RoadToolError(MapError):
    """An argument of a road command names something that does not exist or is invalid."""


# -- arguments ------------------------------------------------------------------------------


def read_network(path: str | os.PathLike[str], *, strict: bool = False) -> OpenDriveNetwork:
    """Read an OpenDRIVE file; an unreadable path raises :class:`RoadToolError`.

    Each discontinuity of the file is written to stderr as one line ``warning: FILE: road ID,
    s = S m: ...`` (:func:`~utpp.roads.opendrive.report_discontinuities`).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.
    strict : bool
        Refuse a file with discontinuities: planView gaps over 1 mm or kinks over 0.5 deg,
        laneOffset jumps over 1 mm (except at lane-section starts), lane-border jumps over
        1 mm between linked lanes (see :func:`~utpp.roads.opendrive.read_opendrive`).

    Raises
    ------
    RoadToolError
        If the file does not exist or cannot be read.
    OpenDriveError
        If the file is not a readable OpenDRIVE document, or with ``strict`` has a
        discontinuity.
    """
    path = Path(path)
    with _file_errors(path):
        network = read_opendrive(path, strict=strict, warn=False)
    report_discontinuities(network)
    return network


@contextlib.contextmanager
def _file_errors(path: Path) -> Iterator[None]:
    """Turn a file that cannot be read into :class:`RoadToolError`."""
    try:
        yield
    except FileNotFoundError:
        raise RoadToolError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RoadToolError(f"{path}: is a folder, not an OpenDRIVE file") from None
    except OSError as exc:
        raise RoadToolError(f"{path}: cannot read: {exc.strerror or exc}") from None


def find_road(network: OpenDriveNetwork, road_id: str) -> Road:
    """The road ``road_id`` of ``network``; otherwise an error listing the road ids."""
    if road_id not in network:
        raise RoadToolError(
            f"{network.path.name}: no road {road_id!r}; road ids: {', '.join(network.road_ids)}"
        )
    return network.road(road_id)


def parse_step(step: str | float) -> float:
    """A station spacing [m]: a finite number > 0."""
    try:
        value = float(step)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise RoadToolError(f"--step {step}: must be a finite number > 0 (metres)")
    return value


def parse_lane_id(lane_id: str | int) -> int:
    """A lane id: an integer (``"-1"``, ``"0"``, ``"2"``)."""
    if isinstance(lane_id, int) and not isinstance(lane_id, bool):
        return lane_id
    try:
        return int(str(lane_id).strip())
    except ValueError:
        raise RoadToolError(f"--lane {lane_id}: must be an integer lane id") from None


def lane_ids_on_road(road: Road) -> tuple[int, ...]:
    """Lane ids a command accepts: those of the first lane section (at ``s = 0``), leftmost
    first; always includes 0."""
    return tuple(sorted(set(road.lane_sections[0].lane_ids) | {0}, reverse=True))


def _available(road: Road) -> str:
    """The lane ids a command accepts on ``road``, for error messages."""
    ids = ", ".join(str(i) for i in lane_ids_on_road(road))
    if not _sections_differ(road):
        return f"lane ids: {ids}"
    sections = "; ".join(
        f"laneSection[{j}] at s = {section.s:g} m: {', '.join(map(str, section.lane_ids))}"
        for j, section in enumerate(road.lane_sections)
    )
    return f"lane ids at s = 0: {ids} ({sections})"


def check_lane(road: Road, lane_id: int) -> int:
    """``lane_id`` if the first lane section of ``road`` has it (0 always does)."""
    if lane_id != 0 and road.lane_sections[0].lane(lane_id) is None:
        where = "" if len(road.lane_sections) == 1 else " at s = 0 (laneSection[0])"
        raise RoadToolError(f"road {road.id}: no lane {lane_id}{where}; {_available(road)}")
    return lane_id


def lane_chain(road: Road, lane_id: int | str) -> LaneChain:
    """The checked lane ``lane_id`` at ``s = 0``, followed by its links to where it ends
    (:data:`~utpp.roads.opendrive.REFERENCE_LINE`: the reference line)."""
    if lane_id == REFERENCE_LINE:
        return road.lane_chain(REFERENCE_LINE)
    if not isinstance(lane_id, int):
        raise RoadToolError(f"lane {lane_id!r}: a lane id is an int, or the reference line")
    check_lane(road, lane_id)
    return road.lane_chain(lane_id, 0.0)


def sample_lane(road: Road, lane_id: int | str, step: float) -> SampledLane:
    """The centre line of a checked lane every ``step`` metres, along its links, from
    ``s = 0`` to where the lane ends (the road length if it does not end earlier)."""
    chain = lane_chain(road, lane_id)
    try:
        return road.sample_lane(chain, step)
    except ValueError as exc:  # no width records, past the centre of curvature, too many samples
        message = str(exc)
        prefix = "" if message.startswith(f"road {road.id}") else f"road {road.id}: "
        raise RoadToolError(prefix + message) from None


def lane_end_notes(road: Road, chain: LaneChain) -> list[str]:
    """One line (without ``note:``) for each end of the chain that is not an end of the road,
    e.g. ``road 1: lane 1 ends at s = 175 m of 500 m: laneSection[1] lane 1 has no successor
    in laneSection[2]``."""
    notes = []
    (first, first_id), (last, last_id) = chain.sections[0], chain.sections[-1]
    name = f"road {road.id}: lane {chain.sections[0][1]}"
    if chain.s_start > 0.0:
        why = (
            "the lane offset jumps there (the centre lane has no links)"
            if first_id == 0
            else f"laneSection[{first}] lane {first_id} has no predecessor in "
            f"laneSection[{first - 1}]"
        )
        notes.append(f"{name} begins at s = {chain.s_start:g} m: {why}")
    if chain.s_end < road.length:
        why = (
            "the lane offset jumps there (the centre lane has no links)"
            if last_id == 0
            else f"laneSection[{last}] lane {last_id} has no successor in laneSection[{last + 1}]"
        )
        notes.append(f"{name} ends at s = {chain.s_end:g} m of {road.length:g} m: {why}")
    return notes


def print_lane_notes(road: Road, chain: LaneChain, file: str) -> None:
    """Write a ``note:`` line to stderr for each place where the lane ends early."""
    for note in lane_end_notes(road, chain):
        sys.stderr.write(f"note: {file}: {note}; the samples stop there\n")


def lane_type(road: Road, lane: int | str | LaneChain) -> str:
    """The lane's type(s) over its lane sections (``driving``, ``driving/border``, ...): of
    a chain's lane in each of its sections, or of the lanes with an ``int`` id;
    ``centre lane`` for lane 0 and ``reference line`` for the reference line."""
    if lane == REFERENCE_LINE or (isinstance(lane, LaneChain) and lane.reference):
        return "reference line"
    if lane == 0 or (isinstance(lane, LaneChain) and not any(lane.lane_ids)):
        return "centre lane"
    if isinstance(lane, LaneChain):
        found = [road.lane_sections[j].lane(i) for j, i in lane.sections]
    else:  # an int id: REFERENCE_LINE (the one str) returned above
        found = [section.lane(int(lane)) for section in road.lane_sections]
    types: list[str] = []
    for item in found:
        if item is not None and item.type not in types:
            types.append(item.type)
    return "/".join(types)


# -- listing --------------------------------------------------------------------------------


def _sections_differ(road: Road) -> bool:
    first = _lanes_text(road.lane_sections[0].lanes)
    return any(_lanes_text(section.lanes) != first for section in road.lane_sections[1:])


def _lanes_text(lanes: Iterable) -> str:
    return ", ".join(f"{lane.id} {lane.type}" for lane in lanes) or "none"


def road_line(road: Road) -> str:
    """One line: id, name, length, record counts by type, lane ids with types, junction.

    Lanes are listed leftmost first as ``id type``; when the lane sections differ, once per
    section as ``s=S: ...`` separated by `` | ``.
    """
    counts = {kind: 0 for kind in RECORD_KINDS}
    for record in road.geometries:
        counts[record.kind] += 1
    records = ", ".join(f"{kind} {n}" for kind, n in counts.items())
    if _sections_differ(road):
        lanes = " | ".join(
            f"s={section.s:g}: {_lanes_text(section.lanes)}" for section in road.lane_sections
        )
    else:
        lanes = _lanes_text(road.lane_sections[0].lanes)
    return (
        f"road {road.id} {road.name!r}: length {road.length:.3f} m; "
        f"records: {records}; lanes: {lanes}; junction {road.junction}"
    )


def road_listing(network: OpenDriveNetwork) -> str:
    """:func:`road_line` of every road in file order, one per line (newline-terminated)."""
    return "".join(road_line(road) + "\n" for road in network.roads)


def stream_listing(path: str | os.PathLike[str], *, strict: bool = False) -> str:
    """:func:`road_listing` of the file ``path``, read one road at a time.

    The same text, warnings and errors as ``road_listing(read_network(path, strict=strict))``
    (each discontinuity written to stderr as a ``warning:`` line, ``strict`` refusing the file),
    but each road is parsed, checked, listed and dropped in turn
    (:func:`~utpp.roads.opendrive.stream_roads`), so a big map is never held in memory.
    """
    path = Path(path)
    lines: list[str] = []
    found: list[str] = []
    with _file_errors(path):
        for road in stream_roads(path):
            lines.append(road_line(road) + "\n")
            found.extend(f"{path.name}: {d}" for d in road.discontinuities)
    if strict and found:
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise OpenDriveError(f"{found[0]}{more}; refused by strict mode")
    for line in found:
        sys.stderr.write(f"warning: {line}\n")
    return "".join(lines)


# -- one lane -------------------------------------------------------------------------------


def lane_csv(lane: SampledLane) -> str:
    """CSV text ``s,x,y,heading,curvature,lane_id`` [m, m, m, rad, 1/m, -], header first.

    ``s`` is the road's reference-line station; ``lane_id`` is the lane's id in the lane
    section of that row (it changes where the lane is renumbered). Floats have 17
    significant digits: ``%.17g`` round-trips every float64 exactly, so ``float()`` of a cell
    gives back the sampled value. Lines end with ``\\n``.
    """
    columns = np.column_stack([lane.s, lane.x, lane.y, lane.heading, lane.curvature])
    ids = lane.lane_ids
    assert ids is not None  # SampledLane fills it in when built
    rows = (
        ",".join(f"{value:.17g}" for value in row) + f",{lane_id}"
        for row, lane_id in zip(columns.tolist(), ids.tolist(), strict=True)
    )
    return ",".join(CSV_COLUMNS) + "\n" + "".join(row + "\n" for row in rows)


def _radius(curvature: float) -> str:
    return "inf" if curvature == 0.0 else f"{1.0 / abs(curvature):.6g} m"


def lane_description(
    road: Road, lane: SampledLane, file: str = "", chain: LaneChain | None = None
) -> str:
    """A few lines on a sampled lane: stations, lane ids, length, lateral offset, ends,
    curvature. ``chain`` is the lane's chain (by default the one starting at ``lane.s[0]``)."""
    s, x, y = lane.s, lane.x, lane.y
    if chain is None:
        chain = road.lane_chain(lane.lane_id, float(s[0]))
    kappa = lane.curvature
    step = float(s[1] - s[0]) if s.size > 1 else chain.length
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    t = road.lane_lateral_offset(s, chain)
    sharpest = int(np.argmax(np.abs(kappa)))
    source = f" ({file})" if file else ""
    whole = chain.s_start == 0.0 and chain.s_end == road.length
    span = "road length" if whole else f"the lane's chain; the road is {road.length:.6g} m"
    what = (
        "reference line" if chain.reference else f"lane {lane.lane_id} ({lane_type(road, chain)})"
    )
    lines = [
        f"road {road.id} {road.name!r}{source}, {what}: {len(lane)} samples every {step:g} m",
        f"  stations s      {chain.s_start:.6g} to {chain.s_end:.6g} m ({span})",
    ]
    if len(set(chain.lane_ids)) > 1:
        runs: list[list[int]] = []  # [lane id, first section, last section]
        for j, i in chain.sections:
            if runs and runs[-1][0] == i:
                runs[-1][2] = j
            else:
                runs.append([i, j, j])
        ids = ", ".join(
            f"{i} in laneSection[{a}]" if a == b else f"{i} in laneSection[{a}..{b}]"
            for i, a, b in runs
        )
        lines.append(f"  lane ids        {ids} (by lane links)")
    return "\n".join(
        [
            *lines,
            f"  length          {length:.6g} m along the centre line (polyline of the samples)",
            f"  lateral t       {t.min():.6g} to {t.max():.6g} m from the reference line",
            f"  start           x = {x[0]:.6f} m, y = {y[0]:.6f} m, "
            f"heading = {lane.heading[0]:.6f} rad",
            f"  end             x = {x[-1]:.6f} m, y = {y[-1]:.6f} m, "
            f"heading = {lane.heading[-1]:.6f} rad",
            f"  curvature       {kappa.min():.6g} to {kappa.max():.6g} 1/m "
            f"(smallest radius {_radius(float(kappa[sharpest]))} at s = {s[sharpest]:.6g} m)",
            f"  heading change  {lane.heading[-1] - lane.heading[0]:.6g} rad",
        ]
    )


def roads_command(
    path: str | os.PathLike[str],
    road_id: str | None = None,
    lane_id: str | int | None = None,
    step: str | float = DEFAULT_STEP,
    *,
    csv: bool = False,
    strict: bool = False,
    reference_line: bool = False,
) -> str:
    """The text ``utpp roads`` prints.

    Without ``road_id`` the listing of every road (``lane_id``, ``csv`` and
    ``reference_line`` need a road); with it the description of lane ``lane_id`` at ``s = 0``
    (default 0, the centre lane) followed by its links, or with ``reference_line`` of the
    reference line itself (``t = 0``), or its sampled centre line as CSV if ``csv`` (the
    reference line's ``lane_id`` column holds 0). Discontinuities of the file and the early
    end of the lane are written to stderr (``warning:``, ``note:``); ``strict`` refuses a
    file with discontinuities (:func:`read_network`).
    """
    step_value = parse_step(step)
    lane_value = None if lane_id is None else parse_lane_id(lane_id)
    if reference_line and lane_value is not None:
        raise RoadToolError(
            f"--reference-line and --lane {lane_id}: give one of them (lane 0 is the centre "
            "lane, the reference line shifted by the laneOffset)"
        )
    if road_id is None and lane_value is None and not (csv or reference_line):
        return stream_listing(path, strict=strict)
    network = read_network(path, strict=strict)
    if road_id is None:
        if lane_value is not None or csv or reference_line:
            flag = "--csv" if csv else "--lane" if lane_value is not None else "--reference-line"
            raise RoadToolError(f"{flag} needs --road ID; road ids: {', '.join(network.road_ids)}")
        return road_listing(network)
    road = find_road(network, road_id)
    name: int | str = REFERENCE_LINE if reference_line else lane_value or 0
    with naming_errors(network):
        chain = lane_chain(road, name)
        lane = sample_lane(road, name, step_value)
    print_lane_notes(road, chain, network.path.name)
    if csv:
        return lane_csv(lane)
    return lane_description(road, lane, network.path.name, chain) + "\n"


@contextlib.contextmanager
def naming_errors(network: OpenDriveNetwork) -> Iterator[None]:
    """Prefix ``road ...`` errors with the file name, as the reader's messages are."""
    try:
        yield
    except RoadToolError as exc:
        message = str(exc)
        if message.startswith("road "):
            raise RoadToolError(f"{network.path.name}: {message}") from None
        raise
