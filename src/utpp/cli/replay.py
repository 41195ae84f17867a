"""``utpp report`` and ``utpp animate``: entry points of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse

from utpp.sim.output import check_output
from utpp.sim.progress import tracker
from utpp.viz.animate import animate as animate_folder
from utpp.viz.report import write_report

__all__ = ["animate", "report"]


def report(args: argparse.Namespace) -> int:
    """Run ``utpp report DIR``: the interactive HTML page of a result folder."""
    if args.out is not None:
        check_output(args.out, kind="file")  # before the runs are re-simulated
    with tracker("report"):  # the re-simulated runs
        path = write_report(args.folder, args.out, args.runs)
    print(f"wrote {path}")
    return 0


def animate(args: argparse.Namespace) -> int:
    """Run ``utpp animate DIR --out FILE``: a GIF or MP4 replay of a result folder."""
    check_output(args.out, kind="file")
    with tracker("animate"):  # the re-simulated runs
        path = animate_folder(
            args.folder,
            args.out,
            runs=args.runs,
            fps=args.fps,
            follow=args.follow,
            speed=args.speed,
            max_frames=args.max_frames,
        )
    print(f"wrote {path}")
    return 0
