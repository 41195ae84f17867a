"""``utpp simulate``, ``utpp reproduce`` and ``utpp schema``: entry points of
:data:`utpp.cli.COMMANDS`.

A command checks its arguments and its experiment file first, with the light modules imported
here (the schema, the output checks), and only then imports what runs it: the entry points
``"module:function"`` below, resolved by :func:`utpp.cli.resolve`, whose modules import numba
and matplotlib. So an experiment file that is refused (exit 2) imports neither, nor scipy.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import cast

from utpp.cli import at_least, check_seed, resolve
from utpp.errors import TooLargeError, UtppWarning
from utpp.sim.config import ExperimentConfig, json_schema, load_config, unread_keys
from utpp.sim.output import atomic_file, check_output, claim_output
from utpp.sim.progress import track, tracker
from utpp.sim.scenarios import PAPER_CASES, PAPER_ROADS

__all__ = ["REPRODUCE", "SIMULATE", "SIMULATE_MANEUVER", "reproduce", "schema", "simulate"]

SIMULATE = "utpp.study.experiments:simulate_to"
"""What ``utpp simulate`` runs for a road that is no manoeuvre:
``simulate_to(out, config, trajectories) -> (files written, text to print or None)``."""
SIMULATE_MANEUVER = "utpp.study.maneuvers:simulate_to"
"""The same for ``[road] type = "maneuver"`` (cusps: driven segment by segment)."""
REPRODUCE = "utpp.study.experiments:reproduce_paper"
"""What ``utpp reproduce`` runs: ``reproduce_paper(out, runs=, steps=, seed=) -> table``."""

Simulate = Callable[[Path, ExperimentConfig, str], tuple[list[Path], str | None]]
Reproduce = Callable[..., str]


def simulate(args: argparse.Namespace) -> int:
    """Run ``utpp simulate CONFIG --out DIR``: the experiment's runs, written to ``DIR``."""
    check_output(args.out, kind="folder", command="simulate", force=args.force)  # first
    config = load_config(args.config)
    for line in unread_keys(config):  # not refused: see unread_keys
        warnings.warn(line, UtppWarning, stacklevel=1)
    entry = SIMULATE_MANEUVER if config.road["type"] == "maneuver" else SIMULATE
    run = cast(Simulate, resolve(entry))
    track("simulate", config.simulation["runs"])  # ends when the runs are done
    with claim_output(args.out), _memory_advice(args.trajectories):  # staged from here
        written, text = run(args.out, config, args.trajectories)
        if text is not None:
            print(text)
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
        if trajectories != "none" and exc.fewer_trajectories:
            advice += ", or no trajectory files (--trajectories none)"
        raise TooLargeError(
            exc.estimate, exc.kept, advice, fewer_trajectories=exc.fewer_trajectories
        ) from None


def reproduce(args: argparse.Namespace) -> int:
    """Run ``utpp reproduce``: the paper's two scenarios in its three cases."""
    check_output(args.out, kind="folder", command="reproduce", force=args.force)
    check_seed(args.seed)
    at_least(("--runs", args.runs, 2), ("--steps", args.steps, 1))
    run = cast(Reproduce, resolve(REPRODUCE))
    with tracker("reproduce", len(PAPER_ROADS) * len(PAPER_CASES) * args.runs):
        table = run(args.out, runs=args.runs, steps=args.steps, seed=args.seed)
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
