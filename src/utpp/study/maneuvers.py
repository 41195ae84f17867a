"""Running a manoeuvre (``[road] type = "maneuver"``, :mod:`utpp.sim.maneuver`: a path with
cusps driven forward and reversing, segment by segment) and writing its result folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from utpp.errors import ParameterError
from utpp.sim.config import ExperimentConfig
from utpp.sim.inputs import FolderInputs
from utpp.sim.maneuver import (
    ManeuverResult,
    describe,
    maneuver_tables,
    run_maneuver,
    segment_seed,
)
from utpp.sim.output import atomic_output, provenance, write_json, write_table
from utpp.study.experiments import summarize
from utpp.viz.plotting import maneuver_figure, save_figure

__all__ = ["simulate_to", "write_maneuver"]


def simulate_to(
    out_dir: Path, config: ExperimentConfig, trajectories: str
) -> tuple[list[Path], str | None]:
    """``utpp simulate`` of a manoeuvre: its runs (:func:`utpp.sim.maneuver.run_maneuver`)
    written to ``out_dir`` (:func:`write_maneuver`). Returns the files written and the
    manoeuvre's description (:func:`utpp.sim.maneuver.describe`), to print."""
    moves = run_maneuver(config)
    return write_maneuver(out_dir, config, moves, trajectories), describe(moves)


def write_maneuver(
    out_dir: Path, config: Any, result: ManeuverResult, trajectories: str
) -> list[Path]:
    """Write ``config.toml``, ``trajectories.csv`` (or ``.npz``, or none), ``metrics.csv``
    (one row per run and segment), ``summary.json`` (per segment: direction, length, waypoint
    rows, runs that reached the cusp, means with 95% intervals) and ``maneuver.png``; the
    waypoint file is copied to ``road/`` and named relative to the folder, with its SHA-256
    (:mod:`utpp.sim.inputs`)."""
    if trajectories not in ("csv", "npz", "none"):
        raise ParameterError(
            f"trajectory format must be 'csv', 'npz' or 'none', got {trajectories!r}"
        )
    traj, metrics = maneuver_tables(result)
    reached = result.reached_end
    inputs = FolderInputs()
    with atomic_output(out_dir) as stage:
        (stage / "config.toml").write_text(inputs.toml(config), encoding="utf-8")
        if trajectories == "csv":
            write_table(stage / "trajectories.csv", traj)
        elif trajectories == "npz":
            np.savez_compressed(stage / "trajectories.npz", **traj)
        write_table(stage / "metrics.csv", metrics)
        write_json(
            stage / "summary.json",
            {
                **provenance(),
                "seed": result.seed,
                "runs": result.runs,
                "dt": result.dt,
                "segments": [
                    {
                        "segment": j,
                        "direction": seg.direction,
                        "length": seg.length,
                        "waypoint_rows": list(seg.rows),
                        "seed": segment_seed(result.seed, j),
                        "runs_reached_end": int(reached[:, j].sum()),
                        "fallback_steps": int(r.fallback.sum()),
                        "metrics": summarize(m),
                    }
                    for j, (seg, r, m) in enumerate(
                        zip(result.segments, result.results, result.metrics(), strict=True)
                    )
                ],
                "config": inputs.portable(config),
            },
        )
        label = str(config.controller["type"]).upper()
        save_figure(maneuver_figure({label: result}), str(stage / "maneuver.png"))
        inputs.write(stage)
        written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
    return [out_dir / name for name in written]
