"""``utpp plot-road``: an entry point of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse

from utpp.cli.maps import check_map
from utpp.sim.output import check_output
from utpp.viz.road_figure import plot_road_command

__all__ = ["plot_road"]


def plot_road(args: argparse.Namespace) -> int:
    """Run ``utpp plot-road FILE --road ID --out FIGURE``: a road's lane centre lines."""
    check_output(args.out, kind="file")  # before the file is read
    check_map(args.file)
    out = plot_road_command(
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
