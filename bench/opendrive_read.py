"""Time of reading an OpenDRIVE file and building a lane centre line, against the target.

Run with ``python bench/opendrive_read.py [--repeat N]``. The measured call reads the file
with :func:`utpp.roads.opendrive.read_opendrive` and samples the centre line of lane -1 every
0.5 m (:meth:`~utpp.roads.opendrive.Road.sample_lane`) on every road (the reference line on
a road without lane -1 everywhere). The target is for ``data/opendrive/esmini/curves.xodr``:
< 0.2 s. The same is printed for every file in ``data/opendrive``, with the reading alone.
Timings are the best of N calls in this process after one untimed call, so the start-up of
a cold process (imports, first file access) is excluded.

Then the bar on big files, measured side by side in the same run: the 59 MB map of 6,400 roads
of ``bench/big_map.py`` (curves.xodr's road tiled) and a 50 MiB file made of curves.xodr with
one 50 MiB comment before its first road. For each file, each in a fresh subprocess (wall time
of the call, peak resident memory ``VmHWM`` of the whole process, imports included):
``xml.etree.ElementTree.parse`` of the file (the reference), the listing (``utpp roads FILE``,
:func:`utpp.viz.roads.roads_command`), a 1-road build (the ``[road] type = "opendrive"`` path of
``utpp simulate``, :func:`utpp.roads.files.curve_from_table`) and the whole read
(:func:`utpp.roads.opendrive.read_opendrive`, which a ``route`` simulation makes). Bar: each
within 3x the parse's time and 4x the file's size in memory. The script exits 1 if a bar fails
(``--no-big`` skips this part).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from big_map import make_big_map

from utpp.roads.opendrive import OpenDriveWarning, Road, read_opendrive
from utpp.sim.examples import MAPS

DATA = MAPS / "opendrive"
TARGET_FILE = DATA / "esmini" / "curves.xodr"
TARGET_S = 0.2
LANE = -1
STEP = 0.5
BIG_ROADS = 6400
PADDING = 50 * 2**20  # bytes of the comment of the padded file
TIME_BAR = 3.0  # x the ElementTree parse of the same file
MEMORY_BAR = 4.0  # x the file size


def best_time(func: Callable[[], object], repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls of ``func`` after one untimed call."""
    func()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def lane_of(road: Road) -> int:
    """LANE if it is in every lane section of ``road``, else 0 (the reference line)."""
    return LANE if all(section.lane(LANE) for section in road.lane_sections) else 0


def read_and_sample(path: Path) -> int:
    """Read ``path`` and sample a centre line per road; the number of samples."""
    network = read_opendrive(path)
    return sum(len(road.sample_lane(lane_of(road), STEP)) for road in network.roads)


def make_padded(out: Path, padding: int = PADDING, source: Path = TARGET_FILE) -> Path:
    """Write ``out``: ``source`` with one comment of ``padding`` bytes before its first road."""
    data = source.read_bytes()
    at = data.index(b"<road")
    with out.open("wb") as fh:
        fh.write(data[:at] + b"<!--")
        for _ in range(padding // 2**20):
            fh.write(b"x" * 2**20)
        fh.write(b"x" * (padding % 2**20) + b"-->\n" + data[at:])
    return out


CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
mode, path, road_id = sys.argv[1], sys.argv[2], sys.argv[3]
if mode == "parse":
    import xml.etree.ElementTree as ET
    call = lambda: ET.parse(path)
elif mode == "list":
    import contextlib, io
    from utpp.viz.roads import roads_command
    def call():
        with contextlib.redirect_stderr(io.StringIO()):
            assert roads_command(path).count("\n") > 0
elif mode == "build":
    from utpp.roads.files import curve_from_table
    table = {"type": "opendrive", "file": path, "road_id": road_id, "lane_id": -1, "s_start": 0.0}
    call = lambda: curve_from_table(table)
else:
    from utpp.roads.opendrive import read_opendrive
    call = lambda: read_opendrive(path, warn=False)
def hwm():  # peak resident set of this process [MiB] (ru_maxrss keeps the parent's at exec)
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmHWM:")) / 1024
imported = hwm()
t0 = time.perf_counter()
call()
t = time.perf_counter() - t0
peak = hwm()
print(json.dumps({"time": t, "peak_mb": peak, "imported_mb": imported}))
"""

MODES = (
    ("parse", "ElementTree.parse (reference)"),
    ("list", "listing (utpp roads FILE)"),
    ("build", "1-road build (utpp simulate)"),
    ("whole", "whole read (route simulation)"),
)


def measure(mode: str, path: Path, road_id: str) -> dict[str, float]:
    """Wall time [s] of the call and peak RSS [MiB] of a fresh subprocess."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(path), road_id],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def big_files(folder: Path) -> bool:
    """Print the bar's table for the big map and the padded file; True if every bar holds."""
    cases = (
        ("big map", make_big_map(folder / "big_map.xodr", BIG_ROADS), str(BIG_ROADS // 2), 2),
        # its parse takes a minute (expat scans the comment again at every 64 KiB read): once
        ("padded", make_padded(folder / "padded.xodr"), "1", 1),
    )
    header = (
        f"{'file':8s} {'MiB':>5s} {'call':31s} {'time [s]':>9s} {'x parse':>8s} "
        f"{'peak [MiB]':>11s} {'imports':>8s} {'x file':>7s}  verdict"
    )
    print(header)
    print("-" * len(header))
    ok = True
    for label, path, road_id, repeat in cases:
        size = path.stat().st_size / 2**20
        parses = [measure("parse", path, road_id) for _ in range(repeat)]
        reference = min(parses, key=lambda m: m["time"])
        for mode, what in MODES:
            m = reference if mode == "parse" else measure(mode, path, road_id)
            ratio, memory = m["time"] / reference["time"], m["peak_mb"] / size
            verdict = "-"
            if mode != "parse":
                passed = ratio <= TIME_BAR and memory <= MEMORY_BAR
                ok = ok and passed
                verdict = "PASS" if passed else "FAIL"
            print(
                f"{label:8s} {size:5.1f} {what:31s} {m['time']:9.2f} {ratio:8.2f} "
                f"{m['peak_mb']:11.0f} {m['imported_mb']:8.0f} {memory:7.2f}  {verdict}"
            )
    print(
        f"bar: each call within {TIME_BAR:g}x the parse's time (the faster of two parses of the "
        f"big map in this run) and {MEMORY_BAR:g}x the file's size in peak memory (whole process)"
    )
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed calls per file (best of)")
    parser.add_argument("--no-big", action="store_true", help="skip the bar on big files")
    args = parser.parse_args()
    repeat = max(1, args.repeat)

    target = best_time(lambda: read_and_sample(TARGET_FILE), repeat)
    verdict = "PASS" if target < TARGET_S else "FAIL"
    print(
        f"{TARGET_FILE.relative_to(DATA)}: read + lane {LANE} centre line at {STEP:g} m: "
        f"{target * 1e3:.2f} ms (best of {repeat}, warm process); "
        f"target < {TARGET_S * 1e3:.0f} ms: {verdict}"
    )
    print()
    header = (
        f"{'file':32s} {'bytes':>7s} {'roads':>5s} {'samples':>8s} "
        f"{'read [ms]':>10s} {'read+lanes [ms]':>16s}"
    )
    print(header)
    print("-" * len(header))
    warned: dict[str, int] = {}
    for path in sorted(DATA.rglob("*.xodr")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", OpenDriveWarning)
            roads = len(read_opendrive(path).roads)
        if caught:
            warned[str(path.relative_to(DATA))] = len(caught)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OpenDriveWarning)
            samples = read_and_sample(path)
            read = best_time(lambda path=path: read_opendrive(path), repeat)
            total = best_time(lambda path=path: read_and_sample(path), repeat)
        print(
            f"{path.relative_to(DATA)!s:32s} {path.stat().st_size:7d} {roads:5d} "
            f"{samples:8d} {read * 1e3:10.2f} {total * 1e3:16.2f}"
        )
    print()
    for name, count in warned.items():
        print(f"{name}: the reader warned {count} times (OpenDriveWarning; not repeated above)")
    print(f"lane {LANE} on every road that has it in every lane section, else the reference line")
    if args.no_big:
        return
    print()
    with tempfile.TemporaryDirectory(prefix="opendrive_read_") as folder:
        if not big_files(Path(folder)):
            sys.exit(1)


if __name__ == "__main__":
    main()
