"""Per-step cost of CommonRoad's st and std models against the exact kinematic bicycle,
timed in the same run.

The case is ``examples/curves_utpp.toml`` (UTPP with the paper's noise on esmini's
curves.xodr, lane -1) with ``[vehicle] model`` set to ``exact``, ``st`` and ``std``
(``parameters = "bmw_320i"``; exact with the same wheelbase ``a + b``), at the file's 5 m/s and
at 20 m/s. Each figure is ``simulate(..., trajectories=False)`` of ``--runs`` runs x
``--steps`` steps on one thread, the best of ``--repeat`` rounds, the three models of a speed
interleaved in every round (the cores are shared, so only the ratios mean something);
compilation is excluded (one small call first). Target: st within 2x of exact.

The sub-steps of the models' RK4 (``utpp.kernels.dynamics``): at most 8 ms, shorter where the
model's fastest mode is quick; std's wheel-spin mode makes it stiff, the more so the slower
the car (``h lambda = 0.5``: about 0.15 ms a sub-step at 5 m/s, 0.6 ms at 20 m/s), so std's
ratio grows as the speed falls.

Run: ``.venv/bin/python bench/vehicle_models.py [--runs N] [--steps N] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import time

import numba

from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.vehicles.parameters import VehicleParameters

MODELS = ("exact", "st", "std")
SPEEDS = (5.0, 20.0)


def curves_kwargs(keys: dict[str, object], runs: int, steps: int) -> dict[str, object]:
    """``simulate``'s arguments for ``examples/curves_utpp.toml`` with the dotted ``keys`` and
    ``runs`` x ``steps``."""
    config = load_config(EXAMPLES / "curves_utpp.toml")
    keys = {**keys, "simulation.runs": runs, "simulation.steps": steps}
    return build_experiment(apply_overrides(config, keys)).simulate_kwargs()


def best_times(cases: dict[str, dict[str, object]], repeat: int) -> dict[str, float]:
    """The best of ``repeat`` wall times [s] of ``simulate(**kwargs, trajectories=False)``
    for each case, the cases interleaved in every round; each case is compiled (or loaded from
    the cache) first, outside the timing, by a call of 2 runs x 5 steps."""
    quiet = {"trajectories": False, "progress": lambda *_: None}
    for kw in cases.values():
        simulate(**{**kw, "runs": 2, "steps": 5}, **quiet)
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeat):
        for name, kw in cases.items():
            began = time.perf_counter()
            simulate(**kw, **quiet)
            best[name] = min(best[name], time.perf_counter() - began)
    return best


def kwargs(model: str, speed: float, runs: int, steps: int) -> dict[str, object]:
    keys: dict[str, object] = {"vehicle.model": model, "vehicle.speed": speed}
    if model == "exact":
        keys["vehicle.wheelbase"] = VehicleParameters("bmw_320i").wheelbase
    else:
        keys["vehicle.parameters"] = "bmw_320i"
    return curves_kwargs(keys, runs, steps)


def one_thread_arguments(description: str) -> argparse.Namespace:
    """``--runs``, ``--steps`` and ``--repeat`` of a bench of the curves case on one numba
    thread (set here), with the line that says so printed."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    numba.set_num_threads(1)
    print(f"UTPP on curves.xodr lane -1, {args.runs} runs x {args.steps} steps, one thread, "
          f"best of {args.repeat}")  # fmt: skip
    return args


def main() -> None:
    args = one_thread_arguments(__doc__.splitlines()[0])
    print("| speed | model | ns per run-step | x exact |")
    print("|---:|---|---:|---:|")
    for speed in SPEEDS:
        best = best_times({m: kwargs(m, speed, args.runs, args.steps) for m in MODELS}, args.repeat)
        for m in MODELS:
            ns = best[m] / (args.runs * args.steps) * 1e9
            print(f"| {speed:g} m/s | {m} | {ns:,.0f} | {best[m] / best['exact']:.2f}x |")


if __name__ == "__main__":
    main()
