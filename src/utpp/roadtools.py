"""Logic of ``utpp roads`` and ``utpp plot-road``: road listings, lane CSV, lane figures.

The functions turn an :class:`~utpp.roads.opendrive.OpenDriveNetwork` into text (one line per
road, a short description of one lane, the CSV of a sampled lane centre line) and write the
two-panel figure of :func:`utpp.plotting.road_lanes_figure` atomically. Every problem with the
user's arguments (a missing file, road or lane, a bad step or output path) raises
:class:`RoadToolError` with a one-line message naming the value and what exists instead;
problems inside the file raise :class:`~utpp.roads.opendrive.OpenDriveError` (from the reader).

Lane ids follow ASAM OpenDRIVE (> 0 left, < 0 right of the centre lane); lane 0 denotes the
reference line itself (``t = 0``), as in :meth:`~utpp.roads.opendrive.Road.lane_center`, and
is available on every road. Any other lane must exist in every lane section of its road,
because its centre line is sampled from ``s = 0`` to the road length.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Final

import numpy as np

from utpp.roads.opendrive import OpenDriveNetwork, Road, SampledLane, read_opendrive

__all__ = [
    "DEFAULT_STEP",
    "RECORD_KINDS",
    "RoadToolError",
    "check_lane",
    "default_plot_lanes",
    "find_road",
    "lane_csv",
    "lane_description",
    "lane_ids_on_road",
    "lane_type",
    "parse_lane_id",
    "parse_step",
    "plot_road_command",
    "read_network",
    "road_line",
    "road_listing",
    "roads_command",
    "sample_lane",
    "write_road_figure",
]

RECORD_KINDS: Final[tuple[str, ...]] = ("line", "arc", "spiral", "poly3", "paramPoly3")
"""planView geometry record types, in the order the listing counts them."""

DEFAULT_STEP: Final[float] = 0.5
"""Default station spacing of a sampled centre line [m]."""

CSV_COLUMNS: Final[tuple[str, ...]] = ("s", "x", "y", "heading", "curvature")


class RoadToolError(ValueError):
    """An argument of a road command names something that does not exist or is invalid."""


# -- arguments ------------------------------------------------------------------------------


def read_network(path: str | os.PathLike[str]) -> OpenDriveNetwork:
    """Read an OpenDRIVE file; an unreadable path raises :class:`RoadToolError`.

    Raises
    ------
    RoadToolError
        If the file does not exist or cannot be read.
    OpenDriveError
        If the file is not a readable OpenDRIVE document.
    """
    path = Path(path)
    try:
        return read_opendrive(path)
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
    """Lane ids present in every lane section, leftmost first; always includes 0."""
    common = set.intersection(*(set(section.lane_ids) for section in road.lane_sections))
    return tuple(sorted(common | {0}, reverse=True))


def _available(road: Road) -> str:
    """The lane ids a command accepts on ``road``, for error messages."""
    ids = ", ".join(str(i) for i in lane_ids_on_road(road))
    if not _sections_differ(road):
        return f"lane ids: {ids}"
    sections = "; ".join(
        f"laneSection[{j}] at s = {section.s:g} m: {', '.join(map(str, section.lane_ids))}"
        for j, section in enumerate(road.lane_sections)
    )
    return f"lane ids on the whole road: {ids} ({sections})"


def check_lane(road: Road, lane_id: int) -> int:
    """``lane_id`` if it exists in every lane section of ``road`` (0 always does)."""
    if lane_id == 0:
        return 0
    missing = [j for j, section in enumerate(road.lane_sections) if section.lane(lane_id) is None]
    if missing:
        where = "" if len(road.lane_sections) == 1 else f" in laneSection{missing}"
        raise RoadToolError(f"road {road.id}: no lane {lane_id}{where}; {_available(road)}")
    return lane_id


def sample_lane(road: Road, lane_id: int, step: float) -> SampledLane:
    """The centre line of a checked lane every ``step`` metres, ending at the road length."""
    check_lane(road, lane_id)
    try:
        return road.sample_lane(lane_id, step)
    except ValueError as exc:  # no width records, past the centre of curvature, too many samples
        message = str(exc)
        prefix = "" if message.startswith(f"road {road.id}") else f"road {road.id}: "
        raise RoadToolError(prefix + message) from None


def lane_type(road: Road, lane_id: int) -> str:
    """The lane's type(s) over its lane sections (``driving``, ``driving/border``, ...)."""
    if lane_id == 0:
        return "reference line"
    types: list[str] = []
    for section in road.lane_sections:
        lane = section.lane(lane_id)
        if lane is not None and lane.type not in types:
            types.append(lane.type)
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


# -- one lane -------------------------------------------------------------------------------


def lane_csv(lane: SampledLane) -> str:
    """CSV text ``s,x,y,heading,curvature`` [m, m, m, rad, 1/m], header first, 17 digits.

    ``%.17g`` round-trips every float64 exactly, so ``float()`` of a cell gives back the
    sampled value. Lines end with ``\\n``.
    """
    columns = np.column_stack([lane.s, lane.x, lane.y, lane.heading, lane.curvature])
    rows = (",".join(f"{value:.17g}" for value in row) for row in columns.tolist())
    return ",".join(CSV_COLUMNS) + "\n" + "".join(row + "\n" for row in rows)


def _radius(curvature: float) -> str:
    return "inf" if curvature == 0.0 else f"{1.0 / abs(curvature):.6g} m"


def lane_description(road: Road, lane: SampledLane, file: str = "") -> str:
    """A few lines on a sampled lane: stations, length, lateral offset, ends, curvature."""
    s, x, y = lane.s, lane.x, lane.y
    kappa = lane.curvature
    step = float(s[1] - s[0]) if s.size > 1 else road.length
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    t = road.lane_lateral_offset(s, lane.lane_id)
    sharpest = int(np.argmax(np.abs(kappa)))
    source = f" ({file})" if file else ""
    return "\n".join(
        [
            f"road {road.id} {road.name!r}{source}, lane {lane.lane_id} "
            f"({lane_type(road, lane.lane_id)}): {len(lane)} samples every {step:g} m",
            f"  stations s      0 to {road.length:.6g} m (road length)",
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
) -> str:
    """The text ``utpp roads`` prints.

    Without ``road_id`` the listing of every road (``lane_id`` and ``csv`` need a road);
    with it the description of lane ``lane_id`` (default 0, the reference line), or its
    sampled centre line as CSV if ``csv``.
    """
    step_value = parse_step(step)
    lane_value = None if lane_id is None else parse_lane_id(lane_id)
    network = read_network(path)
    if road_id is None:
        if lane_value is not None or csv:
            flag = "--csv" if csv else "--lane"
            raise RoadToolError(f"{flag} needs --road ID; road ids: {', '.join(network.road_ids)}")
        return road_listing(network)
    road = find_road(network, road_id)
    with _naming(network):
        lane = sample_lane(road, 0 if lane_value is None else lane_value, step_value)
    if csv:
        return lane_csv(lane)
    return lane_description(road, lane, network.path.name) + "\n"


@contextlib.contextmanager
def _naming(network: OpenDriveNetwork) -> Iterator[None]:
    """Prefix ``road ...`` errors with the file name, as the reader's messages are."""
    try:
        yield
    except RoadToolError as exc:
        message = str(exc)
        if message.startswith("road "):
            raise RoadToolError(f"{network.path.name}: {message}") from None
        raise


# -- figure ---------------------------------------------------------------------------------


def default_plot_lanes(road: Road) -> list[int]:
    """The reference line and the driving lanes of the first lane section (on the whole road)."""
    whole = set(lane_ids_on_road(road))
    driving = [
        lane.id
        for lane in road.lane_sections[0].lanes
        if lane.type == "driving" and lane.id != 0 and lane.id in whole
    ]
    return [0, *driving]


def _check_figure_path(out: Path) -> None:
    """Errors that are known before anything is computed (the format is checked on saving)."""
    if not out.suffix:
        raise RoadToolError(f"--out {out}: needs a figure file extension such as .png")
    if out.is_dir():
        raise RoadToolError(f"--out {out}: is a folder, not a figure file")
    existing = next(parent for parent in (*out.parents, Path(".")) if parent.exists())
    if not existing.is_dir():
        raise RoadToolError(f"--out {out}: {existing} is not a folder")


def write_road_figure(
    road: Road,
    lane_ids: Sequence[int] | None,
    out: str | os.PathLike[str],
    step: float = DEFAULT_STEP,
    *,
    title: str = "",
) -> Path:
    """Write :func:`utpp.plotting.road_lanes_figure` of the road's lanes to ``out``.

    The reference line is always drawn; ``lane_ids`` adds lane centre lines (``None``: the
    driving lanes of :func:`default_plot_lanes`). Every lane is checked and sampled before
    anything is written; the figure is saved to a temporary file in the target folder and
    moved over ``out`` with :func:`os.replace`, so ``out`` is either the complete new figure
    or unchanged (and no temporary file is left). Missing parent folders are created.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    RoadToolError
        For a lane that does not exist on the whole road, an output path without an
        extension or with one matplotlib cannot write, or a file that cannot be written.
        Nothing is created (no folder either) when a check fails.
    """
    out = Path(out)
    _check_figure_path(out)
    requested = default_plot_lanes(road) if lane_ids is None else [0, *lane_ids]
    ids = list(dict.fromkeys(requested))  # unique, in order
    lanes = [sample_lane(road, lane_id, step) for lane_id in ids]
    labels = [f"lane {lane_id} ({lane_type(road, lane_id)})" for lane_id in ids]

    from utpp.plotting import road_lanes_figure, save_figure

    fig = road_lanes_figure(lanes, labels, title=title or f"road {road.id} {road.name}".strip())
    formats = fig.canvas.get_supported_filetypes()
    if out.suffix.lower().lstrip(".") not in formats:
        raise RoadToolError(
            f"--out {out}: cannot write {out.suffix!r} figures; "
            f"formats: {', '.join('.' + name for name in sorted(formats))}"
        )
    temp = out.with_name(f".{out.stem}.{secrets.token_hex(6)}.tmp{out.suffix}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        save_figure(fig, str(temp))
        os.replace(temp, out)
    except OSError as exc:
        raise RoadToolError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            temp.unlink()
    return out


def plot_road_command(
    path: str | os.PathLike[str],
    road_id: str,
    lane_ids: Sequence[str | int] | None,
    out: str | os.PathLike[str],
    step: str | float = DEFAULT_STEP,
) -> Path:
    """What ``utpp plot-road`` does: check every argument, then write the figure."""
    step_value = parse_step(step)
    lanes = None if not lane_ids else [parse_lane_id(lane_id) for lane_id in lane_ids]
    _check_figure_path(Path(out))
    network = read_network(path)
    road = find_road(network, road_id)
    title = f"{network.path.name}: road {road.id} {road.name}".strip()
    with _naming(network):
        return write_road_figure(road, lanes, out, step_value, title=title)
