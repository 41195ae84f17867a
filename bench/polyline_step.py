"""Per-step cost of UTPP on a 100-point and a 1,000,000-point polyline.

Both polylines follow the same gently curving road, y = 2 sin(x / 15) m, with waypoints every
0.5 m (50 m and 500 km of road). 1000 runs of UTPP (the paper's alpha and sigma, its noise on)
drive 40 steps from the start; the time per step is compared for the ``exact`` and the
``osculating`` look-ahead point. Road construction (the k-d tree of a million waypoints) is
excluded: it is done once per road. Target: the 1,000,000-point step within 2x of the
100-point step.

Run: ``.venv/bin/python bench/polyline_step.py``
"""

from __future__ import annotations

import math
import time

import numpy as np

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.noise import PaperNoise
from utpp.roads.curve import CurveRoad, Polyline
from utpp.simulate import simulate
from utpp.uncertainty import PoseCovariance
from utpp.vehicle import Vehicle

COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
RUNS, STEPS, REPEAT = 1000, 40, 3


def road_points(n: int) -> np.ndarray:
    x = 0.5 * np.arange(n)
    return np.stack((x, 2.0 * np.sin(x / 15.0)), axis=-1)


def step_time(road: CurveRoad) -> float:
    controller = UnscentedPurePursuit(PurePursuit(lookahead_gain=3.0), COV)
    start = road.pose_at(2.0, 0.3, 0.0)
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
    print(f"UTPP, {RUNS} runs, time per step (best of {REPEAT} x {STEPS} steps)")
    print(f"{'look-ahead':<12}{'100 points':>14}{'1,000,000 points':>20}{'ratio':>9}  target")
    for method in ("exact", "osculating"):
        t0 = time.perf_counter()
        small = CurveRoad(Polyline(road_points(100)), method)
        big = CurveRoad(Polyline(road_points(1_000_000)), method)
        build = time.perf_counter() - t0
        a, b = step_time(small), step_time(big)
        verdict = "OK" if b <= 2.0 * a else "MISS"
        print(
            f"{method:<12}{a * 1e3:>11.2f} ms{b * 1e3:>17.2f} ms{b / a:>9.2f}  <= 2  {verdict}"
            f"   (building both roads: {build:.2f} s)"
        )


if __name__ == "__main__":
    main()
