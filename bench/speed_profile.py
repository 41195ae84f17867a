"""Per-step cost of a speed profile and of a localization delay against the same case without
them, timed in the same run.

The case is ``examples/curves_utpp.toml`` (UTPP with the paper's noise on esmini's
curves.xodr, lane -1, the exact bicycle at 5 m/s) as it is, with ``[speed_profile]``
(``max_lateral_accel = 0.5``, ``max_accel = 1``, ``max_brake = 2``: slower in the curves), with
``[noise] localization_delay = 0.3`` (3 periods), and with both. Each figure is
``simulate(..., trajectories=False)`` of ``--runs`` runs x ``--steps`` steps on one thread, the
best of ``--repeat`` rounds, the cases interleaved in every round (the cores are shared, so
only the ratios mean something); compilation is excluded (one small call first). The
profile's computation (once per simulation, in the figure) is timed on its own too.

Run: ``.venv/bin/python bench/speed_profile.py [--runs N] [--steps N] [--repeat N]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from utpp.roads.table import build_table

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vehicle_models import (  # bench/vehicle_models.py, beside this file
    best_times,
    curves_kwargs,
    one_thread_arguments,
)

PROFILE = {
    "speed_profile.max_lateral_accel": 0.5,
    "speed_profile.max_accel": 1.0,
    "speed_profile.max_brake": 2.0,
}
CASES = {
    "as it is": {},
    "speed profile": PROFILE,
    "localization delay": {"noise.localization_delay": 0.3},
    "both": {**PROFILE, "noise.localization_delay": 0.3},
}


def kwargs(keys: dict[str, object], runs: int, steps: int) -> dict[str, object]:
    return curves_kwargs({**keys, "vehicle.model": "exact"}, runs, steps)


def main() -> None:
    args = one_thread_arguments(__doc__.splitlines()[0])
    cases = {name: kwargs(keys, args.runs, args.steps) for name, keys in CASES.items()}
    best = best_times(cases, args.repeat)
    base = best["as it is"]
    print("| case | ns per run-step | x as it is |")
    print("|---|---:|---:|")
    for name, seconds in best.items():
        ns = seconds / (args.runs * args.steps) * 1e9
        print(f"| {name} | {ns:,.0f} | {seconds / base:.2f}x |")
    e = cases["speed profile"]
    table = build_table(e["road"])
    profile = e["speed_profile"]
    began = time.perf_counter()
    for _ in range(args.repeat):
        _, speeds = profile.speeds(table)  # type: ignore[attr-defined]
    each = (time.perf_counter() - began) / args.repeat
    print(f"the profile of the lane ({speeds.size} stations): {each * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
