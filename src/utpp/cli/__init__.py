"""Command line: ``utpp simulate``, ``reproduce``, ``compare``, ``sweep``, ``study``,
``baselines``, ``replay``, ``roads``, ``plot-road``, ``report`` and ``animate``. Wiring only.

Each subcommand is one :class:`Command` of :data:`COMMANDS`: its name, its help, a function
that adds its arguments, and its entry point as a ``"module:function"`` string. The entry
point's module (``utpp.cli.simulation``, ``utpp.cli.studies``, ``utpp.cli.maps``,
``utpp.cli.replay``) is imported only when that command runs, so ``utpp --help`` and a
mistyped argument import neither numba nor matplotlib. An entry point takes the parsed
arguments and returns the exit code; it raises a :class:`utpp.errors.UtppError` for an input
it refuses, which :func:`main` prints as one line, ``utpp: error: ...``, with exit code 2.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import utpp
from utpp.errors import ConfigError, InterruptedRun, UtppError, UtppWarning
from utpp.sim import interrupts
from utpp.sim.progress import begin

__all__ = ["COMMANDS", "Command", "at_least", "build_parser", "check_seed", "main", "resolve"]

Entry = Callable[[argparse.Namespace], int]


@dataclass(frozen=True)
class Command:
    """One subcommand of ``utpp``.

    Attributes
    ----------
    name : str
        The subcommand, e.g. ``"simulate"``.
    help : str
        Its line in ``utpp --help``.
    add_arguments : callable
        ``add_arguments(parser)`` adds its positional arguments and options.
    entry : str
        ``"module:function"``: the function that runs it, ``function(args) -> exit code``,
        imported only when the command runs.
    description : str or None
        The text of ``utpp NAME --help`` (default: the help line).
    quiet : bool
        Whether the command offers ``--quiet`` (no progress line on the terminal).
    """

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    entry: str
    description: str | None = None
    quiet: bool = True


def at_least(*checks: tuple[str, int, int]) -> None:
    """Raise :class:`~utpp.errors.ConfigError` for the first ``(flag, value, lower bound)``
    with ``value < bound``, e.g. ``--runs = 1: must be >= 2``."""
    for name, value, low in checks:
        if value < low:
            raise ConfigError(f"{name} = {value}: must be >= {low}")


def check_seed(value: int | None, flag: str = "--seed") -> None:
    """Raise :class:`~utpp.errors.ConfigError` for a root seed outside ``[0, 2**63 - 1]``
    (the 64-bit seeds of :func:`utpp.sim.simulate`; ``None``: not given)."""
    if value is not None and not 0 <= value < 2**63:
        raise ConfigError(f"{flag} = {value}: must be in [0, 2**63 - 1] (a 64-bit seed)")


class _Version(argparse.Action):
    """``--version``: ``utpp VERSION`` on standard output, then exit 0. The version is read
    from the package metadata only then (:data:`utpp.__version__`), not for every command."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS) -> None:
        super().__init__(
            option_strings,
            dest,
            nargs=0,
            default=argparse.SUPPRESS,
            help="show program's version number and exit",
        )

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        print(f"utpp {utpp.__version__}")
        parser.exit()


# --- the arguments of each command ---------------------------------------------------------


def path_argument(text: str) -> Path:
    """The ``type`` of every path argument: a path, not an empty string (which ``Path`` reads as
    the working folder: an unset shell variable would write there)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path (write . for the working folder)")
    return Path(text)


def _force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into --out even if it is neither empty nor an earlier result of this "
        "command (files of the same names are replaced)",
    )


_STRICT_HELP = (
    "refuse a file whose geometry jumps (planView gap > 1 mm or kink > 0.5 deg, "
    "laneOffset or linked lane border jump > 1 mm): exit 2 instead of warning"
)
_REFERENCE_LINE = "lane 0, the centre lane, is the reference line shifted by the laneOffset"


def _simulate_arguments(sim: argparse.ArgumentParser) -> None:
    sim.add_argument("config", type=path_argument, help="experiment file (TOML)")
    sim.add_argument("--out", type=path_argument, required=True, help="output folder")
    sim.add_argument(
        "--trajectories",
        choices=("csv", "npz", "none"),
        default="csv",
        help="how to save the trajectories (default csv)",
    )
    _force_argument(sim)


def _reproduce_arguments(rep: argparse.ArgumentParser) -> None:
    rep.add_argument(
        "--out", type=path_argument, default=Path("results/paper"), help="output folder"
    )
    rep.add_argument("--runs", type=int, default=100, help="Monte Carlo runs for the table")
    rep.add_argument("--steps", type=int, default=300, help="periods of T = 0.1 s")
    rep.add_argument("--seed", type=int, default=0, help="root seed")
    _force_argument(rep)


def _compare_arguments(cmp_: argparse.ArgumentParser) -> None:
    cmp_.add_argument("config", type=path_argument, help="base experiment file (TOML)")
    cmp_.add_argument(
        "--controllers",
        required=True,
        help="comma-separated specs TYPE[:key=value[;key=value...]], e.g. "
        "'pp,utpp,utpp:ut.alpha=1'; the first is the reference",
    )
    cmp_.add_argument(
        "--runs", type=int, default=None, help="runs per controller, >= 2 (default: the file's)"
    )
    cmp_.add_argument("--seed", type=int, default=None, help="root seed (default: the file's)")
    cmp_.add_argument("--out", type=path_argument, required=True, help="output folder")
    _force_argument(cmp_)


def _sweep_arguments(swp: argparse.ArgumentParser) -> None:
    swp.add_argument("config", type=path_argument, help="base experiment file (TOML)")
    swp.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="KEY=V1,V2,...",
        help="a dotted config key and its values (TOML scalars), e.g. "
        "uncertainty.vehicle.sigma_y=0.05,0.1; repeat for a grid",
    )
    swp.add_argument(
        "--controllers", required=True, help="controller specs as for 'compare', e.g. pp,utpp"
    )
    swp.add_argument("--runs", type=int, default=None, help="runs per controller and cell, >= 2")
    swp.add_argument("--seed", type=int, default=None, help="root seed of every cell")
    swp.add_argument("--out", type=path_argument, required=True, help="output folder")
    swp.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: CPU count)"
    )
    swp.add_argument(
        "--dask",
        default=None,
        metavar="local|tcp://HOST:PORT",
        help="run the cells on a Dask LocalCluster or an existing scheduler",
    )
    swp.add_argument(
        "--resume", action="store_true", help="continue the sweep in --out: missing cells only"
    )
    swp.add_argument(
        "--frontier",
        default=None,
        metavar="METRIC_X,METRIC_Y",
        help="also write frontier.csv / frontier.png (Pareto fronts, smaller is better) and, "
        "when controller.lookahead_gain is swept, the matched-gain check frontier_check.csv",
    )
    _force_argument(swp)


def _study_arguments(study: argparse.ArgumentParser) -> None:
    study.add_argument("--out", type=path_argument, default=Path("docs"), help="output folder")
    study.add_argument("--runs", type=int, default=None, help="runs per comparison (default 1000)")
    study.add_argument("--sweep-runs", type=int, default=300, help="runs per sweep cell")
    study.add_argument("--seed", type=int, default=0, help="root seed")
    study.add_argument(
        "--regimes",
        action="store_true",
        help="the regime search instead (docs/regimes.md): where does using the pose "
        "uncertainty pay? --runs is then the runs per cell (default 10000)",
    )
    study.add_argument(
        "--quick", action="store_true", help="with --regimes: a small, fast version (tests)"
    )
    study.add_argument(
        "--controllers",
        default=None,
        metavar="SPEC[,SPEC...]",
        help="with --regimes: more controllers in every cell, as compare's specs (a user's "
        "own: python:controller.entry=mine.py:Mine, relative to the working directory)",
    )
    _force_argument(study)


def _baselines_arguments(bas: argparse.ArgumentParser) -> None:
    bas.add_argument("--out", type=path_argument, default=Path("docs"), help="output folder")
    bas.add_argument("--runs", type=int, default=100, help="runs per comparison, paper roads")
    bas.add_argument("--curve-runs", type=int, default=20, help="runs per comparison, curves")
    bas.add_argument("--curve-steps", type=int, default=600, help="steps on curves.xodr")
    bas.add_argument("--seed", type=int, default=0, help="root seed")
    _force_argument(bas)


def _roads_arguments(rds: argparse.ArgumentParser) -> None:
    rds.add_argument(
        "file",
        type=path_argument,
        help="OpenDRIVE (.xodr), CommonRoad (.xml) or Lanelet2 (.osm) file",
    )
    rds.add_argument(
        "--origin",
        default=None,
        metavar="LAT,LON",
        help="projection origin [deg] of a Lanelet2 map (UtmProjector(Origin(LAT, LON))); "
        "negative values as --origin -60,-170 or --origin=-60,-170",
    )
    rds.add_argument("--road", default=None, metavar="ID", help="road id")
    rds.add_argument(
        "--lane", default=None, metavar="ID", help="lane id (default 0: the centre lane)"
    )
    rds.add_argument(
        "--reference-line",
        action="store_true",
        help=f"the reference line itself (t = 0) instead of a lane; {_REFERENCE_LINE}",
    )
    rds.add_argument("--step", default="0.5", help="sample spacing [m], > 0 (default 0.5)")
    rds.add_argument("--csv", action="store_true", help="print the samples as CSV")
    rds.add_argument("--strict", action="store_true", help=_STRICT_HELP)


def _plot_road_arguments(prd: argparse.ArgumentParser) -> None:
    prd.add_argument("file", type=path_argument, help="OpenDRIVE file (.xodr)")
    prd.add_argument("--road", required=True, metavar="ID", help="road id")
    prd.add_argument(
        "--lane",
        action="extend",
        nargs="+",
        metavar="ID",
        help="lane ids besides the centre lane 0 (default: the driving lanes)",
    )
    prd.add_argument(
        "--reference-line",
        action="store_true",
        help=f"also draw the reference line itself (t = 0, dashed); {_REFERENCE_LINE}",
    )
    prd.add_argument("--out", type=path_argument, required=True, help="figure file, e.g. road.png")
    prd.add_argument("--step", default="0.5", help="sample spacing [m], > 0 (default 0.5)")
    prd.add_argument("--strict", action="store_true", help=_STRICT_HELP)


def _report_arguments(rpt: argparse.ArgumentParser) -> None:
    rpt.add_argument("folder", type=path_argument, help="result folder")
    rpt.add_argument(
        "--out", type=path_argument, default=None, help="page (default DIR/report.html)"
    )
    rpt.add_argument(
        "--runs", default=None, help="runs to replay, e.g. 0,3 or 0-49 (default the first 20)"
    )


def _animate_arguments(ani: argparse.ArgumentParser) -> None:
    ani.add_argument("folder", type=path_argument, help="result folder")
    ani.add_argument("--out", type=path_argument, required=True, help="FILE.gif or FILE.mp4")
    ani.add_argument("--runs", default="0", help="runs, one panel each (default 0)")
    ani.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    ani.add_argument("--follow", action="store_true", help="camera following the vehicle")
    ani.add_argument(
        "--speed",
        type=float,
        default=None,
        help="simulated seconds per second (default real time, faster to keep <= "
        "--max-frames frames)",
    )
    ani.add_argument("--max-frames", type=int, default=200, help="frame budget (default 200)")


def _replay_arguments(rp: argparse.ArgumentParser) -> None:
    rp.add_argument("bag", type=path_argument, help="ROS 2 bag folder or ROS 1 .bag file")
    rp.add_argument("config", type=path_argument, help="experiment file (TOML)")
    rp.add_argument("--pose-topic", required=True, help="PoseWithCovarianceStamped or Odometry")
    rp.add_argument("--path-topic", default=None, help="nav_msgs/Path (default: the [road])")
    rp.add_argument(
        "--controllers", required=True, help="controller specs as for 'compare', e.g. pp,utpp"
    )
    rp.add_argument("--out", type=path_argument, required=True, help="output folder")
    rp.add_argument(
        "--command-topic", default=None, help="recorded AckermannDriveStamped or Twist command"
    )
    rp.add_argument(
        "--speed-topic", default=None, help="Odometry, TwistStamped or Float64 speed [m/s]"
    )
    rp.add_argument(
        "--path", choices=("first", "latest"), default="first", help="which path message"
    )
    rp.add_argument(
        "--assume-same-frame",
        action="store_true",
        help="accept pose and path frame_ids that differ",
    )
    rp.add_argument(
        "--write-bag", type=path_argument, default=None, metavar="OUT",
        help="also write a copy of the bag with each controller's steering topic",
    )  # fmt: skip
    _force_argument(rp)


def _schema_arguments(sch: argparse.ArgumentParser) -> None:
    sch.add_argument(
        "--out", type=path_argument, default=None, help="file to write (default: standard output)"
    )


def _examples_arguments(ex: argparse.ArgumentParser) -> None:
    ex.add_argument("name", nargs="?", default=None, help="example to write (see the list)")
    ex.add_argument("--out", type=path_argument, default=None, help="folder to write it to")


def _warmup_arguments(wu: argparse.ArgumentParser) -> None:
    wu.add_argument(
        "--all",
        action="store_true",
        help="every road kind, controller, noise model and vehicle model (144 cases), not "
        "only those of the bundled examples and of 'utpp reproduce'",
    )


COMMANDS: tuple[Command, ...] = (
    Command(
        "schema",
        "the JSON Schema of experiment files (for editors that complete and check them)",
        _schema_arguments,
        "utpp.cli.simulation:schema",
        description="Print (or write to --out) the experiment-file schema as JSON Schema "
        "(draft 2020-12): every section and key with its type, default and allowed range or "
        "choices, the controllers and map formats as they are registered.",
        quiet=False,
    ),
    Command(
        "examples",
        "list the bundled experiments, or write one (with its maps) to a folder",
        _examples_arguments,
        "utpp.sim.examples:examples_command",
        description="Without NAME: one line per bundled experiment, its name and what it "
        "shows. With NAME --out DIR: write DIR/NAME.toml and every file it references (maps "
        "with their LICENSE and origin README, waypoint files) beside it, its paths relative "
        "to it, ready to edit and run with `utpp simulate DIR/NAME.toml --out ...`.",
    ),
    Command(
        "simulate",
        "run the experiment of a TOML file",
        _simulate_arguments,
        "utpp.cli.simulation:simulate",
    ),
    Command(
        "reproduce",
        "the paper's two scenarios in its three cases",
        _reproduce_arguments,
        "utpp.cli.simulation:reproduce",
    ),
    Command(
        "compare",
        "compare controllers on the same random numbers",
        _compare_arguments,
        "utpp.cli.studies:compare",
        description="Run several controller variants of one experiment with common random "
        "numbers and write per-run metrics, intervals, paired differences vs the first "
        "controller, and figures.",
    ),
    Command(
        "sweep",
        "compare controllers over a grid of config values",
        _sweep_arguments,
        "utpp.cli.studies:sweep",
        description="Run 'utpp compare' for every cell of the cartesian product of the "
        "--param values (common random numbers in every cell), writing each finished cell at "
        "once (resumable with --resume), then one tidy sweep.csv and figures.",
    ),
    Command(
        "study",
        "the quantitative PP vs UTPP study (docs/results.md)",
        _study_arguments,
        "utpp.cli.studies:study",
    ),
    Command(
        "baselines",
        "UTPP against MC-PP, CI-PP and Stanley (docs/baselines.md)",
        _baselines_arguments,
        "utpp.cli.studies:baselines",
        description="Compare pp, utpp, utpp alpha=1, mc-pp, ci-pp and stanley on the paper's "
        "roads and curves.xodr under both noise models, and test the adaptive look-ahead; "
        "writes OUT/baselines.md and OUT/baselines/.",
    ),
    Command(
        "warmup",
        "compile the closed loops ahead, so that no first run waits for numba",
        _warmup_arguments,
        "utpp.cli.warmup:warmup",
        description="Run each case (road kind, controller, noise model, vehicle model) of "
        "the bundled examples and of 'utpp reproduce' once, one short run, so that numba "
        "compiles its closed loop and caches it on disk; later runs load it from the cache. "
        "--all compiles every combination.",
    ),
    Command(
        "replay",
        "what each controller would have steered on a recorded ROS 1 / ROS 2 bag",
        _replay_arguments,
        "utpp.cli.bags:replay",
        description="Open-loop replay of a recorded drive (needs pip install 'utpp[ros]'): "
        "for each pose message, each controller's steering from that pose and that "
        "message's covariance; writes steering.csv, summary.json and steering.png "
        "(docs/replay.md).",
    ),
    Command(
        "roads",
        "list the roads of an OpenDRIVE file, or describe / export one lane",
        _roads_arguments,
        "utpp.cli.maps:roads",
        description="One line per road (id, name, length, geometry records by type, lanes, "
        "junction); with --road, a description of one lane centre line, or with --csv its "
        "samples s,x,y,heading,curvature,lane_id [m, m, m, rad, 1/m, -]; the lane is named at "
        "s = 0 and followed by its lane links.",
        quiet=False,
    ),
    Command(
        "plot-road",
        "figure of an OpenDRIVE road's lane centre lines",
        _plot_road_arguments,
        "utpp.cli.road_figure:plot_road",
        quiet=False,
    ),
    Command(
        "report",
        "an interactive HTML page of a simulate, compare or sweep result folder",
        _report_arguments,
        "utpp.cli.replay:report",
        description="Write DIR/report.html: one self-contained page (no network) with the "
        "road and a replay of every controller's runs (look-ahead points, UTPP's sigma-point "
        "targets), steering and lateral offset over time, the sortable summary tables and, "
        "for a sweep, a clickable heat map. The runs are re-simulated from the folder's "
        "experiment files and checked against its metrics.csv.",
    ),
    Command(
        "animate",
        "an animated replay (GIF or MP4) of a simulate or compare result folder",
        _animate_arguments,
        "utpp.cli.replay:animate",
        description="Animate the replay of 'utpp report' with matplotlib: one panel per run, "
        "every controller side by side; .gif through Pillow, .mp4 through ffmpeg.",
    ),
)

_BY_NAME = {command.name: command for command in COMMANDS}


def build_parser() -> argparse.ArgumentParser:
    """The ``utpp`` argument parser: one subparser per entry of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="utpp",
        description="Pure pursuit and unscented-transform pure pursuit under uncertainty.",
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        kwargs: dict[str, Any] = (
            {} if command.description is None else {"description": command.description}
        )
        sub_parser = sub.add_parser(command.name, help=command.help, **kwargs)
        command.add_arguments(sub_parser)
        if command.quiet:
            sub_parser.add_argument(
                "--quiet", action="store_true", help="no progress line on the terminal"
            )
    return parser


def resolve(entry: str) -> Entry:
    """The function named by ``"module:function"``, importing its module now."""
    found: Entry = utpp.load_entry(entry)
    return found


def _show_warning(
    shown: Callable[..., None],
    message: Warning | str,
    category: type[Warning],
    *args: object,
    **kwargs: object,
) -> None:
    """A :class:`~utpp.errors.UtppWarning` as one line ``utpp: warning: ...`` on stderr; other
    warnings as Python shows them."""
    if issubclass(category, UtppWarning):
        print(f"utpp: warning: {message}", file=sys.stderr)
    else:
        shown(message, category, *args, **kwargs)


_NEGATIVE_VALUES = ("--origin",)
"""Options whose value may start with a minus sign (``--origin -60,-170``)."""


def _negative_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--origin -60,-170`` joined into ``--origin=-60,-170``: argparse takes a
    word that starts with ``-`` and is not a plain negative number for an option."""
    out: list[str] = []
    words = iter(argv)
    for word in words:
        if word in _NEGATIVE_VALUES:
            value = next(words, None)
            if (
                value is not None
                and len(value) > 1
                and value[0] == "-"
                and value[1] in "0123456789."
            ):
                out.append(f"{word}={value}")
                continue
            out.append(word)
            if value is not None:
                out.append(value)
            continue
        if word == "--":
            out.append(word)
            out.extend(words)
            break
        out.append(word)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``utpp`` console script; returns the exit code.

    0 on success; 2, with one line ``utpp: error: ...`` on stderr, for an input utpp refuses
    (any :class:`~utpp.errors.UtppError`); 130 after Ctrl-C, 1 for a run stopped otherwise
    (:class:`~utpp.errors.InterruptedRun`, its message on stderr). Anything else is a bug and
    surfaces with its traceback.

    Without ``argv`` (the console script, ``python -m utpp.cli``: the arguments are the
    program's, and the interpreter exits once this returns), the objects left are frozen
    before it returns (:func:`_leave`).
    """
    code = _run(argv)
    if argv is None:
        _leave()
    return code


def _leave() -> None:
    """Prepare the interpreter's exit at the end of the program: freeze the garbage
    collector's objects (:func:`gc.freeze`).

    On its way out, Python collects garbage, each time over every object the collector
    tracks: after a simulation (numba, matplotlib) about 180,000 of them, which took about
    0.4 s, a third of a short ``utpp simulate``. Frozen objects are skipped, and nothing a
    command writes depends on that collection: every output file is written, closed and moved
    into place before the command returns (:mod:`utpp.sim.output`), the standard streams are
    flushed and the ``atexit`` functions (``weakref.finalize`` among them) run as before. What
    is forgone is the collection of reference cycles that are garbage at exit and the
    ``__del__`` of objects in them, which Python does not promise at exit either (the
    reference manual's ``object.__del__``). Only called when the process ends: a caller that
    goes on (a test, a notebook) passes ``argv``, and its collector stays as it was.
    """
    gc.freeze()


def _run(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(_negative_values(sys.argv[1:] if argv is None else argv))
    begin(quiet=getattr(args, "quiet", False))
    try:
        with warnings.catch_warnings(), interrupts.counting():
            shown = warnings.showwarning
            warnings.showwarning = functools.partial(_show_warning, shown)
            return resolve(_BY_NAME[args.command].entry)(args)
    except InterruptedRun as exc:  # what finished is kept; the message says where
        print(f"utpp: {exc}", file=sys.stderr)
        return 130 if exc.keyboard else 1
    except UtppError as exc:
        print(f"utpp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # staged outputs are removed on the way up; see utpp.sim.output
        print("utpp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `utpp roads FILE | head`: the reader left, which is no error
        with contextlib.suppress(OSError, ValueError, AttributeError):
            # Python would report the failed flush of stdout at exit: point it at nothing
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a command killed by a closed pipe
