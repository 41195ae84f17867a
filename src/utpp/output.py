"""Writing results to disk: all files of a command appear together or not at all."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utpp.simulate import SimulationResult

__all__ = ["TRAJECTORY_COLUMNS", "atomic_output", "write_json", "write_table", "write_trajectories"]

TRAJECTORY_COLUMNS = ("run", "step", "t", "x", "y", "yaw", "steer", "lateral")


@contextlib.contextmanager
def atomic_output(out_dir: str | Path) -> Iterator[Path]:
    """Yield a staging folder; on success move its files into ``out_dir``.

    If the body raises, nothing is moved and ``out_dir`` is left as it was (it is created only
    on success). Files are staged beside ``out_dir`` so the final moves are renames.
    """
    target = Path(out_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield stage
        target.mkdir(exist_ok=True)
        for item in sorted(stage.rglob("*")):
            dest = target / item.relative_to(stage)
            if item.is_dir():
                dest.mkdir(exist_ok=True)
            else:
                os.replace(item, dest)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def trajectory_table(result: SimulationResult) -> dict[str, np.ndarray]:
    """The long-format trajectory columns ``run, step, t, x, y, yaw, steer, lateral``."""
    runs, rows = result.runs, result.steps + 1
    return {
        "run": np.repeat(np.arange(result.first_run, result.first_run + runs), rows),
        "step": np.tile(np.arange(rows), runs),
        "t": np.tile(result.time, runs),
        "x": result.poses[..., 0].ravel(),
        "y": result.poses[..., 1].ravel(),
        "yaw": result.poses[..., 2].ravel(),
        "steer": result.steer.ravel(),
        "lateral": result.lateral.ravel(),
    }


def write_table(path: Path, columns: Mapping[str, Sequence[Any] | np.ndarray]) -> None:
    """Write equal-length columns as CSV; floats with 17 significant digits (round trip)."""
    names = list(columns)
    data = [np.asarray(columns[n]) for n in names]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        formatted = [
            np.char.mod("%.17g", col) if col.dtype.kind == "f" else col.astype(str) for col in data
        ]
        writer.writerows(zip(*formatted, strict=True))


def write_trajectories(path: Path, result: SimulationResult, fmt: str) -> Path | None:
    """Save trajectories as ``csv`` (long format) or ``npz`` (arrays); ``none`` saves nothing."""
    if fmt == "none":
        return None
    if fmt == "csv":
        target = path.with_suffix(".csv")
        write_table(target, trajectory_table(result))
        return target
    if fmt == "npz":
        target = path.with_suffix(".npz")
        np.savez_compressed(
            target,
            poses=result.poses,
            steer=result.steer,
            lateral=result.lateral,
            heading_error=result.heading_error,
            fallback=result.fallback,
            time=result.time,
            first_run=result.first_run,
        )
        return target
    raise ValueError(f"trajectory format must be 'csv', 'npz' or 'none', got {fmt!r}")


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write JSON with sorted keys, converting numpy scalars and arrays."""

    def default(obj: Any) -> Any:
        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        raise TypeError(f"cannot write {type(obj).__name__} to JSON")

    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=default) + "\n")
