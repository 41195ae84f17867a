"""``utpp roads`` and ``utpp plot-road``: entry points of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse
import sys

from utpp.errors import ConfigError
from utpp.roads import listing
from utpp.sim.output import check_output
from utpp.viz import roads as roadtools

__all__ = ["plot_road", "roads"]


def roads(args: argparse.Namespace) -> int:
    """Run ``utpp roads FILE``: the roads of a map, or one lane described or as CSV samples."""
    if args.file.suffix.lower() in (".xml", ".osm"):  # CommonRoad, Lanelet2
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
