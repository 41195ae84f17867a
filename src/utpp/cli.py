"""Command line: ``utpp simulate``, ``reproduce``, ``compare``, ``sweep``, ``study``,
``baselines``, ``roads``, ``plot-road``, ``report`` and ``animate``. Wiring only."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from utpp import __version__
from utpp.config import ConfigError, load_config
from utpp.experiments import FIGURE_RUNS, reproduce_paper, run_config, write_simulation
from utpp.output import OutputError, check_output, claim_output
from utpp.progress import begin, track, tracker
from utpp.simulate import TooLargeError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="utpp",
        description="Pure pursuit and unscented-transform pure pursuit under uncertainty.",
    )
    parser.add_argument("--version", action="version", version=f"utpp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="run the experiment of a TOML file")
    sim.add_argument("config", type=Path, help="experiment file (TOML)")
    sim.add_argument("--out", type=Path, required=True, help="output folder")
    sim.add_argument(
        "--trajectories",
        choices=("csv", "npz", "none"),
        default="csv",
        help="how to save the trajectories (default csv)",
    )

    rep = sub.add_parser("reproduce", help="the paper's two scenarios in its three cases")
    rep.add_argument("--out", type=Path, default=Path("results/paper"), help="output folder")
    rep.add_argument("--runs", type=int, default=100, help="Monte Carlo runs for the table")
    rep.add_argument("--steps", type=int, default=300, help="periods of T = 0.1 s")
    rep.add_argument("--seed", type=int, default=0, help="root seed")

    cmp_ = sub.add_parser(
        "compare",
        help="compare controllers on the same random numbers",
        description="Run several controller variants of one experiment with common random "
        "numbers and write per-run metrics, intervals, paired differences vs the first "
        "controller, and figures.",
    )
    cmp_.add_argument("config", type=Path, help="base experiment file (TOML)")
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
    cmp_.add_argument("--out", type=Path, required=True, help="output folder")

    swp = sub.add_parser(
        "sweep",
        help="compare controllers over a grid of config values",
        description="Run 'utpp compare' for every cell of the cartesian product of the "
        "--param values (common random numbers in every cell), writing each finished cell at "
        "once (resumable with --resume), then one tidy sweep.csv and figures.",
    )
    swp.add_argument("config", type=Path, help="base experiment file (TOML)")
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
    swp.add_argument("--out", type=Path, required=True, help="output folder")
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
    study = sub.add_parser("study", help="the quantitative PP vs UTPP study (docs/results.md)")
    study.add_argument("--out", type=Path, default=Path("docs"), help="output folder")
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

    bas = sub.add_parser(
        "baselines",
        help="UTPP against MC-PP, CI-PP and Stanley (docs/baselines.md)",
        description="Compare pp, utpp, utpp alpha=1, mc-pp, ci-pp and stanley on the paper's "
        "roads and curves.xodr under both noise models, and test the adaptive look-ahead; "
        "writes OUT/baselines.md and OUT/baselines/.",
    )
    bas.add_argument("--out", type=Path, default=Path("docs"), help="output folder")
    bas.add_argument("--runs", type=int, default=100, help="runs per comparison, paper roads")
    bas.add_argument("--curve-runs", type=int, default=20, help="runs per comparison, curves")
    bas.add_argument("--curve-steps", type=int, default=600, help="steps on curves.xodr")
    bas.add_argument("--seed", type=int, default=0, help="root seed")

    rds = sub.add_parser(
        "roads",
        help="list the roads of an OpenDRIVE file, or describe / export one lane",
        description="One line per road (id, name, length, geometry records by type, lanes, "
        "junction); with --road, a description of one lane centre line, or with --csv its "
        "samples s,x,y,heading,curvature,lane_id [m, m, m, rad, 1/m, -]; the lane is named at "
        "s = 0 and followed by its lane links.",
    )
    rds.add_argument(
        "file", type=Path, help="OpenDRIVE (.xodr), CommonRoad (.xml) or Lanelet2 (.osm) file"
    )
    rds.add_argument(
        "--origin",
        default=None,
        metavar="LAT,LON",
        help="projection origin [deg] of a Lanelet2 map (UtmProjector(Origin(LAT, LON)))",
    )
    rds.add_argument("--road", default=None, metavar="ID", help="road id")
    rds.add_argument(
        "--lane", default=None, metavar="ID", help="lane id (default 0: the centre lane)"
    )
    rds.add_argument(
        "--reference-line",
        action="store_true",
        help="the reference line itself (t = 0) instead of a lane; lane 0, the centre lane, "
        "is the reference line shifted by the laneOffset",
    )
    rds.add_argument("--step", default="0.5", help="sample spacing [m], > 0 (default 0.5)")
    rds.add_argument("--csv", action="store_true", help="print the samples as CSV")
    rds.add_argument(
        "--strict",
        action="store_true",
        help="refuse a file whose geometry jumps (planView gap > 1 mm or kink > 0.5 deg, "
        "laneOffset or linked lane border jump > 1 mm): exit 2 instead of warning",
    )
    prd = sub.add_parser("plot-road", help="figure of an OpenDRIVE road's lane centre lines")
    prd.add_argument("file", type=Path, help="OpenDRIVE file (.xodr)")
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
        help="also draw the reference line itself (t = 0, dashed); lane 0, the centre lane, "
        "is the reference line shifted by the laneOffset",
    )
    prd.add_argument("--out", type=Path, required=True, help="figure file, e.g. road.png")
    prd.add_argument("--step", default="0.5", help="sample spacing [m], > 0 (default 0.5)")
    prd.add_argument(
        "--strict",
        action="store_true",
        help="refuse a file whose geometry jumps (planView gap > 1 mm or kink > 0.5 deg, "
        "laneOffset or linked lane border jump > 1 mm): exit 2 instead of warning",
    )
    _report_parsers(sub)
    for name, command in sub.choices.items():
        if name not in ("roads", "plot-road"):
            command.add_argument(
                "--quiet", action="store_true", help="no progress line on the terminal"
            )
    return parser


def _report_parsers(sub: argparse._SubParsersAction) -> None:
    """``utpp report`` and ``utpp animate``."""
    rpt = sub.add_parser(
        "report",
        help="an interactive HTML page of a simulate, compare or sweep result folder",
        description="Write DIR/report.html: one self-contained page (no network) with the "
        "road and a replay of every controller's runs (look-ahead points, UTPP's sigma-point "
        "targets), steering and lateral offset over time, the sortable summary tables and, "
        "for a sweep, a clickable heat map. The runs are re-simulated from the folder's "
        "experiment files and checked against its metrics.csv.",
    )
    rpt.add_argument("folder", type=Path, help="result folder")
    rpt.add_argument("--out", type=Path, default=None, help="page (default DIR/report.html)")
    rpt.add_argument(
        "--runs", default=None, help="runs to replay, e.g. 0,3 or 0-49 (default the first 20)"
    )
    ani = sub.add_parser(
        "animate",
        help="an animated replay (GIF or MP4) of a simulate or compare result folder",
        description="Animate the replay of 'utpp report' with matplotlib: one panel per run, "
        "every controller side by side; .gif through Pillow, .mp4 through ffmpeg.",
    )
    ani.add_argument("folder", type=Path, help="result folder")
    ani.add_argument("--out", type=Path, required=True, help="FILE.gif or FILE.mp4")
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


def _report_command(args: argparse.Namespace) -> int:
    """Run ``utpp report`` or ``utpp animate``."""
    from utpp.progress import tracker

    with tracker(args.command):  # the re-simulated runs
        if args.command == "report":
            from utpp.report import write_report

            path = write_report(args.folder, args.out, args.runs)
        else:
            from utpp.animate import animate

            path = animate(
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


def _at_least(*checks: tuple[str, int, int]) -> None:
    """Raise ConfigError for the first ``(flag, value, lower bound)`` with value < bound."""
    for name, value, low in checks:
        if value < low:
            raise ConfigError(f"{name} = {value}: must be >= {low}")


def _matched_line(check: object) -> str:
    """One line of the matched-gain check (:class:`utpp.frontier.MatchedGain`)."""
    c: Any = check
    where = f" [{c.slice}]" if c.slice else ""
    if c.pp_gain is None:
        return f"frontier{where}: {c.verdict} ({c.utpp_rate:.4g} rad/s)"
    return (
        f"frontier{where}: {c.utpp} at K_d = {c.utpp_gain:g} s vs {c.pp} at K_d = "
        f"{c.pp_gain:.4g} s (steering rates matched: difference {c.rate.format(5)} rad/s): "
        f"RMS lateral difference {c.lateral.format(5)} m, {c.verdict}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``utpp`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    begin(quiet=getattr(args, "quiet", False))
    try:
        if getattr(args, "out", None) is not None:  # every command that writes: fail first
            files = ("plot-road", "report", "animate")
            check_output(args.out, kind="file" if args.command in files else "folder")
        if args.command in ("report", "animate"):
            return _report_command(args)
        if args.command == "simulate":
            config = load_config(args.config)
            track("simulate", config.simulation["runs"])  # ends when the runs are done
            with claim_output(args.out):  # staged from here: an interrupt leaves --out as it was
                if config.road["type"] == "maneuver":  # cusps: segment by segment
                    from utpp.maneuver import describe, run_maneuver, write_maneuver

                    moves = run_maneuver(config)
                    written = write_maneuver(args.out, config, moves, args.trajectories)
                    print(describe(moves))
                else:
                    # without trajectory files only the runs of the figure keep their rows
                    keep = FIGURE_RUNS if args.trajectories == "none" else None
                    result = run_config(config, keep_runs=keep)
                    written = write_simulation(args.out, config, result, args.trajectories)
            print(f"wrote {len(written)} files to {args.out}")
            return 0
        if args.command == "reproduce":
            _at_least(
                ("--runs", args.runs, 2), ("--steps", args.steps, 1), ("--seed", args.seed, 0)
            )
            from utpp.scenarios import PAPER_CASES, PAPER_ROADS

            with tracker("reproduce", len(PAPER_ROADS) * len(PAPER_CASES) * args.runs):
                table = reproduce_paper(args.out, runs=args.runs, steps=args.steps, seed=args.seed)
            print(table)
            print(f"wrote figures and tables to {args.out}")
            return 0
        if args.command == "study" and args.regimes:
            from utpp.regimes import run_regimes

            _at_least(("--seed", args.seed, 0))
            if args.runs is not None:
                _at_least(("--runs", args.runs, 2))
            with tracker("regimes"):
                path = run_regimes(args.out, runs=args.runs, seed=args.seed, quick=args.quick)
            print(f"wrote {path}")
            return 0
        if args.command == "study":
            from utpp.study import run_study

            runs = 1000 if args.runs is None else args.runs
            _at_least(
                ("--runs", runs, 2),
                ("--sweep-runs", args.sweep_runs, 2),
                ("--seed", args.seed, 0),
            )
            with tracker("study"):
                path = run_study(args.out, runs=runs, sweep_runs=args.sweep_runs, seed=args.seed)
            print(f"wrote {path}")
            return 0
        if args.command == "baselines":
            from utpp.baseline_study import run_baselines

            _at_least(
                ("--runs", args.runs, 2),
                ("--curve-runs", args.curve_runs, 2),
                ("--curve-steps", args.curve_steps, 101),
                ("--seed", args.seed, 0),
            )
            with tracker("baselines"):
                path = run_baselines(
                    args.out,
                    runs=args.runs,
                    curve_runs=args.curve_runs,
                    curve_steps=args.curve_steps,
                    seed=args.seed,
                )
            print(f"wrote {path}")
            return 0
        if args.command == "compare":
            from utpp.compare import compare, write_comparison

            for name, value, low in (("--runs", args.runs, 2), ("--seed", args.seed, 0)):
                if value is not None and value < low:
                    raise ConfigError(f"{name} = {value}: must be >= {low}")
            config = load_config(args.config)
            runs = args.runs if args.runs is not None else config.simulation["runs"]
            total = len(args.controllers.split(",")) * runs
            with claim_output(args.out), tracker("compare", total):
                comparison = compare(config, args.controllers, runs=args.runs, seed=args.seed)
                markdown, written = write_comparison(args.out, comparison)
            print(markdown)
            print(f"wrote {len(written)} files to {args.out}")
            return 0
        if args.command == "sweep":
            from utpp.sweep import SweepInterrupted, plan_sweep, run_sweep

            config = load_config(args.config)
            plan = plan_sweep(config, args.param, args.controllers, runs=args.runs, seed=args.seed)
            frontier = None
            if args.frontier is not None:
                from utpp.frontier import parse_frontier

                frontier = parse_frontier(args.frontier)  # before anything runs
            try:
                result = run_sweep(
                    plan, args.out, workers=args.workers, dask=args.dask, resume=args.resume
                )
            except SweepInterrupted as exc:
                print(
                    f"utpp: {exc}; the finished cells are kept in {args.out}, "
                    "rerun with --resume to finish",
                    file=sys.stderr,
                )
                return 130 if exc.keyboard else 1
            print(
                f"sweep: {len(plan.tasks)} cells ({len(result.ran)} run, "
                f"{len(result.resumed)} resumed) on {result.backend} in {result.elapsed:.1f} s"
            )
            files = list(result.files)
            if frontier is not None:
                from utpp.frontier import write_frontier

                written, checks = write_frontier(args.out, plan, *frontier)
                files += written
                for c in checks:
                    print(_matched_line(c))
            print(f"wrote {len(files)} files to {args.out}")
            return 0
        if args.command in ("roads", "plot-road"):
            from utpp import roadtools
            from utpp.roads.opendrive import OpenDriveError

            try:
                if args.command == "roads" and args.file.suffix.lower() in (".xml", ".osm"):
                    from utpp.roads.routes import map_roads_command

                    try:
                        step = roadtools.parse_step(args.step)
                        text = map_roads_command(args.file, args.road, step, args.csv, args.origin)
                    except ValueError as exc:
                        raise ConfigError(str(exc)) from None
                    sys.stdout.write(text)
                elif args.command == "roads":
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
                else:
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
            except (OpenDriveError, roadtools.RoadToolError) as exc:
                raise ConfigError(str(exc)) from None
            return 0
    except (ConfigError, OutputError, TooLargeError) as exc:
        print(f"utpp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # staged outputs are removed on the way up; see utpp.output
        print("utpp: interrupted", file=sys.stderr)
        return 130
    raise AssertionError(f"unhandled command {args.command!r}")  # argparse prevents this


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
