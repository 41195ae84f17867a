"""Closed-loop throughput of ``utpp.sim.simulate``, as ratios to the scalar-Python reference.

Run with ``python bench/throughput.py [--repeat N]``. Each case is an experiment file with
dotted overrides (as ``utpp compare``'s specs), run as
``simulate(**build_experiment(config).simulate_kwargs(), trajectories=False)`` with
2000 runs x 300 steps: metrics only, on all cores. One small call (16 runs x 3 steps) warms
up each case first, so numba's compilation or cache load is excluded; the figure is the best
of ``--repeat`` timed calls. It is divided by the run-steps per second of the plain scalar
Python transcription of UTPP on the paper's circle (``bench/reference.py``), measured in the
same process before and after the table (their mean), because the two cores are shared and
absolute numbers are noisy. The bars are those of the issue "One compiled closed loop".

The first case is also timed end to end through the command line, ``utpp simulate FILE
--out DIR --trajectories none``, in-process (``utpp.cli.main``, warm: a first call is not
timed) on a copy of the case's resolved configuration with the same runs and steps. That
figure includes reading the OpenDRIVE file, the trajectories the command keeps in memory,
its metrics, ``summary.json`` and the figure ``simulation.png``; it has no bar.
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
    ("curves.xodr lane -1, UTPP, exact look-ahead", CURVES, {}, 40.0),
    (
        "curves.xodr lane -1, UTPP, osculating",
        CURVES,
        {"controller.lookahead_point": "osculating"},
        40.0,
    ),
    ("curves.xodr lane -1, PP", CURVES, {"controller.type": "pp"}, 100.0),
    ("paper circle, Stanley", CIRCLE, {"controller.type": "stanley"}, 100.0),
    ("paper circle, UTPP, measurement model + UKF", CIRCLE, UKF, 15.0),
    (
        "paper circle, mc-pp, 100 samples",
        CIRCLE,
        {"controller.type": "mc-pp", "controller.samples": 100},
        3.0,
    ),
    ("paper circle, UTPP", CIRCLE, {}, 75.0),
]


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


def cli_rate(path: Path, repeat: int) -> tuple[float, float]:
    """``utpp simulate`` end to end on ``path`` resized to ``RUNS`` x ``STEPS``: (wall [s],
    run-steps/s), best of ``repeat`` after one untimed call."""
    config = apply_overrides(
        load_config(path), {"simulation.runs": RUNS, "simulation.steps": STEPS}
    )
    with tempfile.TemporaryDirectory(prefix="utpp-bench-") as tmp:
        toml = Path(tmp) / "case.toml"
        toml.write_text(dump_config(config), encoding="utf-8")
        calls = iter(range(repeat + 1))

        def call() -> None:
            argv = ["simulate", str(toml), "--out", f"{tmp}/out{next(calls)}"]
            with contextlib.redirect_stdout(io.StringIO()):
                code = utpp_main([*argv, "--trajectories", "none"])
            if code != 0:
                raise RuntimeError(f"utpp {' '.join(argv)} exited with {code}")

        call()
        wall = best_time(call, repeat)
    return wall, RUNS * STEPS / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed calls per case (best of)")
    parser.add_argument("--seconds", type=float, default=1.0, help="reference timing [s]")
    args = parser.parse_args()
    repeat = max(1, args.repeat)

    print(
        f"throughput: {RUNS} runs x {STEPS} steps, metrics only, {numba.get_num_threads()} threads"
    )
    ref_before = reference.steps_per_second(args.seconds)
    rows = []
    for name, path, overrides, bar in CASES:
        try:
            rate = simulate_rate(case_kwargs(path, overrides), repeat)
        except Exception as exc:  # report and go on: the other cases still mean something
            rows.append((name, None, bar, f"{type(exc).__name__}: {exc}"))
            continue
        rows.append((name, rate, bar, ""))
    try:
        cli_wall, cli = cli_rate(CURVES, repeat)
        cli_error = ""
    except Exception as exc:
        cli_wall, cli, cli_error = math.nan, math.nan, f"{type(exc).__name__}: {exc}"
    ref_after = reference.steps_per_second(args.seconds)
    ref = reference.bracketed_rate(ref_before, ref_after)
    print()
    print("| case | run-steps/s | ratio | bar | result |")
    print("|---|---:|---:|---:|---|")
    failed = 0
    for name, rate, bar, error in rows:
        if rate is None:
            failed += 1
            print(f"| {name} | - | - | >= {bar:g}x | FAIL (error: {error}) |")
            continue
        ratio = rate / ref
        ok = ratio >= bar
        failed += not ok
        print(f"| {name} | {rate:,.0f} | {ratio:.1f}x | >= {bar:g}x | {'pass' if ok else 'FAIL'} |")
    if cli_error:
        print(f"| `utpp simulate` end to end, case 1 | - | - | (none) | error: {cli_error} |")
    else:
        print(
            f"| `utpp simulate` end to end, case 1 ({cli_wall:.2f} s) | {cli:,.0f} | "
            f"{cli / ref:.1f}x | (none) | - |"
        )
    print()
    print(
        "`utpp simulate ... --trajectories none` on curves_utpp.toml resized to "
        f"{RUNS} x {STEPS}, in-process, warm: it also reads the OpenDRIVE file, keeps the "
        "trajectories, computes the metrics from them and writes summary.json, metrics.csv "
        "and simulation.png"
    )
    print(f"{failed} of {len(rows)} bars failed" if failed else f"all {len(rows)} bars passed")


if __name__ == "__main__":
    main()
