"""``utpp simulate`` and ``utpp reproduce``: entry points of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

from utpp.cli import at_least, check_seed
from utpp.errors import UtppWarning
from utpp.sim import maneuver
from utpp.sim.config import json_schema, load_config, unread_keys
from utpp.sim.output import atomic_file, check_output, claim_output
from utpp.sim.progress import track, tracker
from utpp.sim.scenarios import PAPER_CASES, PAPER_ROADS
from utpp.sim.simulate import TooLargeError
from utpp.study import experiments

__all__ = ["reproduce", "simulate"]


def simulate(args: argparse.Namespace) -> int:
    """Run ``utpp simulate CONFIG --out DIR``: the experiment's runs, written to ``DIR``."""
    check_output(args.out, kind="folder", command="simulate", force=args.force)  # first
    config = load_config(args.config)
    for line in unread_keys(config):  # not refused: see unread_keys
        warnings.warn(line, UtppWarning, stacklevel=1)
    track("simulate", config.simulation["runs"])  # ends when the runs are done
    with claim_output(args.out), _memory_advice(args.trajectories):  # staged from here
        if config.road["type"] == "maneuver":  # cusps: segment by segment
            moves = maneuver.run_maneuver(config)
            written = experiments.write_maneuver(args.out, config, moves, args.trajectories)
            print(maneuver.describe(moves))
        else:
            # without trajectory files only the runs of the figure keep their rows
            keep = experiments.FIGURE_RUNS if args.trajectories == "none" else None
            result = experiments.run_config(config, keep_runs=keep)
            written = experiments.write_simulation(args.out, config, result, args.trajectories)
    print(f"wrote {len(written)} files to {args.out}")
    return 0


@contextlib.contextmanager
def _memory_advice(trajectories: str) -> Iterator[None]:
    """A simulation too large for the memory, with the advice of ``utpp simulate``: its
    fields, and ``--trajectories none`` unless it was given."""
    try:
        yield
    except TooLargeError as exc:
        advice = "use fewer runs ([simulation] runs) or steps ([simulation] steps)"
        if trajectories != "none":
            advice += ", or no trajectory files (--trajectories none)"
        raise TooLargeError(exc.estimate, exc.kept, advice) from None


def reproduce(args: argparse.Namespace) -> int:
    """Run ``utpp reproduce``: the paper's two scenarios in its three cases."""
    check_output(args.out, kind="folder", command="reproduce", force=args.force)
    check_seed(args.seed)
    at_least(("--runs", args.runs, 2), ("--steps", args.steps, 1))
    with tracker("reproduce", len(PAPER_ROADS) * len(PAPER_CASES) * args.runs):
        table = experiments.reproduce_paper(
            args.out, runs=args.runs, steps=args.steps, seed=args.seed
        )
    print(table)
    print(f"wrote figures and tables to {args.out}")
    return 0


def schema(args: argparse.Namespace) -> int:
    """``utpp schema [--out FILE]``: the experiment-file schema as JSON Schema."""
    text = json.dumps(json_schema(), indent=2) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return 0
    check_output(args.out, kind="file")
    with atomic_file(args.out) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0
