"""Big-map benchmark: listing and a 1-road build of a synthetic 6,400-road OpenDRIVE file.

Run with ``python bench/big_map.py [--roads N] [--out FILE]``. The map repeats the road of
``data/opendrive/esmini/curves.xodr`` N times (default 6,400, about 60 MB) with new ids, each
linked to the next. Measured, each in a fresh subprocess (wall time and peak memory
``VmHWM``): plain ``xml.etree.ElementTree.parse`` of the file, the listing
(``utpp roads FILE``, :func:`utpp.viz.roads.roads_command`) and a 1-road build (the
``[road] type = "opendrive"`` path of ``utpp simulate``:
:func:`utpp.roads.files.curve_from_table` for one lane of one road). Bars: listing and
1-road build each within 3x the parse time, peak memory under 4x the file size.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

from utpp.sim.examples import MAPS

SOURCE = MAPS / "opendrive" / "esmini" / "curves.xodr"
ROAD = re.compile(rb"<road\b.*?</road>", re.S)


def make_big_map(out: Path, roads: int, source: Path = SOURCE) -> Path:
    """Write ``out``: the first road of ``source`` repeated ``roads`` times (ids 1..N)."""
    data = source.read_bytes()
    match = ROAD.search(data)
    assert match is not None
    road = match.group(0)
    road = re.sub(rb"<link>.*?</link>", b"<link/>", road, count=1, flags=re.S)
    head, tail = data[: match.start()], data[match.end() :]
    tail = ROAD.sub(b"", tail)
    with out.open("wb") as fh:
        fh.write(head)
        for i in range(1, roads + 1):
            text = re.sub(rb'(<road\b[^>]*?\bid=")[^"]*"', rb'\g<1>%d"' % i, road, count=1)
            text = re.sub(rb'\bname="[^"]*"', b'name="r%d"' % i, text, count=1)
            if i < roads:
                link = (
                    b'<link><successor elementType="road" elementId="%d" contactPoint="start"/>'
                    b"</link>" % (i + 1)
                )
                text = text.replace(b"<link/>", link, 1)
            fh.write(text + b"\n")
        fh.write(tail)
    return out


CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
mode, path = sys.argv[1], sys.argv[2]
if mode == "parse":
    import xml.etree.ElementTree as ET
    t0 = time.perf_counter(); ET.parse(path); t = time.perf_counter() - t0
elif mode == "list":
    import io, contextlib
    from utpp.viz.roads import roads_command
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(io.StringIO()):
        out = roads_command(path)
    t = time.perf_counter() - t0
    assert out.count("\n") > 0
else:
    from utpp.roads.files import curve_from_table
    t0 = time.perf_counter()
    curve = curve_from_table({"type": "opendrive", "file": path, "road_id": sys.argv[3],
                              "lane_id": -1, "s_start": 0.0})
    t = time.perf_counter() - t0
with open("/proc/self/status") as f:  # VmHWM: ru_maxrss keeps the parent's peak at exec
    kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
print(json.dumps({"time": t, "peak_mb": kb / 1024}))
"""


def measure(mode: str, path: Path, *extra: str) -> dict[str, float]:
    """Wall time [s] of the measured call and peak RSS [MB] of a fresh subprocess."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(path), *extra],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--roads", type=int, default=6400)
    parser.add_argument("--out", type=Path, default=Path("/tmp/bigmaps/big_map.xodr"))
    args = parser.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    path = make_big_map(args.out, args.roads)
    size_mb = path.stat().st_size / 2**20
    parse = measure("parse", path)
    listing = measure("list", path)
    one = measure("one", path, str(args.roads // 2))
    print(f"file: {path} ({args.roads} roads, {size_mb:.1f} MB)")
    print(f"ElementTree.parse: {parse['time']:.2f} s, peak {parse['peak_mb']:.0f} MB")
    for name, m in (("listing", listing), ("1-road build", one)):
        ratio = m["time"] / parse["time"]
        mem = m["peak_mb"] / size_mb
        verdict = "PASS" if ratio <= 3.0 and mem < 4.0 else "FAIL"
        print(
            f"{name}: {m['time']:.2f} s ({ratio:.2f}x parse, bar 3x), peak {m['peak_mb']:.0f} MB "
            f"({mem:.2f}x file, bar 4x): {verdict}"
        )


if __name__ == "__main__":
    main()
