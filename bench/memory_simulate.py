"""Peak memory and time split of ``utpp simulate --trajectories none`` on 10,000 x 300 runs.

Run with ``python bench/memory_simulate.py [--runs N] [--steps N] [--repeat N]``.

The command: ``utpp simulate FILE --out TMP --trajectories none --quiet`` on
the bundled ``paper_circle_utpp.toml`` (UTPP on the paper's circle with the paper's noise) with
``runs = 10000`` and ``steps = 300`` (a resolved copy of the file in a temporary folder: the
command has no ``--runs``). It writes ``metrics.csv`` and ``summary.json`` of every run and
``simulation.png``, which draws the first 50 runs.

1. Peak memory: the console script as a user runs it, in a subprocess; its peak resident set
   is ``ru_maxrss`` of that one child (``os.wait4``). Bar: < 320 MB (MiB). A first, unmeasured
   run warms numba's cache and the file system.
2. Time split: the same command through ``utpp.cli.main`` in a child that times, around every
   call of the compiled loop (``simulate_runs`` of ``utpp.kernels.loop``, found through the
   module of ``utpp.sim.simulate``), the wall and CPU seconds (all threads) spent in it, and those
   until ``main`` was entered (imports). The parent measures the whole command's wall time
   from spawn to exit and its CPU time (``os.wait4``); the rest is the interpreter's start-up,
   reading the file, building the road, the metrics' summary, the outputs and the figure. The
   share outside the kernel is reported in both (no bar: on a shared machine the kernel's
   threads compete with other work, so the wall share moves run to run and the CPU share is
   the steadier figure; the run of median wall share of ``--repeat`` runs is shown).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
UTPP_CMD = Path(sys.executable).with_name("utpp")
MEMORY_BAR = 320 * 2**20

TIMED_CHILD = textwrap.dedent(
    """
    import json, sys, time
    began, began_cpu = time.perf_counter(), time.process_time()
    from types import ModuleType
    import utpp
    from utpp.cli import main

    import utpp.sim.simulate as sim
    holder = next(v for v in vars(sim).values()
                  if isinstance(v, ModuleType) and hasattr(v, "simulate_runs"))
    kernel = holder.simulate_runs
    spent = [0.0, 0.0, 0, 0.0]  # wall, CPU (all threads), calls, the first call's wall

    def timed(*args):
        t, c = time.perf_counter(), time.process_time()
        try:
            return kernel(*args)
        finally:
            spent[0] += time.perf_counter() - t
            spent[1] += time.process_time() - c
            spent[2] += 1
            if spent[2] == 1:  # numba loads the compiled code from its cache here
                spent[3] = spent[0]

    holder.simulate_runs = timed
    entered, entered_cpu = time.perf_counter() - began, time.process_time() - began_cpu
    code = main(sys.argv[2:])
    with open(sys.argv[1], "w") as fh:
        json.dump({"imports": entered, "imports_cpu": entered_cpu, "kernel": spent[0],
                   "kernel_cpu": spent[1], "calls": spent[2], "first": spent[3]}, fh)
    sys.exit(code)
    """
)


def mib(n: float) -> str:
    return f"{n / 2**20:,.1f} MiB"


def flags(toml: Path, out: Path) -> list[str]:
    """The command's arguments."""
    return ["simulate", str(toml), "--out", str(out), "--trajectories", "none", "--quiet"]


def command(toml: Path, out: Path) -> list[str]:
    """The console script (``-m utpp.cli`` where there is none) with the command's flags."""
    exe = [str(UTPP_CMD)] if UTPP_CMD.exists() else [sys.executable, "-m", "utpp.cli"]
    return [*exe, *flags(toml, out)]


def run_measured(argv: list[str]) -> tuple[float, float, int]:
    """Run ``argv``; its wall time [s], CPU time (user + system) [s] and peak RSS [bytes]."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    began = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()  # small: an error message at most
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - began
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited with {proc.returncode}: "
                           f"{err.decode(errors='replace').strip()[-500:]}")  # fmt: skip
    scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: bytes on macOS, KiB on Linux
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * scale


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000, help="runs (default 10000)")
    parser.add_argument("--steps", type=int, default=300, help="steps (default 300)")
    parser.add_argument("--repeat", type=int, default=3, help="measured runs of each kind")
    args = parser.parse_args()
    overrides = {"simulation.runs": args.runs, "simulation.steps": args.steps}
    config = apply_overrides(load_config(CIRCLE), overrides)
    name = f"utpp simulate (paper circle, UTPP, {args.runs:,} runs x {args.steps} steps)"
    print("| measurement | value | bar | result |")
    print("|---|---:|---:|---|")
    with tempfile.TemporaryDirectory(prefix="utpp-bench-") as tmp:
        toml = Path(tmp) / "circle.toml"
        toml.write_text(dump_config(config), encoding="utf-8")
        try:
            run_measured(command(toml, Path(tmp) / "warm"))  # numba's cache, the page cache
            peaks, walls, cpus = [], [], []
            for i in range(args.repeat):
                wall, cpu, peak = run_measured(command(toml, Path(tmp) / f"rss{i}"))
                peaks.append(peak)
                walls.append(wall)
                cpus.append(cpu)
        except RuntimeError as exc:
            print(f"| {name}: peak RSS | error: {exc} | < 320 MiB | FAIL |")
            print("1 bar: failed")
            return
        peak = max(peaks)
        ok = peak < MEMORY_BAR
        print(f"| {name} --trajectories none: peak RSS (max of {args.repeat}) | {mib(peak)} "
              f"| < 320 MiB | {'pass' if ok else 'FAIL'} |")  # fmt: skip
        print(f"| ... wall time, median | {statistics.median(walls):.2f} s "
              f"(CPU {statistics.median(cpus):.2f} s) | | |")  # fmt: skip
        splits = []
        for i in range(args.repeat):
            report = Path(tmp) / f"split{i}.json"
            argv = [sys.executable, "-c", TIMED_CHILD, str(report)]
            argv += flags(toml, Path(tmp) / f"split{i}")
            try:
                wall, cpu, _ = run_measured(argv)
            except RuntimeError as exc:
                print(f"| time split | error: {exc} | | |")
                break
            splits.append({**json.loads(report.read_text()), "wall": wall, "cpu": cpu})
        if splits:
            mid = sorted(splits, key=lambda s: (s["wall"] - s["kernel"]) / s["wall"])
            s = mid[len(mid) // 2]
            outside = s["wall"] - s["kernel"]
            print(f"| ... time outside the kernel (median of {len(splits)}) | {outside:.2f} s of "
                  f"{s['wall']:.2f} s ({outside / s['wall']:.0%}) | | |")  # fmt: skip
            cpu_out = s["cpu"] - s["kernel_cpu"]
            print(f"| ... CPU time outside the kernel (same run) | {cpu_out:.2f} s of "
                  f"{s['cpu']:.2f} s ({cpu_out / s['cpu']:.0%}) | | |")  # fmt: skip
            print(f"| ... in the compiled loop ({s['calls']} chunk calls) | {s['kernel']:.2f} s "
                  f"(CPU {s['kernel_cpu']:.2f} s; the first call, which loads the code from "
                  f"numba's cache, {s['first']:.2f} s) | | |")  # fmt: skip
            print(f"| ... imports, until `main` | {s['imports']:.2f} s "
                  f"(CPU {s['imports_cpu']:.2f} s) | | |")  # fmt: skip
            rest, rest_cpu = outside - s["imports"], cpu_out - s["imports_cpu"]
            print(f"| ... the rest (start-up, road, summary, outputs, figure) | {rest:.2f} s "
                  f"(CPU {rest_cpu:.2f} s) | | |")  # fmt: skip
    print("1 bar: " + ("passed" if ok else "failed"))


if __name__ == "__main__":
    main()
