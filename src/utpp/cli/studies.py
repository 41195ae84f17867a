"""``utpp compare``, ``sweep``, ``study`` and ``baselines``: entry points of
:data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse
from typing import Any

from utpp.cli import at_least, check_seed
from utpp.errors import ParameterError, TooLargeError
from utpp.sim.config import load_config
from utpp.sim.output import check_output, claim_output
from utpp.sim.progress import tracker
from utpp.study import baselines as baseline_study
from utpp.study import compare as comparing
from utpp.study import frontier as frontiers
from utpp.study import paper, regime_document
from utpp.study import sweep as sweeping

__all__ = ["baselines", "compare", "matched_line", "study", "sweep"]


def compare(args: argparse.Namespace) -> int:
    """Run ``utpp compare``: controller variants on common random numbers, written to --out."""
    check_output(args.out, kind="folder", command="compare", force=args.force)  # first
    check_seed(args.seed)
    if args.runs is not None:
        at_least(("--runs", args.runs, 2))
    config = load_config(args.config)
    runs = args.runs if args.runs is not None else config.simulation["runs"]
    total = len(args.controllers.split(",")) * runs
    with claim_output(args.out), tracker("compare", total):
        try:
            comparison = comparing.compare(config, args.controllers, runs=args.runs, seed=args.seed)
        except TooLargeError as exc:  # compare keeps every run's trajectories
            advice = "use fewer runs (--runs) or steps ([simulation] steps)"
            raise TooLargeError(exc.estimate, exc.kept, advice) from None
        markdown, written = comparing.write_comparison(args.out, comparison)
    print(markdown)
    print(f"wrote {len(written)} files to {args.out}")
    return 0


def sweep(args: argparse.Namespace) -> int:
    """Run ``utpp sweep``: ``compare`` in every cell of the --param grid, resumable.

    Raises
    ------
    utpp.study.sweep.SweepInterrupted
        When the sweep stops before every cell finished; its message then says that the
        finished cells are kept in --out and how to finish.
    """
    check_output(args.out, kind="folder", command="sweep", force=args.force)
    check_seed(args.seed)
    config = load_config(args.config)
    plan = sweeping.plan_sweep(config, args.param, args.controllers, runs=args.runs, seed=args.seed)
    frontier = None
    if args.frontier is not None:
        frontier = frontiers.parse_frontier(args.frontier)  # before anything runs
    try:
        result = sweeping.run_sweep(
            plan, args.out, workers=args.workers, dask=args.dask, resume=args.resume
        )
    except sweeping.SweepInterrupted as exc:
        raise sweeping.SweepInterrupted(
            f"{exc}; the finished cells are kept in {args.out}, rerun with --resume to finish",
            done=exc.done,
            total=exc.total,
            keyboard=exc.keyboard,
        ) from exc
    print(
        f"sweep: {len(plan.tasks)} cells ({len(result.ran)} run, "
        f"{len(result.resumed)} resumed) on {result.backend} in {result.elapsed:.1f} s"
    )
    files = list(result.files)
    if frontier is not None:
        written, checks = frontiers.write_frontier(args.out, plan, *frontier)
        files += written
        for c in checks:
            print(matched_line(c))
    print(f"wrote {len(files)} files to {args.out}")
    return 0


def matched_line(check: frontiers.MatchedGain) -> str:
    """One line of the matched-gain check (:class:`utpp.study.frontier.MatchedGain`)."""
    c: Any = check  # rate and lateral are set whenever pp_gain is
    where = f" [{c.slice}]" if c.slice else ""
    if c.pp_gain is None:
        return f"frontier{where}: {c.verdict} ({c.utpp_rate:.4g} rad/s)"
    return (
        f"frontier{where}: {c.utpp} at K_d = {c.utpp_gain:g} s vs {c.pp} at K_d = "
        f"{c.pp_gain:.4g} s (steering rates matched: difference {c.rate.format(5)} rad/s): "
        f"RMS lateral difference {c.lateral.format(5)} m, {c.verdict}"
    )


def study(args: argparse.Namespace) -> int:
    """Run ``utpp study``: the PP vs UTPP study, or with --regimes the regime search."""
    extra = [] if args.controllers is None else args.controllers.split(",")
    if extra and not args.regimes:
        raise ParameterError(f"--controllers {args.controllers!r}: only with --regimes")
    check_output(args.out, kind="folder")
    check_seed(args.seed)
    if args.regimes:
        if args.runs is not None:
            at_least(("--runs", args.runs, 2))
        with tracker("regimes"):
            path = regime_document.run_regimes(
                args.out,
                runs=args.runs,
                seed=args.seed,
                quick=args.quick,
                force=args.force,
                extra=extra,
            )
        print(f"wrote {path}")
        return 0
    runs = 1000 if args.runs is None else args.runs
    at_least(("--runs", runs, 2), ("--sweep-runs", args.sweep_runs, 2))
    with tracker("study"):
        path = paper.run_study(
            args.out, runs=runs, sweep_runs=args.sweep_runs, seed=args.seed, force=args.force
        )
    print(f"wrote {path}")
    return 0


def baselines(args: argparse.Namespace) -> int:
    """Run ``utpp baselines``: UTPP against MC-PP, CI-PP and Stanley."""
    check_output(args.out, kind="folder")
    check_seed(args.seed)
    at_least(
        ("--runs", args.runs, 2),
        ("--curve-runs", args.curve_runs, 2),
        ("--curve-steps", args.curve_steps, 101),
    )
    with tracker("baselines"):
        path = baseline_study.run_baselines(
            args.out,
            runs=args.runs,
            curve_runs=args.curve_runs,
            curve_steps=args.curve_steps,
            seed=args.seed,
            force=args.force,
        )
    print(f"wrote {path}")
    return 0
