"""Peak memory of a 100,000-run UTPP batch, and the warm start of ``utpp simulate``.

Run with ``python bench/memory.py [--runs N] [--steps N]``.

1. Peak memory: a fresh Python process imports utpp, builds ``examples/curves_utpp.toml``
   (UTPP on esmini's curves.xodr lane -1), warms the compiled loop up with a 16-run call,
   then runs ``simulate(..., runs=100_000, trajectories=False)`` (metrics only, whose memory
   does not grow with the steps; ``--steps``, default 100, keeps the batch short). The bar
   is on the child's whole peak resident set, its ``VmHWM`` from ``/proc/self/status``
   (imports, compiled code and the batch; ``ru_maxrss`` of ``RUSAGE_CHILDREN`` is printed
   beside it). The batch's own peak is measured too, after resetting the high-water mark
   (``/proc/self/clear_refs``, Linux). Bar: < 2 GiB.
2. Warm start: ``.venv/bin/utpp simulate FILE --out TMP --trajectories none`` as a
   subprocess, on ``examples/curves_utpp.toml`` with ``runs = 1`` (a copy of its resolved
   configuration in a temporary folder: the command has no ``--runs``), run twice; the second
   run's wall time is the figure (numba's cache and the file system are warm). It includes the
   interpreter's start-up, the imports, reading the OpenDRIVE file, the run to the end of the
   road and writing the outputs and figure. Bar: < 2 s.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
CURVES = EXAMPLES / "curves_utpp.toml"
UTPP_CMD = Path(sys.executable).with_name("utpp")
MEMORY_BAR = 2 * 1024**3
START_BAR = 2.0

CHILD = textwrap.dedent(
    """
    import json, sys, time
    from utpp.sim.config import load_config
    from utpp.sim.experiment import build_experiment
    from utpp.sim.simulate import simulate

    def hwm():
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
        return -1

    def reset_hwm():
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
            return True
        except OSError:
            return False

    path, runs, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    kwargs = build_experiment(load_config(path)).simulate_kwargs()
    imported = hwm()
    simulate(**{**kwargs, "runs": 16, "steps": 3}, trajectories=False)  # warm-up
    warm = hwm()
    with open("/proc/self/status") as f:
        rss = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmRSS:"))
    reset = reset_hwm()
    began = time.perf_counter()
    m = simulate(**{**kwargs, "runs": runs, "steps": steps}, trajectories=False)
    elapsed = time.perf_counter() - began
    batch = hwm()
    print(json.dumps(dict(imported=imported, warm=warm, rss_before=rss, reset=reset,
                          batch=batch, elapsed=elapsed, runs=m.runs)))
    """
)


def mib(n: float) -> str:
    return f"{n / 2**20:,.0f} MiB"


def peak_memory(runs: int, steps: int) -> dict[str, float]:
    """Run the child; its report plus ``maxrss`` (RUSAGE_CHILDREN) [bytes]."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(CURVES), str(runs), str(steps)],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"child exited with {out.returncode}: {out.stderr.strip()[-500:]}")
    report = json.loads(out.stdout.strip().splitlines()[-1])
    report["maxrss"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    return report


def warm_start() -> tuple[float, float, str]:
    """Wall times [s] of the first and second ``utpp simulate`` of a 1-run copy of the file,
    and the command line."""
    config = apply_overrides(load_config(CURVES), {"simulation.runs": 1})
    with tempfile.TemporaryDirectory(prefix="utpp-bench-") as tmp:
        toml = Path(tmp) / "curves_1run.toml"
        toml.write_text(dump_config(config), encoding="utf-8")
        walls = []
        for i in range(2):
            argv = [str(UTPP_CMD), "simulate", str(toml), "--out", f"{tmp}/out{i}"]
            argv += ["--trajectories", "none"]
            began = time.perf_counter()
            done = subprocess.run(argv, capture_output=True, text=True, check=False)
            walls.append(time.perf_counter() - began)
            if done.returncode != 0:
                raise RuntimeError(f"{' '.join(argv)} exited with {done.returncode}: "
                                   f"{done.stderr.strip()[-500:]}")  # fmt: skip
    shown = f"utpp simulate {CURVES.relative_to(ROOT)} (runs = 1) --out TMP --trajectories none"
    return walls[0], walls[1], shown


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100_000, help="runs of the batch")
    parser.add_argument("--steps", type=int, default=100, help="steps of the batch")
    args = parser.parse_args()

    print("| measurement | value | bar | result |")
    print("|---|---:|---:|---|")
    failed = 0
    try:
        r = peak_memory(args.runs, args.steps)
        ok = r["batch"] < MEMORY_BAR and r["warm"] < MEMORY_BAR
        peak = max(r["warm"], r["batch"])
        failed += not ok
        name = f"{args.runs:,}-run x {args.steps} UTPP batch, curves.xodr lane -1, metrics only"
        print(f"| {name}: child's peak RSS | {mib(peak)} | < 2 GiB | {'pass' if ok else 'FAIL'} |")
        print(f"| ... of which after imports and building the road | {mib(r['imported'])} | | |")
        print(f"| ... after the warm-up call | {mib(r['warm'])} | | |")
        if r["reset"]:
            grew = r["batch"] - r["rss_before"]
            print(f"| ... the batch's own peak (VmHWM reset before it) | {mib(r['batch'])} "
                  f"(+{mib(grew)} over the RSS before) | | |")  # fmt: skip
        print(f"| ... ru_maxrss of RUSAGE_CHILDREN | {mib(r['maxrss'])} | | |")
        print(
            f"| ... batch time | {r['elapsed']:.1f} s "
            f"({args.runs * args.steps / r['elapsed']:,.0f} run-steps/s) | | |"
        )
    except (RuntimeError, ValueError) as exc:
        failed += 1
        print(f"| peak memory of the batch | error: {exc} | < 2 GiB | FAIL |")
    try:
        first, second, shown = warm_start()
        ok = second < START_BAR
        failed += not ok
        print(f"| `{shown}`, second run (warm) | {second:.2f} s | < {START_BAR:g} s "
              f"| {'pass' if ok else 'FAIL'} |")  # fmt: skip
        print(f"| ... first run | {first:.2f} s | | |")
    except RuntimeError as exc:
        failed += 1
        print(f"| warm start of utpp simulate | error: {exc} | < {START_BAR:g} s | FAIL |")
    print("2 bars: " + (f"{failed} failed" if failed else "both passed"))


if __name__ == "__main__":
    main()
