"""Closed-loop throughput of ``utpp simulate``, as ratios to the scalar-Python reference.

Run with ``python bench/throughput.py [--repeat N]``. Each case is an experiment file with
dotted overrides (as ``utpp compare``'s specs), timed two ways, on all cores:

- ``simulate(**build_experiment(config).simulate_kwargs(), trajectories=False)`` with 2000
  runs x 300 steps, metrics only, after a small warm-up call (numba's compilation or cache
  load excluded), best of ``--repeat``: the compiled loop and its Python driver;
- ``utpp simulate FILE --out DIR --trajectories none``, in-process (``utpp.cli.main``, warm)
  on the case's resolved configuration at 200 and at 2000 runs of 300 steps: the run-steps
  per second *per added run-step* (the added run-steps over the added time), so the fixed
  costs of reading the files, drawing the figure and writing cancel and the per-run costs
  (metrics, the kept rows, ``metrics.csv``) count. The bars apply to this figure.

Each is divided by the run-steps per second of the plain scalar Python transcription of UTPP
on the paper's circle (``bench/reference.py``), measured in the same process before and after
the table (their mean), because the two cores are shared and absolute numbers are noisy. The
bars are those of the issue "Speed where the time goes". Exits 1 if a bar fails.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numba

from utpp.cli import main as utpp_main
from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference  # bench/reference.py, beside this file

from utpp.sim.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
CURVES = EXAMPLES / "curves_utpp.toml"
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
RUNS, STEPS = 2000, 300
UKF = {
    "noise.model": "measurement",
    "estimator.type": "ukf",
    "uncertainty.vehicle.sigma_x": 0.1,  # as tests/test_beyond.py's in-loop UKF test
}
CASES: list[tuple[str, Path, dict[str, Any], float]] = [
    ("curves.xodr lane -1, UTPP, exact look-ahead", CURVES, {}, 25.0),
    (
        "curves.xodr lane -1, UTPP, osculating",
        CURVES,
        {"controller.lookahead_point": "osculating"},
        30.0,
    ),
    ("curves.xodr lane -1, PP", CURVES, {"controller.type": "pp"}, 40.0),
    ("paper circle, Stanley", CIRCLE, {"controller.type": "stanley"}, 60.0),
    ("paper circle, UTPP, measurement model + UKF", CIRCLE, UKF, 20.0),
    (
        "paper circle, MC-PP with 100 samples",
        CIRCLE,
        {"controller.type": "mc-pp", "controller.samples": 100},
        3.0,
    ),
    ("paper circle, UTPP, the whole command (metrics and files included)", CIRCLE, {}, 50.0),
]
"""(case, experiment file, overrides, bar): the bars of the issue "Speed where the time goes",
each a ratio of the command's run-steps per second per added run-step to the reference's."""
SMALL_RUNS = 200  # the smaller of the two command sizes whose difference is timed
RESOLVED = 1.25
"""Largest credible ratio of the command's rate per added run-step to ``simulate()``'s: the
command does the compiled loop's work and more for every added run, so a larger ratio means
that the difference of its two wall times was lost in the machine's noise (a busy shared
host): the case is then reported unresolved, and fails its bar."""


def case_kwargs(path: Path, overrides: dict[str, Any]) -> dict[str, Any]:
    """``simulate`` keyword arguments of an experiment file with overrides."""
    config = load_config(path)
    if overrides:
        config = apply_overrides(config, overrides)
    return build_experiment(config).simulate_kwargs()


def best_time(func: Any, repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls of ``func``."""
    best = math.inf
    for _ in range(repeat):
        began = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - began)
    return best


def simulate_rate(kwargs: dict[str, Any], repeat: int) -> float:
    """Run-steps per second of ``RUNS`` x ``STEPS`` metrics-only runs, after a warm-up."""
    simulate(**{**kwargs, "runs": 16, "steps": 3}, trajectories=False)
    big = {**kwargs, "runs": RUNS, "steps": STEPS}
    return RUNS * STEPS / best_time(lambda: simulate(**big, trajectories=False), repeat)


def command_rate(path: Path, overrides: dict[str, Any], repeat: int) -> tuple[float, float]:
    """``utpp simulate FILE --out DIR --trajectories none``, in-process, on the case's
    resolved configuration at ``SMALL_RUNS`` and at ``RUNS`` runs of ``STEPS`` steps: (wall
    [s] of the larger, run-steps/s per added run-step, (RUNS - SMALL_RUNS) x STEPS over the
    difference of the two best-of-``repeat`` walls), after one untimed call of each size."""
    config = load_config(path)
    if overrides:
        config = apply_overrides(config, overrides)
    with tempfile.TemporaryDirectory(prefix="utpp-bench-") as tmp:
        calls = iter(range(10**6))

        def timed(runs: int) -> float:
            sized = apply_overrides(config, {"simulation.runs": runs, "simulation.steps": STEPS})
            toml = Path(tmp) / f"case{runs}.toml"
            toml.write_text(dump_config(sized), encoding="utf-8")

            def call() -> None:
                argv = ["simulate", str(toml), "--out", f"{tmp}/out{next(calls)}", "--quiet"]
                with contextlib.redirect_stdout(io.StringIO()):
                    code = utpp_main([*argv, "--trajectories", "none"])
                if code != 0:
                    raise RuntimeError(f"utpp {' '.join(argv)} exited with {code}")

            call()
            return best_time(call, repeat)

        small, big = timed(SMALL_RUNS), timed(RUNS)
    return big, (RUNS - SMALL_RUNS) * STEPS / max(big - small, 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed calls per size (best of)")
    parser.add_argument("--seconds", type=float, default=1.0, help="reference timing [s]")
    args = parser.parse_args()
    repeat = max(1, args.repeat)

    print(f"throughput: {RUNS} runs x {STEPS} steps, {numba.get_num_threads()} threads")
    ref_before = reference.steps_per_second(args.seconds)
    rows: list[tuple[str, float, float, float, float, str]] = []
    for name, path, overrides, bar in CASES:
        try:
            kernel = simulate_rate(case_kwargs(path, overrides), repeat)
            wall, command = command_rate(path, overrides, repeat)
        except Exception as exc:  # report and go on: the other cases still mean something
            rows.append((name, math.nan, math.nan, math.nan, bar, f"{type(exc).__name__}: {exc}"))
            continue
        rows.append((name, kernel, wall, command, bar, ""))
    ref_after = reference.steps_per_second(args.seconds)
    ref = reference.bracketed_rate(ref_before, ref_after)
    print()
    print(
        "| case | `simulate()`, metrics only: run-steps/s (ratio) | `utpp simulate`: wall "
        f"at {RUNS} runs, run-steps/s per added run-step | ratio | bar | result |"
    )
    print("|---|---:|---:|---:|---:|---|")
    failed = 0
    for name, kernel, wall, command, bar, error in rows:
        if error:
            failed += 1
            print(f"| {name} | - | - | - | >= {bar:g}x | FAIL (error: {error}) |")
            continue
        ratio = command / ref
        if not command <= RESOLVED * kernel:  # the added time is below the noise
            failed += 1
            print(
                f"| {name} | {kernel:,.0f} ({kernel / ref:.1f}x) | {wall:.2f} s, unresolved "
                f"({command:,.0f}, over {RESOLVED:g}x simulate()'s) | - | >= {bar:g}x | "
                "FAIL (unresolved: rerun on a quieter machine) |"
            )
            continue
        ok = ratio >= bar
        failed += not ok
        print(
            f"| {name} | {kernel:,.0f} ({kernel / ref:.1f}x) | {wall:.2f} s, {command:,.0f} | "
            f"{ratio:.1f}x | >= {bar:g}x | {'pass' if ok else 'FAIL'} |"
        )
    print()
    print(
        f"`simulate()`: {RUNS} x {STEPS} metrics-only runs, best of {repeat}; `utpp simulate "
        f"FILE --trajectories none`, in-process and warm, at {SMALL_RUNS} and {RUNS} runs: "
        "the added run-steps over the added time, so that reading the experiment and the "
        "map, the figure and the files' fixed costs cancel, and the metrics and the files' "
        "per-run costs count"
    )
    print(f"{failed} of {len(rows)} bars failed" if failed else f"all {len(rows)} bars passed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
