"""Logic of ``utpp plot-road``: the figure of a road's lane centre lines, written atomically.

The lanes are checked and sampled with :mod:`utpp.viz.roads` (the same rules and messages as
``utpp roads``: :class:`~utpp.viz.roads.RoadToolError` for the user's arguments) and drawn
with :func:`utpp.viz.plotting.road_lanes_figure`. This module imports matplotlib; a listing
does not.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Sequence
from pathlib import Path

from utpp.roads.opendrive import REFERENCE_LINE, Road
from utpp.viz import plotting
from utpp.viz.roads import (
    DEFAULT_STEP,
    RoadToolError,
    find_road,
    lane_chain,
    lane_ids_on_road,
    lane_type,
    naming_errors,
    parse_lane_id,
    parse_step,
    print_lane_notes,
    read_network,
    sample_lane,
)

__all__ = ["default_plot_lanes", "plot_road_command", "write_road_figure"]


def default_plot_lanes(road: Road) -> list[int]:
    """The centre lane 0 and the driving lanes of the first lane section."""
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
    reference_line: bool = False,
) -> Path:
    """Write :func:`utpp.viz.plotting.road_lanes_figure` of the road's lanes to ``out``.

    The centre lane 0 is always drawn; ``lane_ids`` adds lane centre lines (``None``: the
    driving lanes of :func:`default_plot_lanes`) and ``reference_line`` the reference line
    itself (``t = 0``, black and dashed). Every lane is checked and sampled before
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
    ids: list[int | str] = [
        *([REFERENCE_LINE] if reference_line else []),
        *dict.fromkeys(requested),  # unique, in order
    ]
    chains = [lane_chain(road, lane_id) for lane_id in ids]
    lanes = [sample_lane(road, lane_id, step) for lane_id in ids]
    labels = [
        "reference line" if chain.reference else f"lane {lane_id} ({lane_type(road, chain)})"
        for lane_id, chain in zip(ids, chains, strict=True)
    ]

    fig = plotting.road_lanes_figure(
        lanes, labels, title=title or f"road {road.id} {road.name}".strip()
    )
    if reference_line:  # black like lane 0 (both have lane_id 0): dashed, legends redrawn
        for axes in fig.axes:
            for line in axes.get_lines():
                if line.get_label() == "reference line":
                    line.set_linestyle("--")
            if axes.get_legend() is not None:
                axes.legend(fontsize=7, loc="best")
    formats = fig.canvas.get_supported_filetypes()
    if out.suffix.lower().lstrip(".") not in formats:
        raise RoadToolError(
            f"--out {out}: cannot write {out.suffix!r} figures; "
            f"formats: {', '.join('.' + name for name in sorted(formats))}"
        )
    temp = out.with_name(f".{out.stem}.{secrets.token_hex(6)}.tmp{out.suffix}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        plotting.save_figure(fig, str(temp))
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
    *,
    strict: bool = False,
    reference_line: bool = False,
) -> Path:
    """What ``utpp plot-road`` does: check every argument, then write the figure.

    Lanes are named at ``s = 0`` and followed by their links; a lane that ends early gets a
    ``note:`` line on stderr, and ``strict`` refuses a file with discontinuities
    (:func:`read_network`). The centre lane 0 is always drawn, the reference line itself with
    ``reference_line``.
    """
    step_value = parse_step(step)
    lanes = None if not lane_ids else [parse_lane_id(lane_id) for lane_id in lane_ids]
    _check_figure_path(Path(out))
    network = read_network(path, strict=strict)
    road = find_road(network, road_id)
    title = f"{network.path.name}: road {road.id} {road.name}".strip()
    with naming_errors(network):
        written = write_road_figure(
            road, lanes, out, step_value, title=title, reference_line=reference_line
        )
    requested = default_plot_lanes(road) if lanes is None else [0, *lanes]
    for lane_id in dict.fromkeys(requested):
        print_lane_notes(road, road.lane_chain(lane_id, 0.0), network.path.name)
    return written
