"""The page of ``utpp report`` for a ``utpp replay`` folder: the recorded drive on its path.

The folder keeps the poses steered and the paths (``drive.npz``) beside the steering of each
controller (``steering.csv``), so nothing is re-read from the bag. The page shows the
recorded poses on the path (the first path used; the experiment's ``[road]`` when the replay
had no path topic) with a time slider, each controller's steering (the front wheel of its
vehicle drawn at its angle) and the lateral offset over time, on a uniform time axis of the
median period between pose stamps. A drive of more than :data:`MAX_POSES` poses is shown
every k-th pose.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from utpp.roads.base import Road
from utpp.roads.curve import CurveRoad, Polyline
from utpp.sim.config import load_config
from utpp.sim.experiment import build_experiment
from utpp.sim.metrics import LANE_HALF_WIDTH
from utpp.viz.report.replay import ReportError, road_outline

__all__ = ["MAX_POSES", "replay_page_data"]

MAX_POSES = 20_000
"""Poses per controller on a page (about 1 MB of data per controller)."""


def _road(folder: Path, drive: Any) -> Road:
    offsets = drive["path_offsets"]
    if len(offsets) > 1 and offsets[1] > 0:
        point = load_config(folder / "experiment.toml").controller["lookahead_point"]
        return CurveRoad(Polyline(drive["path_points"][offsets[0] : offsets[1]]), point)
    return build_experiment(load_config(folder / "experiment.toml")).road


def replay_page_data(folder: Path, encode: Any, scales: dict[str, float]) -> dict[str, Any]:
    """The page data of a replay folder, as :func:`utpp.viz.report.page.report_data` gives
    them for the other folders (``encode`` and ``scales``: its delta encoding)."""
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        with np.load(folder / "drive.npz") as npz:
            drive = {k: npz[k] for k in npz.files}
        with (folder / "steering.csv").open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, ValueError, KeyError) as exc:
        raise ReportError(f"{folder}: cannot read the replay folder: {exc}") from None
    poses = drive["poses"]
    n = len(poses)
    step = max(1, -(-n // MAX_POSES))
    keep = np.arange(0, n, step)
    labels = [c["label"] for c in summary["controllers"]]
    steer = {label: np.empty(n) for label in labels}
    lateral = np.empty(n)
    counts = dict.fromkeys(labels, 0)
    for r in rows:
        label = r["controller"]
        i = counts[label]
        steer[label][i] = float(r["steer"])
        if label == labels[0]:
            lateral[i] = float(r["lateral"])
        counts[label] = i + 1
    if any(c != n for c in counts.values()):
        raise ReportError(f"{folder}: steering.csv and drive.npz disagree on the poses")
    stamps = drive["stamps"]
    dt = float(np.median(np.diff(stamps))) * 1e-9 * step if n > 1 else 0.1
    road = _road(folder, drive)
    outline = road_outline(road, band=LANE_HALF_WIDTH, near=poses[:, :2])
    mm, rad, yaw = scales["mm"], scales["steer"], scales["yaw"]
    road_data: dict[str, Any] = {
        "cx": encode(outline.center[:, 0], mm),
        "cy": encode(outline.center[:, 1], mm),
        "closed": outline.closed,
        "band": outline.band,
    }
    wheelbase = float(load_config(folder / "experiment.toml").vehicle["wheelbase"])
    colors = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
    controllers = []
    for c, label in enumerate(labels):
        run = {
            "run": 0,
            "n": int(keep.size),
            "x": encode(poses[keep, 0], mm),
            "y": encode(poses[keep, 1], mm),
            "yaw": encode(poses[keep, 2], yaw),
            "steer": encode(steer[label][keep], rad),
            "lat": encode(lateral[keep], mm),
        }
        kind = label.partition(":")[0]
        controllers.append(
            {"label": label, "kind": kind, "color": colors[c % len(colors)],
             "wheelbase": wheelbase, "runs": [run]}
        )  # fmt: skip
    shown = "" if step == 1 else f", every {step}th of {n} poses shown"
    return {
        "title": f"utpp replay: {', '.join(labels)} on {Path(summary['bag']).name} "
        f"{summary['pose_topic']} ({summary['time_span']['duration_s']:.1f} s{shown}; "
        "open loop: the recorded poses)",
        "dt": dt,
        "road": road_data,
        "controllers": controllers,
    }
