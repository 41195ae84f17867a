"""A user's controller in the paused loop against the compiled built-in: speed and equality.

Run with ``python bench/user_controller.py [--runs N] [--repeat N]``. On the paper's circle
with its noise (``paper_config("circle", "utpp_with_noise")``, 300 steps), ``utpp compare``'s
computation (:func:`utpp.study.compare.compare`) of the built-in ``pp`` and of
``python:controller.entry=...:PurePursuitClone``, a pure-pursuit clone written against the
documented observation (``PurePursuitClone`` below, in a temporary file), on ``--runs`` runs
(default 1000). Prints each one's best wall time of ``--repeat`` rounds (after a warm-up
round that compiles), its run-steps per second, their ratio, and the largest relative
difference of the per-run metrics between the two. The built-in runs on all threads numba
has, as ``compare`` does.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from utpp.sim.scenarios import paper_config
from utpp.study.compare import compare

CLONE = """
import numpy as np


class PurePursuitClone:
    def __init__(self, config):
        self.gain = float(config["lookahead_gain"])

    def reset(self, runs, road, config):
        self.road = road
        self.wheelbase = float(config["vehicle"]["wheelbase"])

    def steer(self, obs):
        d = self.gain * obs.speed
        target = self.road.lookahead(obs.pose, d, obs.station)
        x, y = target.point[..., 0], target.point[..., 1]
        r2 = np.where(target.fallback, x * x + y * y, d * d)
        return np.arctan(2.0 * self.wheelbase * y / r2)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    config = paper_config("circle", "utpp_with_noise")
    steps = config.simulation["steps"]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "clone.py"
        path.write_text(CLONE)
        specs = {"pp": "pp", "clone": f"python:controller.entry={path}:PurePursuitClone"}
        best = dict.fromkeys(specs, float("inf"))
        metrics = {}
        for round_ in range(args.repeat + 1):
            for name, spec in specs.items():
                began = time.perf_counter()
                result = compare(config, spec, runs=args.runs)
                elapsed = time.perf_counter() - began
                if round_ > 0:
                    best[name] = min(best[name], elapsed)
                metrics[name] = result.results[0].metrics
    worst = 0.0
    for f in dataclasses.fields(metrics["pp"]):
        a = np.asarray(getattr(metrics["pp"], f.name), dtype=np.float64)
        b = np.asarray(getattr(metrics["clone"], f.name), dtype=np.float64)
        if a.ndim == 0 or a.size == 0:
            continue
        finite = np.isfinite(a) & np.isfinite(b)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), f.name
        scale = np.maximum(np.abs(a[finite]), 1e-300)
        worst = max(worst, float(np.max(np.abs(a[finite] - b[finite]) / scale, initial=0.0)))
    run_steps = args.runs * steps
    for name in specs:
        print(f"{name:6s} {best[name]:8.3f} s  {run_steps / best[name]:12.0f} run-steps/s")
    print(
        f"ratio clone/pp: {best['pp'] / best['clone']:.3f} of the built-in's run-steps per second"
    )
    print(f"largest relative difference of the per-run metrics: {worst:.3g}")


if __name__ == "__main__":
    main()
