"""Per-step cost of UTPP on a lanelet route against an OpenDRIVE lane, timed in the same run.

The reference is lane -1 of esmini's curves.xodr (an OpenDRIVE lane, the compiled road table
of a :class:`~utpp.roads.curve.LaneCurve`); the subjects are the 780 m CommonRoad route of
``examples/commonroad_route_pp.toml`` and the 335 m Lanelet2 route of
``examples/lanelet2_route_pp.toml`` (polylines joined across successors) and the same
CommonRoad route smoothed within 1 cm. All are compiled by the same
:func:`utpp.roads.table.curve_table` into the same kind of table and driven by the same
compiled loop; 1000 runs of UTPP (the paper's alpha and sigma, its noise on) drive 40 steps.
Road construction is excluded (done once per road) and printed beside. Target: every ratio
within 1.5 of the OpenDRIVE lane's step.

Run: ``.venv/bin/python bench/lanelet_step.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from utpp.roads.curve import CurveRoad, LaneCurve
from utpp.roads.opendrive import read_opendrive
from utpp.sim.config import load_config
from utpp.sim.experiment import build_road

sys.path.insert(0, str(Path(__file__).resolve().parent))
import polyline_step  # bench/polyline_step.py, beside this file: the same timed UTPP batch
from polyline_step import REPEAT, RUNS, STEPS

from utpp.sim.examples import EXAMPLES, MAPS

ROOT = Path(__file__).resolve().parents[1]
STATION = 20.0  # [m] the start, past the routes' first vertices


def step_time(road: CurveRoad) -> float:
    return polyline_step.step_time(road, STATION)


def _example(name: str, **extra: object) -> CurveRoad:
    table = dict(load_config(EXAMPLES / name).road)
    table.update(extra)
    road = build_road(table)
    assert isinstance(road, CurveRoad)
    return road


def main() -> None:
    t0 = time.perf_counter()
    network = read_opendrive(MAPS / "opendrive" / "esmini" / "curves.xodr", warn=False)
    reference = CurveRoad(LaneCurve(network.road("1"), -1))
    builds = {"OpenDRIVE lane -1 (curves.xodr)": time.perf_counter() - t0}
    subjects = {}
    for label, name, extra in (
        ("CommonRoad route (780 m)", "commonroad_route_pp.toml", {}),
        ("CommonRoad route, smoothed 1 cm", "commonroad_route_pp.toml", {"smoothing": 0.01}),
        ("Lanelet2 route (335 m)", "lanelet2_route_pp.toml", {}),
    ):
        t0 = time.perf_counter()
        subjects[label] = _example(name, **extra)
        builds[label] = time.perf_counter() - t0
    step_time(reference)  # compile once before timing
    ref = step_time(reference)
    print(f"UTPP, {RUNS} runs, time per step (best of {REPEAT} x {STEPS} steps)")
    label = "OpenDRIVE lane -1 (curves.xodr)"
    print(f"{label:<34}{ref * 1e3:>9.2f} ms  reference  (build {builds[label]:.2f} s)")
    for label, road in subjects.items():
        t = step_time(road)
        verdict = "pass" if t <= 1.5 * ref else "FAIL"
        print(
            f"{label:<34}{t * 1e3:>9.2f} ms  ratio {t / ref:.2f} <= 1.5 {verdict}"
            f"  (build {builds[label]:.2f} s)"
        )


if __name__ == "__main__":
    main()
