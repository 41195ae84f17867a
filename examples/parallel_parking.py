"""Parallel parking with two cusps: the waypoint file, and PP against UTPP on it.

``python examples/parallel_parking.py`` writes the bundled ``parallel_parking.csv`` from
:func:`utpp.sim.maneuver.parallel_parking_waypoints` (forward 8 m, a reversing S of two arcs of
the 5 m minimum turning radius into a slot 2.5 m to the right, forward 1.5 m; waypoints every
5 cm at most). ``--figure DIR`` then runs the bundled ``parallel_parking.toml`` with PP and with
UTPP (same seed: the same random numbers), and PP without noise, and writes
``DIR/parallel_parking.png`` and ``DIR/parallel_parking.md`` (per-segment metrics, mean and
95% interval over the runs).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.maneuver import parallel_parking_waypoints, run_maneuver
from utpp.sim.output import atomic_file, write_table
from utpp.study.stats import mean_ci
from utpp.viz.plotting import maneuver_figure, save_figure

METRICS = ("rms_lateral", "max_lateral", "rms_steer")


def write_waypoints(path: Path) -> None:
    points, directions = parallel_parking_waypoints()
    columns = {
        "x": np.char.mod("%.12g", points[:, 0]),
        "y": np.char.mod("%.12g", points[:, 1]),
        "direction": directions,
    }
    with atomic_file(path) as tmp:
        write_table(Path(tmp), columns)


def _cell(values: np.ndarray) -> str:
    """Mean and 95% t-interval, or the value of a single (noise-free) run."""
    return f"{float(values[0]):.4f}" if len(values) == 1 else mean_ci(values).format(4)


def figure(out: Path) -> str:
    base = load_config(EXAMPLES / "parallel_parking.toml")
    cases = {
        "PP w/o noise": {"controller.type": "pp", "noise.enabled": False, "simulation.runs": 1},
        "PP w/ noise": {"controller.type": "pp"},
        "UTPP w/ noise": {"controller.type": "utpp"},
    }
    results = {label: run_maneuver(apply_overrides(base, o)) for label, o in cases.items()}
    runs = base.simulation["runs"]
    lines = [
        f"Per segment, mean over {runs} runs with 95% t-interval (noise-free: one run) "
        f"(`examples/parallel_parking.toml`, seed {base.simulation['seed']}).",
        "",
        "| controller | segment | direction | length [m] | reached its end | "
        + " | ".join(f"{m} [m]" if "lateral" in m else f"{m} [rad]" for m in METRICS)
        + " |",
        "|" + "---|" * (5 + len(METRICS)),
    ]
    for label, result in results.items():
        reached = result.reached_end.sum(axis=0)
        for j, (seg, m) in enumerate(zip(result.segments, result.metrics(), strict=True)):
            cells = [label, str(j), "forward" if seg.direction > 0 else "reversing"]
            cells += [f"{seg.length:.3f}", f"{int(reached[j])}/{result.runs}"]
            cells += [_cell(getattr(m, name)) for name in METRICS]
            lines.append("| " + " | ".join(cells) + " |")
    pp, ut = results["PP w/ noise"].metrics(), results["UTPP w/ noise"].metrics()
    lines += [
        "",
        "UTPP minus PP, paired run by run (the same noise), mean and 95% t-interval:",
        "",
        "| segment | " + " | ".join(f"d {m}" for m in METRICS) + " |",
        "|" + "---|" * (1 + len(METRICS)),
    ]
    for j, (a, b) in enumerate(zip(pp, ut, strict=True)):
        diffs = [mean_ci(getattr(b, m) - getattr(a, m)).format(5) for m in METRICS]
        lines.append(f"| {j} | " + " | ".join(diffs) + " |")
    out.mkdir(parents=True, exist_ok=True)
    fig = maneuver_figure(
        results,
        title="Parallel parking, two cusps: run 0 of each case (PP and UTPP: the same noise)",
    )
    save_figure(fig, str(out / "parallel_parking.png"))
    table = "\n".join(lines) + "\n"
    (out / "parallel_parking.md").write_text(table, encoding="utf-8")
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, default=None, help="folder for figure and table")
    args = parser.parse_args()
    write_waypoints(EXAMPLES / "parallel_parking.csv")
    if args.figure is not None:
        print(figure(args.figure))


if __name__ == "__main__":
    main()
