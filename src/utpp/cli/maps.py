"""``utpp roads`` and ``utpp plot-road``: entry points of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from utpp.errors import ConfigError, MapError
from utpp.sim.inputs import file_problem
from utpp.sim.output import check_output
from utpp.viz import roads as roadtools

__all__ = ["plot_road", "roads"]


def roads(args: argparse.Namespace) -> int:
    """Run ``utpp roads FILE``: the roads of a map, or one lane described or as CSV samples."""
    _check_map(args.file)
    if args.origin is not None and args.file.suffix.lower() != ".osm":
        raise ConfigError(f"--origin is for Lanelet2 maps (.osm), not {args.file.name}")
    if args.file.suffix.lower() in (".xml", ".osm"):  # CommonRoad, Lanelet2
        # imported here: the CommonRoad and Lanelet2 readers import numba, and an OpenDRIVE
        # listing needs neither (its memory is then that of the reader and the file)
        from utpp.roads import listing

        try:
            step = roadtools.parse_step(args.step)
            text = listing.map_roads_command(args.file, args.road, step, args.csv, args.origin)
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


def plot_road(args: argparse.Namespace) -> int:
    """Run ``utpp plot-road FILE --road ID --out FIGURE``: a road's lane centre lines."""
    check_output(args.out, kind="file")  # before the file is read
    _check_map(args.file)
    out = roadtools.plot_road_command(
        args.file,
        args.road,
        args.lane,
        args.out,
        args.step,
        strict=args.strict,
        reference_line=args.reference_line,
    )
    print(f"wrote {out}")
    return 0


def _check_map(path: Path) -> None:
    """Refuse a map path that is not a regular file before any reader opens it (a folder, a
    named pipe that would wait for a writer, a device such as /dev/zero that never ends)."""
    problem = file_problem(path)
    if problem is not None:
        raise MapError(f"{path}: {problem}")
