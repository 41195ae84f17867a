"""``utpp roads``: an entry point of :data:`utpp.cli.COMMANDS` (``utpp plot-road`` is
:mod:`utpp.cli.road_figure`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Final

import utpp
from utpp.errors import ConfigError, MapError
from utpp.sim.inputs import file_problem
from utpp.viz import roads as roadtools

__all__ = ["LISTINGS", "check_map", "roads"]

LISTINGS: Final[dict[str, str]] = {
    ".xml": "utpp.roads.listing:map_roads_command",  # CommonRoad
    ".osm": "utpp.roads.listing:map_roads_command",  # Lanelet2
}
"""The listing of a map that is not OpenDRIVE, by file suffix: an entry point
(:func:`utpp.load_entry`), imported only for such a map, for the CommonRoad and Lanelet2
readers import numba, and an OpenDRIVE listing needs neither (its memory is then that of the
reader and the file)."""


def roads(args: argparse.Namespace) -> int:
    """Run ``utpp roads FILE``: the roads of a map, or one lane described or as CSV samples."""
    check_map(args.file)
    if args.origin is not None and args.file.suffix.lower() != ".osm":
        raise ConfigError(f"--origin is for Lanelet2 maps (.osm), not {args.file.name}")
    listing = LISTINGS.get(args.file.suffix.lower())
    if listing is not None:
        try:
            step = roadtools.parse_step(args.step)
            text = utpp.load_entry(listing)(args.file, args.road, step, args.csv, args.origin)
        except ValueError as exc:  # a refused --origin or map file
            raise ConfigError(str(exc)) from None
    else:
        text = roadtools.roads_command(
            args.file,
            args.road,
            args.lane,
            args.step,
            csv=args.csv,
            strict=args.strict,
            reference_line=args.reference_line,
        )
    sys.stdout.write(text)
    return 0


def check_map(path: Path) -> None:
    """Refuse a map path that is not a regular file before any reader opens it (a folder, a
    named pipe that would wait for a writer, a device such as /dev/zero that never ends)."""
    problem = file_problem(path)
    if problem is not None:
        raise MapError(f"{path}: {problem}")
