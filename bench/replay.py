"""Time of ``utpp replay`` on a long recorded drive, against rosbags reading the same bag.

Run with ``python bench/replay.py [--poses N] [--rounds N] [--formats ros1,sqlite3,mcap]
[--figure PATH]``. For each format, a bag of ``--poses`` ``PoseWithCovarianceStamped``
messages on ``/amcl_pose`` (default 180,000: one hour at 50 Hz, each with its own
covariance) and one ``nav_msgs/Path`` on ``/plan`` (a 2 km polyline of 2,001 points along a
sine) is written with rosbags into a temporary folder. Then, in each round, side by side:

- **rosbags alone**: ``AnyReader`` over the two topics, every message deserialized
  (``reader.deserialize``) and nothing else, the least any reader of the bag does;
- **replay**: :func:`utpp.sim.bag.read_drive` (the same reading plus the fields, the checks
  of the stamps, quaternions and covariances) and :func:`utpp.study.replay.replay` with
  ``pp,utpp`` (the batched Cholesky factors, both controllers' steering over every message);
- **files**: :func:`utpp.study.replay.write_replay` of that result (``steering.csv`` of
  360,000 rows, ``summary.json``, the figure), reported beside it, not part of the ratio.

``--memory`` also replays, each in a fresh process, the MCAP bags of ``--poses / 10`` and
``--poses`` messages and reports the growth of the peak resident memory over the process's
before reading (``VmHWM``): a streamed bag grows it by the table's numbers per message only.

Each figure is the best of ``--rounds`` rounds (the cores are shared, so only the ratio in
one run means something); numba's compilation or cache load happens on a short bag before.
The bar: replay / rosbags alone <= 1.5. ``--figure`` writes a bar chart of the figures.
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from utpp.sim import bag as bags
from utpp.sim.config import parse_config
from utpp.study import replay as replaying

EXPERIMENT = """
[road]
type = "line"
[vehicle]
wheelbase = 2.5
speed = 10.0
[controller]
type = "pp"
lookahead_gain = 0.8
min_lookahead = 2.0
"""


def write_drive(path: Path, fmt: str, n: int) -> None:
    """``n`` poses at 50 Hz along ``y = 20 sin(x / 100)`` (10 m/s), noisy around it, with
    random positive definite covariances, and the path through 2,001 of its points."""
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 2000.0, 2001)
    plan = np.column_stack((x, 20.0 * np.sin(x / 100.0)))
    s = np.linspace(0.0, 1900.0, n)
    px, py = s, 20.0 * np.sin(s / 100.0)
    heading = np.arctan(0.2 * np.cos(s / 100.0))
    poses = np.column_stack(
        (px + rng.normal(0, 0.1, n), py + rng.normal(0, 0.1, n), heading + rng.normal(0, 0.02, n))
    )
    a = rng.normal(size=(n, 3, 3)) * np.array([0.1, 0.1, 0.02])[:, None]
    cov = a @ np.swapaxes(a, 1, 2) + np.diag([1e-4, 1e-4, 1e-6])
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 20_000_000
    store = bags.ros_typestore(ros1=fmt == "ros1")
    bags.write_bag(path, fmt, bags.drive_messages(store, stamps, poses, cov, path=plan))


def rosbags_alone(path: Path, ros1: bool) -> int:
    count = 0
    with AnyReader([path], default_typestore=bags.ros_typestore(ros1=ros1)) as reader:
        conns = [c for c in reader.connections if c.topic in ("/amcl_pose", "/plan")]
        for conn, _, raw in reader.messages(connections=conns):
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return count


_MEMORY = """
import sys, tomllib
sys.path.insert(0, {bench!r})
import replay as b
from utpp.sim import bag as bags
from utpp.sim.config import parse_config
from utpp.study import replay as replaying


def peak():  # VmHWM [MB]: the peak RSS of this process image (ru_maxrss keeps the parent's)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024


config = parse_config(tomllib.loads(b.EXPERIMENT))
before = peak()
replaying.replay(bags.read_drive({bag!r}, "/amcl_pose", "/plan"), config, "pp,utpp")
print(peak() - before)
"""


def memory_growth(bag: Path) -> float:
    """Peak RSS growth [MB] of reading and replaying ``bag`` in a fresh process."""
    code = _MEMORY.format(bench=str(Path(__file__).parent), bag=str(bag))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=180_000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--formats", default="ros1,sqlite3,mcap")
    parser.add_argument("--figure", type=Path, default=None)
    parser.add_argument("--memory", action="store_true")
    args = parser.parse_args()
    config = parse_config(tomllib.loads(EXPERIMENT))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        warm = root / "warm.bag"
        write_drive(warm, "ros1", 500)
        replaying.replay(bags.read_drive(warm, "/amcl_pose", "/plan"), config, "pp,utpp")
        for fmt in args.formats.split(","):
            bag = root / ("drive.bag" if fmt == "ros1" else f"drive_{fmt}")
            t0 = time.perf_counter()
            write_drive(bag, fmt, args.poses)
            size = sum(p.stat().st_size for p in ([bag] if bag.is_file() else bag.iterdir()))
            print(f"{fmt}: wrote {args.poses:,} poses, {size / 1e6:.1f} MB, in "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)  # fmt: skip
            alone, rep, files = math.inf, math.inf, math.inf
            for r in range(args.rounds):
                t0 = time.perf_counter()
                count = rosbags_alone(bag, fmt == "ros1")
                t1 = time.perf_counter()
                drive = bags.read_drive(bag, "/amcl_pose", "/plan")
                result = replaying.replay(drive, config, "pp,utpp")
                t2 = time.perf_counter()
                replaying.write_replay(root / f"out-{fmt}-{r}", result, config)
                t3 = time.perf_counter()
                assert count == args.poses + 1 and result.rows.size == args.poses
                alone, rep, files = min(alone, t1 - t0), min(rep, t2 - t1), min(files, t3 - t2)
                print(f"  round {r}: rosbags alone {t1 - t0:.2f} s, replay {t2 - t1:.2f} s, "
                      f"files {t3 - t2:.2f} s", flush=True)  # fmt: skip
            rows.append((fmt, alone, rep, files))
        if args.memory:
            small = root / "small_mcap"
            write_drive(small, "mcap", args.poses // 10)
            big = root / "drive_mcap"
            if not big.exists():
                write_drive(big, "mcap", args.poses)
            sizes = {}
            for p, n in ((small, args.poses // 10), (big, args.poses)):
                sizes[n] = memory_growth(p)
                bag_mb = sum(f.stat().st_size for f in p.iterdir()) / 1e6
                print(f"memory: {n:,} poses ({bag_mb:.0f} MB bag): peak RSS +{sizes[n]:.0f} MB")
            (n0, m0), (n1, m1) = sizes.items()
            print(f"memory: {(m1 - m0) * 1024 * 1024 / (n1 - n0):.0f} bytes per further message")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"\n{args.poses:,} poses, PP and UTPP, best of {args.rounds} rounds; peak RSS {peak:.0f} MB"
    )
    print("| format | rosbags alone [s] | replay [s] | replay / rosbags | files [s] |")
    print("|---|---:|---:|---:|---:|")
    for fmt, alone, rep, files in rows:
        print(f"| {fmt} | {alone:.2f} | {rep:.2f} | {rep / alone:.2f}x | {files:.2f} |")
    if args.figure is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.2))
        k = np.arange(len(rows))
        ax.bar(k - 0.2, [r[1] for r in rows], 0.4, label="rosbags alone: read + deserialize")
        ax.bar(k + 0.2, [r[2] for r in rows], 0.4, label="utpp replay, PP + UTPP")
        for i, r in enumerate(rows):
            ax.text(i + 0.2, r[2], f"{r[2] / r[1]:.2f}x", ha="center", va="bottom", fontsize=9)
        ax.set_xticks(k, [r[0] for r in rows])
        ax.set_ylabel("seconds (best of rounds)")
        ax.set_title(f"{args.poses:,} pose messages (1 h at 50 Hz)")
        ax.legend(fontsize=8, loc="lower right")
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=110)
        print(f"wrote {args.figure}")
    worst = max(r[2] / r[1] for r in rows)
    return 0 if worst <= 1.5 else 1


if __name__ == "__main__":
    sys.exit(main())
