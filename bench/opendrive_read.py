"""Time of reading an OpenDRIVE file and building a lane centre line, against the target.

Run with ``python bench/opendrive_read.py [--repeat N]``. The measured call reads the file
with :func:`utpp.roads.opendrive.read_opendrive` and samples the centre line of lane -1 every
0.5 m (:meth:`~utpp.roads.opendrive.Road.sample_lane`) on every road (the reference line on
a road without lane -1 everywhere). The target is for ``data/opendrive/esmini/curves.xodr``:
< 0.2 s. The same is printed for every file in ``data/opendrive``, with the reading alone.
Timings are the best of N calls in this process after one untimed call, so the start-up of
a cold process (imports, first file access) is excluded.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from utpp.roads.opendrive import OpenDriveWarning, Road, read_opendrive
from utpp.sim.examples import MAPS

DATA = MAPS / "opendrive"
TARGET_FILE = DATA / "esmini" / "curves.xodr"
TARGET_S = 0.2
LANE = -1
STEP = 0.5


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed calls per file (best of)")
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


if __name__ == "__main__":
    main()
