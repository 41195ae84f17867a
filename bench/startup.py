"""Start-up time of the command line, against what Python needs to import its libraries.

The three bars of a usable command line, each timed side by side with its reference (the
command and the reference alternate, so both see the same machine):

(a) ``utpp --help`` and ``utpp simulate`` of a refused (invalid) experiment file: within
    1.5x of ``python -c "import numpy"``. Neither may import numba, scipy or matplotlib.
(b) a warm one-run ``utpp simulate`` of the paper's circle (the bundled paper_circle_utpp.toml
    with ``[simulation] runs = 1``, ``--trajectories none``): within 0.6 s of
    ``python -c "import numba, matplotlib.pyplot"``.
(c) the same command on an empty numba cache: within 25 s, and it says on stderr that it
    compiles.

Times are wall-clock medians of ``--runs`` runs (default 5) of each command in a fresh
process; the CPU time of the child processes is shown too (on a busy machine it moves less
than the wall time). (c) runs ``--cold-runs`` times (default 1), each in a new empty
temporary ``NUMBA_CACHE_DIR``; (b) then uses the last of these caches, so the user's own
numba cache is neither read nor written nor deleted. Every command runs once before it is
timed (Python writes its bytecode caches; ``PYTHONDONTWRITEBYTECODE`` is removed from the
children's environment so that they can).

Usage: ``python bench/startup.py [--runs N] [--cold-runs N] [--no-cold]``, from the
repository with its environment active (``utpp`` next to ``sys.executable``, or
``python -m utpp.cli``). Exits 1 if a bar fails.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from utpp.sim.examples import EXAMPLES

EXAMPLE = EXAMPLES / "paper_circle_utpp.toml"

HELP_RATIO = 1.5  # bar (a): at most this times the numpy import
WARM_EXTRA = 0.6  # bar (b): at most this many seconds more than the numba + matplotlib import
COLD_LIMIT = 25.0  # bar (c): seconds on an empty numba cache
HEAVY = ("numba", "scipy", "matplotlib")  # what bar (a) must not import


@dataclass
class Timing:
    """Wall and child CPU times [s] of repeated runs of one command, and its last run."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    last: subprocess.CompletedProcess[str] | None = None

    def add(self, cmd: list[str], env: dict[str, str]) -> None:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        self.last = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        self.wall.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        self.cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)

    @property
    def median(self) -> float:
        return statistics.median(self.wall)

    def show(self, digits: int = 3) -> str:
        return f"{self.median:.{digits}f} ({statistics.median(self.cpu):.{digits}f})"

    @property
    def code(self) -> int:
        assert self.last is not None
        return self.last.returncode

    def says_compiling(self) -> bool:
        return self.last is not None and re.search(r"compil", self.last.stderr, re.I) is not None


@dataclass
class Row:
    """One line of the table."""

    bar: str
    time: str
    reference: str
    result: str
    limit: str
    passed: bool


def utpp_command() -> list[str]:
    """The console script next to this interpreter, else ``python -m utpp.cli``."""
    script = Path(sys.executable).with_name("utpp")
    return [str(script)] if script.exists() else [sys.executable, "-m", "utpp.cli"]


def child_env(**extra: str) -> dict[str, str]:
    """This environment for the children, with bytecode caches allowed and a file backend."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["MPLBACKEND"] = "Agg"
    env.update(extra)
    return env


def side_by_side(
    cmd: list[str], ref: list[str], env: dict[str, str], runs: int
) -> tuple[Timing, Timing]:
    """``runs`` alternating runs of ``cmd`` and ``ref``, after one untimed run of each."""
    command, reference = Timing(), Timing()
    Timing().add(cmd, env)
    Timing().add(ref, env)
    for _ in range(runs):
        command.add(cmd, env)
        reference.add(ref, env)
    return command, reference


def write_experiments(folder: Path) -> tuple[Path, Path]:
    """The paper's circle with one run, and a copy of it that the schema refuses."""
    raw = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    raw["simulation"]["runs"] = 1
    good = folder / "circle_one_run.toml"
    good.write_text(tomli_w.dumps(raw), encoding="utf-8")
    raw["road"]["radius"] = -5.0  # refused: must be > 0
    bad = folder / "circle_refused.toml"
    bad.write_text(tomli_w.dumps(raw), encoding="utf-8")
    return good, bad


def heavy_imports(cli_args: list[str], env: dict[str, str]) -> list[str]:
    """Which of :data:`HEAVY` ``utpp cli_args`` imports."""
    probe = (
        "import sys\nfrom utpp.cli import main\ntry:\n    main(sys.argv[1:])\n"
        "except SystemExit:\n    pass\n"
        f"print('imports:', *(m for m in {HEAVY!r} if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, *cli_args], env=env, capture_output=True, text=True
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("imports:")]
    return lines[-1].split()[1:] if lines else ["?"]


def bar_a(utpp: list[str], bad: Path, out: Path, runs: int) -> list[Row]:
    """(a) ``--help`` and a refused file against ``python -c "import numpy"``."""
    env = child_env()
    rows = []
    for label, cli_args, expected in (
        ("utpp --help", ["--help"], 0),
        ("utpp simulate <refused file>", ["simulate", str(bad), "--out", str(out)], 2),
    ):
        cmd, ref = side_by_side(
            [*utpp, *cli_args], [sys.executable, "-c", "import numpy"], env, runs
        )
        heavy = heavy_imports(cli_args, env)
        ratio = cmd.median / ref.median
        result = f"{ratio:.2f}x"
        result += "" if cmd.code == expected else f", exit {cmd.code} != {expected}"
        result += f", imports {' '.join(heavy)}" if heavy else ""
        passed = ratio <= HELP_RATIO and cmd.code == expected and not heavy
        rows.append(
            Row(
                f"(a) {label}",
                cmd.show(),
                f"{ref.show()} import numpy",
                result,
                f"<= {HELP_RATIO:g}x",
                passed,
            )
        )
    return rows


def bar_c(simulate: list[str], out: Path, caches: list[Path], runs: int) -> Row:
    """(c) ``simulate`` on empty numba caches (new temporary folders, appended to ``caches``)."""
    cold = Timing()
    says = True
    for i in range(runs):
        caches.append(Path(tempfile.mkdtemp(prefix="utpp-numba-cache-")))
        cold.add(
            [*simulate, "--out", str(out / str(i))], child_env(NUMBA_CACHE_DIR=str(caches[-1]))
        )
        if cold.code != 0:
            raise SystemExit(f"the run on an empty cache failed (exit {cold.code})")
        says = says and cold.says_compiling()
    result = f"{cold.median:.1f} s" + ("" if says else ", no compile notice on stderr")
    passed = cold.median <= COLD_LIMIT and says
    return Row(
        "(c) simulate circle, empty cache",
        cold.show(1),
        "-",
        result,
        f"<= {COLD_LIMIT:g} s",
        passed,
    )


def bar_b(simulate: list[str], out: Path, cache: Path, runs: int) -> Row:
    """(b) a warm ``simulate`` (numba cache ``cache``) against the numba + pyplot import."""
    cmd, ref = side_by_side(
        [*simulate, "--out", str(out)],
        [sys.executable, "-c", "import numba, matplotlib.pyplot"],
        child_env(NUMBA_CACHE_DIR=str(cache)),
        runs,
    )
    extra = cmd.median - ref.median
    again = cmd.says_compiling()
    result = f"{extra:+.3f} s" + (", compiled again" if again else "")
    passed = extra <= WARM_EXTRA and cmd.code == 0 and not again
    return Row(
        "(b) simulate circle runs=1, warm",
        cmd.show(),
        f"{ref.show()} import numba, matplotlib.pyplot",
        result,
        f"<= +{WARM_EXTRA:g} s",
        passed,
    )


def print_table(rows: list[Row]) -> None:
    head = ("bar", "time [s] (cpu)", "reference [s] (cpu)", "result", "limit", "")
    table = [
        head,
        *[
            (r.bar, r.time, r.reference, r.result, r.limit, "PASS" if r.passed else "FAIL")
            for r in rows
        ],
    ]
    widths = [max(len(line[i]) for line in table) for i in range(len(head))]
    for line in table:
        print("  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="timed runs per command (5)")
    parser.add_argument("--cold-runs", type=int, default=1, help="runs on an empty cache (1)")
    parser.add_argument("--no-cold", action="store_true", help="skip (c); (b) warms its cache")
    args = parser.parse_args()
    utpp = utpp_command()
    work = Path(tempfile.mkdtemp(prefix="utpp-startup-"))
    caches: list[Path] = []
    load = os.getloadavg()[0]
    try:
        good, bad = write_experiments(work)
        simulate = [*utpp, "simulate", str(good), "--trajectories", "none"]
        rows = bar_a(utpp, bad, work / "a", args.runs)
        if not args.no_cold:
            rows.append(bar_c(simulate, work / "c", caches, args.cold_runs))
        else:  # bar_b's first (untimed) run fills a new cache
            caches.append(Path(tempfile.mkdtemp(prefix="utpp-numba-cache-")))
        rows.append(bar_b(simulate, work / "b", caches[-1], args.runs))
    finally:
        shutil.rmtree(work, ignore_errors=True)
        for cache in caches:  # only the temporary caches made here
            shutil.rmtree(cache, ignore_errors=True)
    print_table(rows)
    print(
        f"medians of {args.runs} runs ({args.cold_runs} on an empty cache); load average "
        f"{load:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    return 0 if all(r.passed for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
