"""Running experiment configurations and writing their outputs.

A manoeuvre (``[road] type = "maneuver"``) is run and written by :mod:`utpp.study.maneuvers`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from utpp.sim.config import ExperimentConfig, dump_config
from utpp.sim.experiment import build_experiment, build_road
from utpp.sim.inputs import FolderInputs
from utpp.sim.metrics import METRIC_NAMES, METRIC_UNITS, RunMetrics
from utpp.sim.output import atomic_output, provenance, write_json, write_table, write_trajectories
from utpp.sim.scenarios import PAPER_CASES, PAPER_ROADS, paper_config
from utpp.sim.simulate import SimulationResult, result_metrics, simulate
from utpp.study.stats import mean_ci
from utpp.viz.plotting import paper_figure, save_figure, simulation_figure

if TYPE_CHECKING:
    from utpp.roads.base import Road

__all__ = [
    "FIGURE_RUNS",
    "reproduce_paper",
    "run_config",
    "simulate_to",
    "summarize",
    "write_simulation",
]

FIGURE_RUNS = 50
"""Runs drawn in ``simulation.png`` (:func:`utpp.viz.plotting.simulation_figure`): the runs
whose trajectories ``utpp simulate --trajectories none`` keeps."""


def run_config(config: ExperimentConfig, *, keep_runs: int | None = None) -> SimulationResult:
    """Simulate every run of a validated experiment configuration; ``keep_runs``: keep the
    trajectories of the first runs only (:func:`utpp.sim.simulate.simulate`), the metrics of
    all."""
    return simulate(**build_experiment(config).simulate_kwargs(), keep_runs=keep_runs)


def simulate_to(
    out_dir: Path, config: ExperimentConfig, trajectories: str
) -> tuple[list[Path], str | None]:
    """``utpp simulate`` of an experiment on a road that is no manoeuvre: its runs
    (:func:`run_config`) written to ``out_dir`` (:func:`write_simulation`); with
    ``trajectories="none"`` only the :data:`FIGURE_RUNS` of the figure keep their rows.
    Returns the files written and no text to print."""
    keep = FIGURE_RUNS if trajectories == "none" else None
    experiment = build_experiment(config)
    result = simulate(**experiment.simulate_kwargs(), keep_runs=keep)
    return write_simulation(out_dir, config, result, trajectories, road=experiment.road), None


def summarize(metrics: RunMetrics) -> dict[str, dict[str, Any]]:
    """Mean, 95% t-interval (when there are >= 2 runs), min and max of each metric."""
    out: dict[str, dict[str, Any]] = {}
    for name, values in metrics.as_columns().items():
        v = values.astype(np.float64)
        entry: dict[str, Any] = {
            "unit": METRIC_UNITS[name],
            "mean": float(v.mean()),
            "min": float(v.min()),
            "max": float(v.max()),
        }
        if v.size >= 2:
            ci = mean_ci(v)
            entry["ci95"] = [float(ci.low), float(ci.high)]
        out[name] = entry
    return out


def write_simulation(
    out_dir: Path,
    config: ExperimentConfig,
    result: SimulationResult,
    trajectories: str,
    *,
    road: Road | None = None,
) -> list[Path]:
    """Write ``config.toml``, trajectories, ``metrics.csv``, ``summary.json`` and a figure.

    A road file is copied to ``road/`` and ``config.toml`` names the copy relative to it,
    with its SHA-256 (:mod:`utpp.sim.inputs`), so the folder reports and re-runs wherever it
    is moved; ``summary.json`` holds the same configuration. The metrics and summary cover
    every run of ``result.metrics``; the trajectories and the figure, the runs whose rows
    ``result`` kept (all but for ``run_config(keep_runs=...)``, which
    ``trajectories="none"`` needs only :data:`FIGURE_RUNS` of). ``road``, the road the runs
    were simulated on, is built from ``config`` when not given.
    """

    metrics = result_metrics(result)
    if road is None:
        road = build_road(config.road)
    inputs = FolderInputs()
    with atomic_output(out_dir) as stage:
        (stage / "config.toml").write_text(inputs.toml(config), encoding="utf-8")
        write_trajectories(stage / "trajectories", result, trajectories)
        runs = np.arange(result.first_run, result.first_run + metrics.runs)
        write_table(stage / "metrics.csv", {"run": runs, **metrics.as_columns()})
        write_json(
            stage / "summary.json",
            {
                **provenance(),
                "seed": result.seed,
                "runs": metrics.runs,
                "steps": result.steps,
                "dt": result.dt,
                "fallback_steps": int(metrics.fallback_count.sum()),
                "metrics": summarize(metrics),
                "config": inputs.portable(config),
            },
        )
        figure = simulation_figure(road, result, max_runs=FIGURE_RUNS)
        save_figure(figure, str(stage / "simulation.png"))
        inputs.write(stage)
        written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
    return [out_dir / name for name in written]


_TABLE_METRICS = ("rms_lateral", "max_lateral", "mean_heading_error", "rms_steer")


def reproduce_paper(out_dir: Path, *, runs: int = 100, steps: int = 300, seed: int = 0) -> str:
    """The paper's Figures 9 and 10 and a Monte Carlo table of its six cases.

    Writes, per road (``straight``, ``circle``): ``<road>.png`` (run 0 of each case, the
    paper's layout), ``<road>_<case>.csv`` (trajectories of all runs) and ``<road>_<case>.toml``
    (the configuration); and ``metrics.csv`` / ``metrics.md`` over all runs with 95%
    t-intervals. All noisy cases of a road use the same seed, so PP and UTPP see the same
    random numbers. Returns the markdown table.
    """

    rows: list[dict[str, Any]] = []
    with atomic_output(out_dir) as stage:
        for road_name in PAPER_ROADS:
            results: dict[str, SimulationResult] = {}
            road = None
            for case, spec in PAPER_CASES.items():
                config = paper_config(road_name, case, steps=steps, runs=runs, seed=seed)
                experiment = build_experiment(config)
                road = experiment.road
                result = simulate(**experiment.simulate_kwargs())
                results[spec["label"]] = result
                (stage / f"{road_name}_{case}.toml").write_text(dump_config(config))
                write_trajectories(stage / f"{road_name}_{case}", result, "csv")
                metrics = result_metrics(result)
                row: dict[str, Any] = {"road": road_name, "case": spec["label"], "runs": runs}
                for name in _TABLE_METRICS:
                    ci = mean_ci(getattr(metrics, name))
                    row[name] = ci
                row["fallback_steps"] = int(metrics.fallback_count.sum())
                rows.append(row)
            assert road is not None
            caption = _CAPTIONS[road_name].format(steps=steps, seconds=steps * 0.1, seed=seed)
            circle = road_name == "circle"
            fig = paper_figure(
                road,
                results,
                title=_TITLES[road_name],
                caption=caption,
                equal_aspect=circle,
                time_panel=circle,
            )
            save_figure(fig, str(stage / f"{road_name}.png"))
        table = _markdown(rows, runs)
        (stage / "metrics.md").write_text(table + "\n", encoding="utf-8")
        columns: dict[str, list[Any]] = {"road": [], "case": [], "runs": []}
        for row in rows:
            for key in ("road", "case", "runs"):
                columns[key].append(row[key])
            for name in _TABLE_METRICS:
                ci = row[name]
                for suffix, value in (("mean", ci.mean), ("ci_low", ci.low), ("ci_high", ci.high)):
                    columns.setdefault(f"{name}_{suffix}", []).append(float(value))
            columns.setdefault("fallback_steps", []).append(row["fallback_steps"])
        write_table(stage / "metrics.csv", {k: np.asarray(v) for k, v in columns.items()})
    return table


_TITLES = {
    "straight": "Straight road y = 0 (paper Fig. 9)",
    "circle": "Circular road, R = 5 m, centre (0, 5) (paper Fig. 10)",
}
_COMMON = (
    "Run 0 of each case, seed {seed}, {steps} steps ({seconds:g} s). As in the paper: start "
    "(0, 0.5) m, yaw 0; K_d = 1 s, v = 1 m/s, L_V = 1 m, T = 0.1 s; alpha = 0.001, kappa = 0; "
    "sigma = (0 m, 0.1 m, 10 deg); pose update eq. 30-33, noise eq. 46. Our choices: duration, "
    "seed, noise lateral bound 0.5 m (not given in the paper)."
)
_CAPTIONS = {
    "straight": _COMMON,
    "circle": _COMMON + " Added: the steering over time (bottom), since x is not monotone.",
}


def _markdown(rows: list[dict[str, Any]], runs: int) -> str:
    heads = ["road", "case"] + [f"{n} [{METRIC_UNITS[n]}]" for n in _TABLE_METRICS]
    heads.append("fallback steps")
    lines = [
        f"Mean over {runs} runs with 95% t-interval (run-to-run spread; the noise-free case "
        "is deterministic).",
        "",
        "| " + " | ".join(heads) + " |",
        "|" + "---|" * len(heads),
    ]
    for row in rows:
        cells = [row["road"], row["case"]] + [row[n].format(4) for n in _TABLE_METRICS]
        cells.append(str(row["fallback_steps"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


assert set(_TABLE_METRICS) <= set(METRIC_NAMES)
