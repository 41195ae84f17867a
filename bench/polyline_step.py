"""Per-step cost of UTPP on a 100-point and a 1,000,000-point polyline.

Both polylines follow the same gently curving road, y = 2 sin(x / 15) m, with waypoints every
0.5 m (50 m and 500 km of road). 1000 runs of UTPP (the paper's alpha and sigma, its noise on)
drive 40 steps from the start; the time per step is compared for the ``exact`` and the
``osculating`` look-ahead point. Road construction (the compiled road table of all the
waypoints) is excluded from the step time: it is done once per road, and printed beside.
Target: the big polyline's step within 2x of the 100-point step.

Run: ``.venv/bin/python bench/polyline_step.py [--points N]`` (``--points``: the big
polyline's waypoints, default 1,000,000; building its road table takes a few seconds).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.roads.curve import CurveRoad, Polyline
from utpp.sim.simulate import simulate
from utpp.uncertainty.noise import PaperNoise
from utpp.uncertainty.unscented import PoseCovariance
from utpp.vehicles.kinematic import Vehicle

COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
RUNS, STEPS, REPEAT = 1000, 40, 3


def road_points(n: int) -> np.ndarray:
    x = 0.5 * np.arange(n)
    return np.stack((x, 2.0 * np.sin(x / 15.0)), axis=-1)


def table_size(road: CurveRoad) -> int:
    """Floats in the road's compiled table (-1 when its layout is not the known one)."""
    data = getattr(road.table, "data", None)
    return -1 if data is None else int(np.size(data))


def step_time(road: CurveRoad, station: float = 2.0) -> float:
    """Seconds per step of ``RUNS`` UTPP runs (the paper's noise) starting 0.3 m left of the
    road at ``station`` [m], best of ``REPEAT``."""
    controller = UnscentedPurePursuit(PurePursuit(lookahead_gain=3.0), COV)
    start = road.pose_at(station, 0.3, 0.0)
    best = math.inf
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        simulate(
            road,
            controller,
            Vehicle(),
            start=start,
            dt=0.1,
            steps=STEPS,
            runs=RUNS,
            seed=0,
            noise=PaperNoise(COV),
        )
        best = min(best, time.perf_counter() - t0)
    return best / STEPS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000, help="big polyline's points")
    points = max(200, parser.parse_args().points)
    big_name = f"{points:,} points"
    print(f"UTPP, {RUNS} runs, time per step (best of {REPEAT} x {STEPS} steps)")
    print(f"{'look-ahead':<12}{'100 points':>14}{big_name:>20}{'ratio':>9}  target")
    for method in ("exact", "osculating"):
        small = CurveRoad(Polyline(road_points(100)), method)
        t0 = time.perf_counter()
        big = CurveRoad(Polyline(road_points(points)), method)
        build = time.perf_counter() - t0
        a, b = step_time(small), step_time(big)
        verdict = "pass" if b <= 2.0 * a else "FAIL"
        print(
            f"{method:<12}{a * 1e3:>11.2f} ms{b * 1e3:>17.2f} ms{b / a:>9.2f}  <= 2  {verdict}"
            f"   (building the {big_name} road: {build:.1f} s; road table: "
            f"{table_size(small) / 100:,.0f} vs {table_size(big) / points:,.0f} floats/waypoint)"
        )


if __name__ == "__main__":
    main()
