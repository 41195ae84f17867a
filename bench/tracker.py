"""Per-step time of ``utpp.Tracker.steer`` in a Python control loop, against PythonRobotics.

Run with ``python bench/tracker.py [--steps N] [--repeat N]``. The comparison is PythonRobotics'
pure-pursuit script (``PathTracking/pure_pursuit/pure_pursuit.py``), loaded at run time from
``../shared/anchors/pythonrobotics/`` relative to the repository root (never copied into the
repository; when it is absent the comparison is skipped and said so). Its step is the body of
its own example's loop: ``proportional_control``, ``pure_pursuit_steer_control`` (its nearest
index search from the previous index, then the march to the look-ahead distance) and
``State.update``, on its example's course made 10,000 points long
(``cx = np.linspace(0, 1000, 10000)``, ``cy = 2 sin(cx / 5)``), at its target speed 10 km/h,
starting on the course (the full first search happens before the timing, as in its example).

utpp's step is one ``Tracker.steer(pose)`` call and the pose update
``utpp.vehicles.kinematic.paper_update`` (a fair comparison: ``State.update`` is part of
PythonRobotics'
step), on

* the same 10,000 points as a waypoint polyline road (``Polyline`` + ``CurveRoad``), with
  PythonRobotics' wheelbase, speed, look-ahead distance ``k v + Lfc`` and steering limit;
* esmini's curves.xodr lane -1 (``Tracker.from_config("examples/curves_utpp.toml")``, PP by
  ``controller.type = "pp"``), from the file's start pose at its speed; both are still compared
  against PythonRobotics' per-step time on its 10,000-point course.

PP is utpp's pure pursuit, UTPP the paper's (sigma = 0, 0.1 m, 10 deg, alpha = 1e-3). Each
figure is the best of ``--repeat`` blocks of ``--steps`` steps, the blocks of the two libraries
interleaved (the cores are shared, so only the ratios mean something). "steer only" replays
the poses of the block through ``Tracker.steer`` alone (no bar). Road construction and
numba's compilation or cache load are excluded. Bars: utpp / PythonRobotics <= 1.0 for PP and
<= 1.5 for UTPP.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.roads.curve import CurveRoad, Polyline
from utpp.sim.examples import EXAMPLES
from utpp.sim.tracker import Tracker
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints
from utpp.vehicles.kinematic import paper_update

ROOT = Path(__file__).resolve().parents[1]
ANCHOR = ROOT.parent / "shared" / "anchors" / "pythonrobotics"
CURVES = EXAMPLES / "curves_utpp.toml"
POINTS = 10_000
DT = 0.1
BARS = {"PP": 1.0, "UTPP": 1.5}


def load_pythonrobotics() -> ModuleType | None:
    """PythonRobotics' ``pure_pursuit`` module (``show_animation = False``), or None."""
    path = ANCHOR / "pure_pursuit.py"
    if not path.is_file():
        return None
    sys.path.insert(0, str(ANCHOR))  # for its ``from utils.angle import angle_mod``
    try:
        spec = importlib.util.spec_from_file_location("pythonrobotics_pure_pursuit", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ANCHOR))
    module.show_animation = False
    return module


def course() -> tuple[np.ndarray, list[float]]:
    """PythonRobotics' example course with 10,000 points: ``cx`` an array, ``cy`` a list."""
    cx = np.linspace(0.0, 1000.0, POINTS)
    return cx, [math.sin(ix / 5.0) * 2.0 for ix in cx]


def start_pose(cx: np.ndarray, cy: list[float]) -> tuple[float, float, float]:
    return float(cx[0]), cy[0], math.atan2(cy[1] - cy[0], cx[1] - cx[0])


def pythonrobotics_step(pr: ModuleType, steps: int) -> tuple[float, float]:
    """Per-step time [s] of PythonRobotics' loop body, and the station [m] (arc length along
    the course) of its last target index."""
    cx, cy = course()
    speed = 10.0 / 3.6  # its example's target speed
    x, y, yaw = start_pose(cx, cy)
    state = pr.State(x=x, y=y, yaw=yaw, v=speed)
    target = pr.TargetCourse(cx, cy)
    ind, _ = target.search_target_index(state)  # the full first search, as in its example
    began = time.perf_counter()
    for _ in range(steps):
        ai = pr.proportional_control(speed, state.v)
        di, ind = pr.pure_pursuit_steer_control(state, target, ind)
        state.update(ai, di)
    elapsed = time.perf_counter() - began
    return elapsed / steps, float(np.hypot(np.diff(cx[: ind + 1]), np.diff(cy[: ind + 1])).sum())


def utpp_step(
    tracker: Tracker, pose: tuple[float, float, float], wheelbase: float, steps: int
) -> tuple[float, float, float]:
    """Per-step time [s] of ``Tracker.steer`` + ``paper_update``, of ``Tracker.steer`` alone
    on the same poses, and the road station [m] reached."""
    speed = tracker.speed
    tracker.reset()
    q = np.array(pose, dtype=np.float64)
    poses = []
    began = time.perf_counter()
    for _ in range(steps):
        delta = tracker.steer(q)
        q = paper_update(q, delta, speed, wheelbase, tracker.dt)
        poses.append(q)
    elapsed = time.perf_counter() - began
    station = tracker.station
    tracker.reset()
    began = time.perf_counter()
    for p in poses:
        tracker.steer(p)
    alone = time.perf_counter() - began
    return elapsed / steps, alone / steps, station


def trackers() -> list[tuple[str, str, Tracker, tuple[float, float, float], float]]:
    """(road, controller, tracker, start pose, wheelbase) of every case."""
    from utpp.sim.config import load_config

    cx, cy = course()
    wheelbase, speed = 2.9, 10.0 / 3.6  # PythonRobotics' WB and target speed
    lookahead = 0.1 * speed + 2.0  # its Lf = k v + Lfc
    pp = PurePursuit(
        wheelbase=wheelbase, lookahead_gain=0.0, min_lookahead=lookahead, max_steer=math.pi / 4
    )
    cov = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
    utpp = UnscentedPurePursuit(pp, cov, SigmaPoints(alpha=1e-3))
    road = CurveRoad(Polyline(np.column_stack((cx, cy))), "exact")
    start = start_pose(cx, cy)
    cases = [
        (f"waypoint polyline ({POINTS:,} points)", "PP", Tracker(road, pp, speed=speed, dt=DT)),
        (f"waypoint polyline ({POINTS:,} points)", "UTPP", Tracker(road, utpp, speed=speed, dt=DT)),
    ]
    out = [(name, kind, tracker, start, wheelbase) for name, kind, tracker in cases]
    lane_wheelbase = load_config(CURVES).vehicle["wheelbase"]
    for kind, overrides in (("PP", {"controller.type": "pp"}), ("UTPP", None)):
        tracker = Tracker.from_config(CURVES, overrides)
        out.append(("curves.xodr lane -1", kind, tracker, tracker.start_pose, lane_wheelbase))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per timed block")
    parser.add_argument("--repeat", type=int, default=3, help="timed blocks (best of)")
    args = parser.parse_args()
    steps, repeat = max(10, args.steps), max(1, args.repeat)

    pr = load_pythonrobotics()
    if pr is None:
        print(f"PythonRobotics anchor ABSENT ({ANCHOR / 'pure_pursuit.py'} not found):")
        print("the comparison with PythonRobotics is SKIPPED; utpp's per-step times only.")
    cases = trackers()
    for _, _, tracker, start, wheelbase in cases:  # warm-up: compilation or cache load
        utpp_step(tracker, start, wheelbase, 5)
    if pr is not None:
        pythonrobotics_step(pr, 5)

    best_pr, pr_station = math.inf, math.nan
    best = [(math.inf, math.inf, math.nan)] * len(cases)
    for _ in range(repeat):
        if pr is not None:
            t, pr_station = pythonrobotics_step(pr, steps)
            best_pr = min(best_pr, t)
        for i, (_, _, tracker, start, wheelbase) in enumerate(cases):
            both, alone, station = utpp_step(tracker, start, wheelbase, steps)
            best[i] = (min(best[i][0], both), min(best[i][1], alone), station)

    print(f"per-step time, best of {repeat} blocks of {steps} steps, one pose per call")
    if pr is not None:
        print(
            f"PythonRobotics pure_pursuit (anchor {ANCHOR}): {best_pr * 1e6:.2f} us/step on its "
            f"{POINTS:,}-point course (last target at station {pr_station:.0f} m)"
        )
    print()
    print(
        "| road | controller | utpp steer + update [us] (station reached) | utpp steer only [us] "
        "| PythonRobotics step [us] | ratio utpp / PythonRobotics | bar | result |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---|")
    failed = 0
    for (road, kind, *_), (both, alone, station) in zip(cases, best, strict=True):
        bar = BARS[kind]
        ours = f"{both * 1e6:.2f} ({station:.0f} m)"
        if pr is None:
            theirs, ratio_text, result = "absent", "-", "skipped"
        else:
            ratio = both / best_pr
            failed += ratio > bar
            theirs, ratio_text = f"{best_pr * 1e6:.2f}", f"{ratio:.2f}x"
            result = "pass" if ratio <= bar else "FAIL"
        print(
            f"| {road} | {kind} | {ours} | {alone * 1e6:.2f} | {theirs} | {ratio_text} "
            f"| <= {bar:g}x | {result} |"
        )
    if pr is None:
        print("PythonRobotics comparison SKIPPED (anchor absent)")
    else:
        print(
            f"{failed} of {len(cases)} bars failed" if failed else f"all {len(cases)} bars passed"
        )


if __name__ == "__main__":
    main()
