"""Smoke test of the installed package: build the wheel, install it into a fresh virtual
environment outside the checkout, and run every ``utpp`` command on the bundled examples from
an empty folder, checking what each writes.

    python tools/smoke.py [--python python3.13 ...] [--keep] [--only-wheel] [--no-studies]
                          [--quick]

Only the standard library is used here, so any Python >= 3.11 runs the script; ``--python``
is the interpreter of the fresh environment (default: the one running this script). Given
several interpreters (``--python python3.11 python3.13``), the script runs one smoke test per
interpreter at the same time, each in its own process and temporary folder (a smoke test
compiles on one core), prints each one's report whole when it ends, and fails if any fails.
Every step is timed and reported as ``ok`` or ``FAIL <step>: <why>``; the script goes on after
a failed step where it can and exits 1 if any step failed. pip's cache is used as usual, so a
second run installs without downloading. ``--no-studies`` leaves out the two long studies
(``study --regimes --quick`` and ``baselines``, which compile many cases: about 40 % of the
smoke test's CPU time); ``make test`` passes it. ``--quick`` runs only what shows that the
wheel works on an interpreter: ``utpp --version``, ``utpp examples``, and one example written
out and simulated (CI's check of the Python versions between the oldest and the newest,
whose smoke tests run every step).
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE_DATA = ROOT / "src" / "utpp" / "data"
EXTRAS = "maps,ros"  # the CommonRoad and Lanelet2 examples, and utpp replay (rosbags)
PREFIX = "utpp-smoke-"  # every temporary folder of the script starts with this


class StepFailed(Exception):
    """A check of a step did not hold; the message says what."""


class Smoke:
    """The steps, their timings and failures, and the paths they share."""

    def __init__(self, tmp: Path, python: str) -> None:
        self.tmp = tmp
        self.python = python
        self.venv = tmp / "venv"
        self.work = tmp / "work"  # the empty folder every command runs in
        self.results: list[tuple[str, bool, float, str]] = []
        self.experiments: dict[str, Path] = {}  # example name -> its written experiment file
        self.result_folders: list[Path] = []

    # -- running ------------------------------------------------------------------------------

    def step(self, name: str, body: Callable[[], str | None]) -> bool:
        """Run one step; record its time and outcome; never raise."""
        start, cpu = time.perf_counter(), _children_cpu()
        try:
            note = body() or ""
            ok = True
        except StepFailed as exc:
            note, ok = str(exc), False
        except Exception as exc:  # a bug of this script or an unexpected failure: report it
            note, ok = f"{type(exc).__name__}: {exc}", False
        took, cpu = time.perf_counter() - start, _children_cpu() - cpu
        self.results.append((name, ok, took, note))
        status = "ok  " if ok else "FAIL"
        line = f"[{status}] {name} ({took:.1f} s, {cpu:.1f} s CPU)"
        if note:
            line += f": {note}" if ok else f"\n       FAIL {name}: {note}"
        print(line, flush=True)
        return ok

    def env(self) -> dict[str, str]:
        """The commands' environment: the fresh venv first on PATH, no checkout on sys.path."""
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env["PATH"] = f"{self.venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        env["VIRTUAL_ENV"] = str(self.venv)
        env["MPLBACKEND"] = "Agg"
        return env

    def run(
        self, args: Sequence[str | Path], *, expect: int = 0, cwd: Path | None = None
    ) -> subprocess.CompletedProcess[str]:
        """Run a command in the work folder; fail the step on another exit code."""
        argv = [str(a) for a in args]
        done = subprocess.run(
            argv,
            cwd=cwd or self.work,
            env=self.env(),
            capture_output=True,
            text=True,
            check=False,
        )
        if done.returncode != expect:
            tail = (done.stderr.strip() or done.stdout.strip()).splitlines()[-8:]
            shown = "\n         ".join(tail)
            raise StepFailed(
                f"`{' '.join(argv)}` exited {done.returncode}, expected {expect}:\n         {shown}"
            )
        return done

    def utpp(self, *args: str | Path, expect: int = 0) -> subprocess.CompletedProcess[str]:
        return self.run([self.venv / "bin" / "utpp", *args], expect=expect)

    def vpython(self, code: str) -> str:
        return self.run([self.venv / "bin" / "python", "-c", code]).stdout

    # -- the build and the environment --------------------------------------------------------

    def build(self) -> str:
        self.run([self.python, "-m", "venv", self.venv], cwd=self.tmp)
        dist = self.tmp / "dist"
        self.run(
            [self.venv / "bin" / "python", "-m", "pip", "wheel", "--quiet", "--no-deps",
             "-w", dist, ROOT],
            cwd=self.tmp,
        )  # fmt: skip
        wheels = sorted(dist.glob("utpp-*.whl"))
        if len(wheels) != 1:
            raise StepFailed(f"expected one utpp wheel in {dist}, found {wheels}")
        self.wheel = wheels[0]
        return self.wheel.name

    def check_wheel(self) -> str:
        names = set(zipfile.ZipFile(self.wheel).namelist())
        missing = []
        if "utpp/py.typed" not in names:
            missing.append("utpp/py.typed")
        shipped = [
            p for p in SOURCE_DATA.rglob("*") if p.is_file() and "__pycache__" not in p.parts
        ]
        for p in shipped:
            name = "utpp/data/" + p.relative_to(SOURCE_DATA).as_posix()
            if name not in names:
                missing.append(name)
        if missing:
            raise StepFailed(f"the wheel lacks {len(missing)} files: {', '.join(missing[:10])}")
        stray = [n for n in names if n.startswith(("tests/", "bench/", "docs/", "tools/"))]
        if stray:
            raise StepFailed(f"the wheel carries files outside the package: {stray[:5]}")
        return f"py.typed and all {len(shipped)} data files; {len(names)} entries"

    def install(self) -> str:
        self.run(
            [self.venv / "bin" / "python", "-m", "pip", "install", "--quiet",
             f"{self.wheel}[{EXTRAS}]"],
            cwd=self.tmp,
        )  # fmt: skip
        where = self.vpython(
            "import utpp, sys; print(utpp.__file__); print(sys.version.split()[0])"
        )
        location, version = where.split()
        if not Path(location).is_relative_to(self.venv):
            raise StepFailed(f"utpp imports from {location}, not from the fresh environment")
        return f"Python {version}, utpp from {Path(location).parent}"

    # -- the commands -------------------------------------------------------------------------

    def version(self) -> str:
        expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
        out = self.utpp("--version").stdout.strip()
        if out != f"utpp {expected}":
            raise StepFailed(f"printed {out!r}, expected 'utpp {expected}'")
        return out

    def bundled_names(self) -> list[str]:
        return sorted(p.stem for p in (SOURCE_DATA / "examples").glob("*.toml"))

    def list_examples(self) -> str:
        out = self.utpp("examples").stdout
        listed = {line.split()[0] for line in out.splitlines() if line.strip()}
        missing = [n for n in self.bundled_names() if n not in listed]
        if missing:
            raise StepFailed(f"not listed: {missing}; printed:\n{out}")
        return f"{len(self.bundled_names())} examples listed"

    def warmup(self) -> str:
        out = self.utpp("warmup").stdout.strip().splitlines()
        cases = [line for line in out[:-1] if re.fullmatch(r".+: \d+\.\d s", line)]
        names = {line.split(":")[0] for line in cases}
        missing = [n for n in self.bundled_names() if f"example {n}" not in names]
        if missing or not re.fullmatch(rf"{len(cases)} cases ready in \d+\.\d s", out[-1]):
            raise StepFailed(f"not warmed up: {missing}; printed:\n" + "\n".join(out))
        return out[-1]

    def write_example(self, name: str) -> str:
        out = self.work / "examples" / name
        self.utpp("examples", name, "--out", out)
        path = out / f"{name}.toml"
        nonempty(path)
        table = tomllib.loads(path.read_text())
        referenced = table["road"].get("file")
        if referenced is not None:
            if Path(referenced).is_absolute():
                raise StepFailed(f"{path} refers to {referenced} by an absolute path")
            nonempty(path.parent / referenced)
        self.experiments[name] = path
        return f"{path.relative_to(self.work)}" + (f" + {referenced}" if referenced else "")

    def copy_example(self, name: str) -> None:
        """The experiment file and the maps as the installed package holds them (used when
        ``utpp examples NAME --out`` failed, so the later steps still run)."""
        data = Path(self.vpython("from utpp.sim.examples import DATA; print(DATA)").strip())
        root = self.work / "installed-data"
        if not root.exists():
            shutil.copytree(data, root)
        self.experiments[name] = root / "examples" / f"{name}.toml"

    def shrink(self, name: str, runs: int, steps: int) -> Path:
        """A copy of the example with ``[simulation] runs`` and ``steps`` set, next to it."""
        path = self.experiments[name]
        lines, section = [], ""
        for line in path.read_text().splitlines():
            head = re.match(r"\s*\[([^\]]+)\]", line)
            if head:
                section = head.group(1).strip()
            elif section == "simulation":
                line = re.sub(r"^(\s*runs\s*=\s*)\d+", rf"\g<1>{runs}", line)
                line = re.sub(r"^(\s*steps\s*=\s*)\d+", rf"\g<1>{steps}", line)
            lines.append(line)
        small = path.with_name(f"{name}_small.toml")
        small.write_text("\n".join(lines) + "\n")
        sim = tomllib.loads(small.read_text())["simulation"]
        if (sim.get("runs"), sim.get("steps")) != (runs, steps):
            raise StepFailed(f"could not set runs/steps in {small}: {sim}")
        return small

    def simulate(self, name: str) -> str:
        runs = 2
        config = self.shrink(name, runs, 30)
        out = self.work / "results" / f"simulate_{name}"
        self.utpp("simulate", config, "--out", out, "--quiet")
        self.result_folders.append(out)
        for f in ("config.toml", "summary.json"):
            nonempty(out / f)
        rows = csv_rows(out / "metrics.csv")
        if name == "parallel_parking":  # one row per run and segment
            got = {r["run"] for r in rows}
            if got != {str(i) for i in range(runs)}:
                raise StepFailed(f"metrics.csv has runs {sorted(got)}, expected 0..{runs - 1}")
        elif len(rows) != runs:
            raise StepFailed(f"metrics.csv has {len(rows)} rows, expected {runs}")
        return f"{len(rows)} metric rows, {len(list(out.iterdir()))} files"

    def tracker(self, name: str) -> str:
        code = (
            "import math, sys, utpp\n"
            "t = utpp.Tracker.from_config(sys.argv[1])\n"
            "s = t.steer(t.start_pose)\n"
            "assert math.isfinite(s) and abs(s) < 1.6, s\n"
            "print(type(t.road).__name__, s)\n"
        )
        out = self.run([self.venv / "bin" / "python", "-c", code, self.experiments[name]])
        return out.stdout.strip()

    def bad_file(self) -> str:
        bad = self.work / "bad.toml"
        bad.write_text("[road]\ntype = 'no such road'\n[simulation\n")
        out = self.work / "results" / "bad"
        done = self.utpp("simulate", bad, "--out", out, expect=2)
        lines = done.stderr.strip().splitlines()
        if len(lines) != 1 or not lines[0].startswith("utpp: error:"):
            raise StepFailed(f"stderr should be one 'utpp: error:' line, got {done.stderr!r}")
        if out.exists():
            raise StepFailed(f"a refused file left {out}")
        return lines[0]

    def reproduce(self) -> str:
        out = self.work / "results" / "reproduce"
        self.utpp("reproduce", "--runs", "2", "--steps", "30", "--out", out, "--quiet")
        self.result_folders.append(out)
        return files_summary(out, minimum=3)

    def study(self) -> str:
        out = self.work / "results" / "study"
        self.utpp("study", "--runs", "2", "--sweep-runs", "2", "--out", out, "--quiet")
        self.result_folders.append(out)
        return files_summary(out, minimum=2)

    def regimes(self) -> str:
        out = self.work / "results" / "regimes"
        self.utpp("study", "--regimes", "--quick", "--out", out, "--quiet")
        self.result_folders.append(out)
        return files_summary(out, minimum=1)

    def baselines(self) -> str:
        out = self.work / "results" / "baselines"
        self.utpp(
            "baselines", "--runs", "2", "--curve-runs", "2", "--curve-steps", "101",
            "--out", out, "--quiet",
        )  # fmt: skip
        self.result_folders.append(out)
        nonempty(out / "baselines.md")
        return files_summary(out, minimum=2)

    def roads(self) -> str:
        maps = Path(self.vpython("from utpp.sim.examples import MAPS; print(MAPS)").strip())
        xodr = maps / "opendrive" / "esmini" / "curves.xodr"
        out = self.utpp("roads", xodr).stdout
        if not out.strip():
            raise StepFailed("printed nothing")
        lane = self.utpp("roads", xodr, "--road", "1", "--lane", "-1", "--csv").stdout
        rows = list(csv.reader(lane.splitlines()))
        if len(rows) < 10 or rows[0][:3] != ["s", "x", "y"]:
            raise StepFailed(f"--csv printed {len(rows)} rows, header {rows[:1]}")
        return f"{len(out.splitlines())} road lines, {len(rows) - 1} samples of lane -1"

    def compare(self) -> str:
        config = self.shrink("curves_utpp", 2, 30)
        out = self.work / "results" / "compare"
        self.utpp("compare", config, "--controllers", "pp,utpp", "--runs", "2",
                  "--out", out, "--quiet")  # fmt: skip
        self.result_folders.append(out)
        rows = csv_rows(out / "metrics.csv")
        if len(rows) != 4:
            raise StepFailed(f"metrics.csv has {len(rows)} rows, expected 2 controllers x 2 runs")
        self.compare_folder = out
        return files_summary(out, minimum=3)

    def report(self, folder: Path) -> str:
        self.utpp("report", folder, "--quiet")
        page = folder / "report.html"
        nonempty(page)
        text = page.read_text(errors="replace")
        if "<html" not in text.lower():
            raise StepFailed(f"{page} is no HTML page")
        return f"{page.stat().st_size} bytes"

    def moved_report(self) -> str:
        """A compare folder copied elsewhere, with its experiment inputs deleted."""
        moved = self.tmp / "moved" / "compare"
        shutil.copytree(self.compare_folder, moved)
        (moved / "report.html").unlink(missing_ok=True)
        shutil.rmtree(self.work / "examples", ignore_errors=True)
        shutil.rmtree(self.work / "installed-data", ignore_errors=True)
        return self.report(moved)

    def animate(self) -> str:
        gif = self.work / "results" / "compare.gif"
        self.utpp("animate", self.compare_folder, "--out", gif, "--max-frames", "10", "--quiet")
        nonempty(gif)
        if gif.read_bytes()[:6] not in (b"GIF87a", b"GIF89a"):
            raise StepFailed(f"{gif} is no GIF")
        return f"{gif.stat().st_size} bytes"

    def replay(self) -> str:
        # relative to the work folder, as a user types them: summary.json records the bag so
        toml = self.experiments["recorded_drive"].relative_to(self.work)
        out = self.work / "results" / "replay"
        self.utpp(
            "replay", toml.with_suffix(".bag"), toml, "--pose-topic", "/amcl_pose",
            "--path-topic", "/plan", "--command-topic", "/cmd", "--controllers", "pp,utpp",
            "--out", out, "--quiet",
        )  # fmt: skip
        self.result_folders.append(out)
        rows = csv_rows(out / "steering.csv")
        labels = {r.get("controller") for r in rows}
        if labels != {"pp", "utpp"} or len(rows) % 2:
            raise StepFailed(f"steering.csv has controllers {sorted(map(str, labels))}")
        self.report(out)
        return f"{len(rows) // 2} poses per controller, and its report"

    def sweep(self) -> str:
        config = self.shrink("paper_circle_utpp", 2, 30)
        out = self.work / "results" / "sweep"
        self.utpp(
            "sweep", config, "--param", "uncertainty.vehicle.sigma_y=0.05,0.1",
            "--controllers", "pp,utpp", "--runs", "2", "--workers", "1", "--out", out, "--quiet",
        )  # fmt: skip
        self.result_folders.append(out)
        rows = csv_rows(out / "sweep.csv")
        if not rows:
            raise StepFailed("sweep.csv has no rows")
        cells = {r.get("uncertainty.vehicle.sigma_y") for r in rows}
        if len(cells) != 2:
            raise StepFailed(f"sweep.csv has sigma_y values {cells}, expected 2 cells")
        return f"{len(rows)} rows in sweep.csv"

    def portable(self) -> str:
        """No result file names the folder the experiments were in."""
        needles = {str(self.work), str(self.work.resolve()), str(self.tmp), str(self.tmp.resolve())}
        found = []
        for folder in self.result_folders:
            if not folder.exists():
                continue
            for f in sorted(p for p in folder.rglob("*") if p.is_file()):
                data = f.read_bytes()
                for needle in sorted(needles, key=len, reverse=True):
                    at = data.find(needle.encode())
                    if at >= 0:
                        line = data[max(0, data.rfind(b"\n", 0, at) + 1) :][:160]
                        found.append(
                            f"{f.relative_to(self.tmp)}: {line.decode(errors='replace')!r}"
                        )
                        break
        if found:
            raise StepFailed(
                f"{len(found)} result files contain the temporary path {self.tmp}:\n         "
                + "\n         ".join(found[:15])
            )
        return f"checked {len(self.result_folders)} result folders"


def _children_cpu() -> float:
    """CPU seconds of the finished child processes (a measure that a busy machine does not
    inflate as it does the wall time)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def nonempty(path: Path) -> None:
    if not path.is_file():
        raise StepFailed(f"{path} was not written")
    if path.stat().st_size == 0:
        raise StepFailed(f"{path} is empty")


def csv_rows(path: Path) -> list[dict[str, str]]:
    nonempty(path)
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def files_summary(folder: Path, minimum: int) -> str:
    files = [p for p in folder.rglob("*") if p.is_file()]
    empty = [p.name for p in files if p.stat().st_size == 0]
    if len(files) < minimum:
        raise StepFailed(f"{folder} holds {len(files)} files, expected at least {minimum}")
    if empty:
        raise StepFailed(f"empty files in {folder}: {empty}")
    return f"{len(files)} files"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--python",
        nargs="+",
        default=[sys.executable],
        help="interpreter of the venv; several: one smoke test each, side by side",
    )
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    parser.add_argument(
        "--only-wheel", action="store_true", help="build, list and install the wheel only"
    )
    parser.add_argument(
        "--no-studies",
        action="store_true",
        help="leave out study --regimes --quick and baselines (the long steps)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="only --version, examples, and one example written out and simulated",
    )
    args = parser.parse_args(argv)
    if len(args.python) > 1:
        return side_by_side(args.python, args.keep, args.only_wheel, args.no_studies, args.quick)
    tmp = Path(tempfile.mkdtemp(prefix=PREFIX))
    (tmp / "work").mkdir()
    s = Smoke(tmp, args.python[0])
    start = time.perf_counter()
    print(f"smoke test in {tmp} with {s.python}", flush=True)
    try:
        ready = s.step("build the wheel in a fresh venv", s.build)
        if ready:
            s.step("list the wheel", s.check_wheel)  # a missing file fails, the rest still runs
            ready = s.step(f"install the wheel[{EXTRAS}]", s.install)
        if not ready:
            print("FAIL: no installed package to run the commands of", flush=True)
            return 1
        if args.quick:
            quick_commands(s)
        elif not args.only_wheel:
            commands(s, studies=not args.no_studies)
    finally:
        failed = [name for name, ok, _, _ in s.results if not ok]
        total, cpu = time.perf_counter() - start, _children_cpu()
        ok = len(s.results) - len(failed)
        print(f"smoke: {ok} of {len(s.results)} steps ok in {total:.0f} s ({cpu:.0f} s CPU)")
        if failed:
            print("smoke: FAILED steps: " + "; ".join(failed))
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed else 0


def side_by_side(
    pythons: Sequence[str],
    keep: bool,
    only_wheel: bool,
    no_studies: bool = False,
    quick: bool = False,
) -> int:
    """One smoke test per interpreter, each in a process of its own, all at once; their
    reports printed whole, in the order given, as each ends. 1 if any failed."""
    flags = [
        *(["--keep"] if keep else []),
        *(["--only-wheel"] if only_wheel else []),
        *(["--no-studies"] if no_studies else []),
        *(["--quick"] if quick else []),
    ]
    start = time.perf_counter()
    children = [
        subprocess.Popen(
            [sys.executable, __file__, "--python", python, *flags],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for python in pythons
    ]
    failed = []
    try:
        for python, child in zip(pythons, children, strict=True):
            out, _ = child.communicate()
            print(out, end="", flush=True)
            if child.returncode != 0:
                failed.append(python)
    finally:
        for child in children:  # an interrupt ends the other smoke tests too
            if child.poll() is None:
                child.kill()
                child.wait()
    took = time.perf_counter() - start
    print(f"smoke: {len(pythons) - len(failed)} of {len(pythons)} interpreters ok in {took:.0f} s")
    if failed:
        print("smoke: FAILED with " + ", ".join(failed))
    return 1 if failed else 0


QUICK_EXAMPLE = "paper_circle_utpp"
"""The example ``--quick`` writes out and simulates."""


def quick_commands(s: Smoke) -> None:
    s.step("utpp --version", s.version)
    s.step("utpp examples", s.list_examples)
    if s.step(f"utpp examples {QUICK_EXAMPLE} --out", lambda: s.write_example(QUICK_EXAMPLE)):
        s.step(f"utpp simulate {QUICK_EXAMPLE}", lambda: s.simulate(QUICK_EXAMPLE))


def commands(s: Smoke, *, studies: bool = True) -> None:
    s.step("utpp --version", s.version)
    s.step("utpp examples", s.list_examples)
    s.step("utpp warmup", s.warmup)
    for name in s.bundled_names():
        if not s.step(f"utpp examples {name} --out", lambda n=name: s.write_example(n)):
            s.copy_example(name)
            print(f"       (the next steps use the installed package's copy of {name})")
        s.step(f"utpp simulate {name}", lambda n=name: s.simulate(n))
    s.step("utpp.Tracker.from_config", lambda: s.tracker("curves_utpp"))
    s.step("utpp simulate on a bad file", s.bad_file)
    s.step("utpp reproduce --runs 2 --steps 30", s.reproduce)
    s.step("utpp roads", s.roads)
    if s.step("utpp compare", s.compare):
        s.step("utpp report", lambda: s.report(s.compare_folder))
        s.step("utpp animate", s.animate)
    s.step("utpp sweep", s.sweep)
    s.step("utpp replay of the recorded drive", s.replay)
    s.step("utpp study --runs 2 --sweep-runs 2", s.study)
    if studies:
        s.step("utpp study --regimes --quick", s.regimes)
        s.step("utpp baselines --runs 2 --curve-runs 2 --curve-steps 101", s.baselines)
    s.step("result folders hold no temporary path", s.portable)
    if hasattr(s, "compare_folder"):
        s.step("utpp report on a moved compare folder without its inputs", s.moved_report)


if __name__ == "__main__":
    sys.exit(main())
