"""``utpp report DIR``: one self-contained HTML page of a ``simulate``, ``compare`` or
``sweep`` result folder.

The page is plain HTML with canvas drawing and one small inline script (``page.js``, no
library): the data are a few arrays of numbers, and a plotting library's offline bundle
(several MB of JavaScript) would outweigh them. Everything is inline, nothing is fetched,
so the file opens from disk, offline.

Data are inline JSON, rounded to what can be seen and delta-encoded (each array holds its
first rounded value and then the differences, small integers): positions and lengths in mm,
angles in 1e-4 rad (steering) or mrad (yaw). A 20-run comparison of two controllers on the
1.15 km ``curves.xodr`` road is about 3 MB.
"""

from __future__ import annotations

import csv
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from utpp import __version__
from utpp.errors import ParameterError
from utpp.sim.metrics import LANE_HALF_WIDTH, METRIC_DISPLAY, METRIC_NAMES
from utpp.sim.output import atomic_file, sanitize_label
from utpp.viz.report.recorded import replay_page_data
from utpp.viz.report.replay import (
    ControllerReplay,
    ReportError,
    check_reproduced,
    load_config_file,
    read_metrics,
    replay_controller,
    road_outline,
)

__all__ = ["folder_kind", "folder_replays", "parse_runs", "report_data", "write_report"]

COLORS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip
"""Controller colours (matplotlib's tab10, as the figures)."""

MM, STEER, YAW = 1000.0, 1e4, 1000.0
"""Scales of the encoded integers: mm, 1e-4 rad, mrad."""


def folder_kind(folder: Path) -> str:
    """``"simulate"``, ``"compare"`` or ``"sweep"``: which command wrote ``folder``."""
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder")
    if (folder / "sweep.json").is_file():
        return "sweep"
    if (folder / "comparison.json").is_file():
        return "compare"
    if (folder / "steering.csv").is_file() and (folder / "drive.npz").is_file():
        return "replay"
    if (folder / "summary.json").is_file() and (folder / "config.toml").is_file():
        return "simulate"
    raise ReportError(
        f"{folder}: not a utpp result folder (expected comparison.json, sweep.json, or "
        "summary.json and config.toml, as written by utpp compare, sweep or simulate)"
    )


DEFAULT_REPLAYS = 20
"""Runs replayed without ``--runs``: the first 20 (a 20-run compare on a 1 km road is ~3 MB)."""


_RUNS_PART = re.compile(r"\s*([0-9]+)\s*(?:-\s*([0-9]+)\s*)?")


def parse_runs(text: str | None, available: int) -> list[int]:
    """The run indices of ``--runs`` (``"0,3,5"`` or ``"0-4"`` ranges), default the first
    :data:`DEFAULT_REPLAYS`. The runs from the first to the last wanted one are
    re-simulated (``"0,999"`` simulates 1000 runs).

    Each number is checked against the ``available`` runs of the folder before a range is
    expanded (``0-99999999999`` is refused at once, not after filling the memory).
    """
    if text is None:
        return list(range(min(available, DEFAULT_REPLAYS)))
    spans: list[tuple[int, int]] = []
    for part in text.split(","):
        found = _RUNS_PART.fullmatch(part)
        if found is None:
            raise ReportError(
                f"--runs {text!r}: {part.strip()!r} is not a run number or a range like 0-4"
            )
        first, last = found[1], found[2] if found[2] is not None else found[1]
        for number in (first, last):  # compared as text first: no int of 5000 digits
            if len(number.lstrip("0")) > len(str(available)) or int(number) >= available:
                raise ReportError(
                    f"--runs {text!r}: run {number} is beyond the folder's runs "
                    f"0..{available - 1} (it has {available})"
                )
        a, b = int(first), int(last)
        if b < a:
            raise ReportError(f"--runs {text!r}: the range {a}-{b} is reversed (write {b}-{a})")
        spans.append((a, b))
    return sorted({run for a, b in spans for run in range(a, b + 1)})


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ReportError(f"{path}: cannot read ({exc})") from None
    if not isinstance(data, dict):
        raise ReportError(f"{path}: not a utpp manifest")
    return data


def _read_csv(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        raise ReportError(f"{path}: not found (the folder is not a complete utpp result)")
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- encoding -------------------------------------------------------------------------------


def encode(values: NDArray[np.float64], scale: float) -> list[int]:
    """Delta encoding: ``[q_0, q_1 - q_0, ...]`` of ``q = round(values * scale)``; the page
    decodes ``cumsum / scale``. Non-finite values are not allowed."""
    q = np.rint(np.asarray(values, dtype=np.float64) * scale)
    if not np.all(np.isfinite(q)):
        raise ParameterError("encode: values must be finite")
    q = q.astype(np.int64)
    return np.diff(q, prepend=0).tolist()


def decode(codes: list[int], scale: float) -> NDArray[np.float64]:
    """The inverse of :func:`encode` (to its rounding), as the page computes it."""
    return np.cumsum(np.asarray(codes, dtype=np.int64)) / scale


def _finite_or(values: NDArray[np.float64], fill: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.where(np.isfinite(values), values, fill)


def _run_payload(replay: ControllerReplay, i: int) -> dict[str, Any]:
    r = replay.result
    n = int(r.row_counts[i])
    xy = r.poses[i, :n, :2]
    out: dict[str, Any] = {
        "run": r.first_run + i,
        "n": n,
        "x": encode(xy[:, 0], MM),
        "y": encode(xy[:, 1], MM),
        "yaw": encode(r.poses[i, :n, 2], YAW),
        "steer": encode(r.steer[i, :n], STEER),
        "lat": encode(r.lateral[i, :n], MM),
    }
    if r.observed is not None:  # the pose the controller saw (measurement model)
        out["ox"] = encode(_finite_or(replay.seen[i, :n, 0], xy[:, 0]), MM)
        out["oy"] = encode(_finite_or(replay.seen[i, :n, 1], xy[:, 1]), MM)
    if replay.kind != "stanley":
        t0 = replay.targets[i, :n, 0]
        out["tx"] = encode(_finite_or(t0[:, 0], xy[:, 0]), MM)
        out["ty"] = encode(_finite_or(t0[:, 1], xy[:, 1]), MM)
    if replay.kind == "utpp":
        # the other six sigma points' targets, relative to the mean pose's (mm)
        rel = replay.targets[i, :n, 1:] - replay.targets[i, :n, :1]
        sig = [encode(_finite_or(rel[:, k, c], np.zeros(n)), MM) for k in range(6) for c in (0, 1)]
        out["sig"] = [codes if any(codes) else [] for codes in sig]  # []: all 0
    return out


def _replay_payload(replays: list[ControllerReplay]) -> list[dict[str, Any]]:
    out = []
    for c, replay in enumerate(replays):
        out.append(
            {
                "label": replay.label,
                "kind": replay.kind,
                "color": COLORS[c % len(COLORS)],
                "wheelbase": replay.wheelbase,
                "runs": [_run_payload(replay, i) for i in range(replay.result.runs)],
            }
        )
    return out


def _road_payload(replays: list[ControllerReplay], band: float) -> dict[str, Any]:
    paths = np.concatenate([rp.result.poses[..., :2].reshape(-1, 2) for rp in replays])
    outline = road_outline(replays[0].road, band=band, near=paths)
    road: dict[str, Any] = {
        "cx": encode(outline.center[:, 0], MM),
        "cy": encode(outline.center[:, 1], MM),
        "closed": outline.closed,
        "band": outline.band,
    }
    if outline.left is not None and outline.right is not None:
        for name, edge in (("l", outline.left), ("r", outline.right)):
            road[name + "x"] = encode(edge[:, 0], MM)
            road[name + "y"] = encode(edge[:, 1], MM)
    return road


# --- tables ---------------------------------------------------------------------------------


def _metric_info() -> dict[str, dict[str, Any]]:
    """Display name, unit and factor from the stored unit of every metric (as summary.md)."""
    info = {}
    for name in METRIC_NAMES:
        label, unit, factor, decimals = METRIC_DISPLAY[name]
        info[name] = {"label": label, "unit": unit, "factor": factor, "decimals": decimals}
    return info


def _summary_rows(rows: list[dict[str, str]]) -> list[list[Any]]:
    """``[kind, controller, reference, metric, n, mean, low, high, excludes_zero]``."""

    def num(v: str) -> float | None:
        x = float(v)
        return x if math.isfinite(x) else None

    return [
        [
            r["kind"],
            r["controller"],
            r["reference"],
            r["metric"],
            int(r["n"]),
            num(r["mean"]),
            num(r["low"]),
            num(r["high"]),
            r["excludes_zero"],
        ]
        for r in rows
    ]


def _per_run(rows: list[dict[str, str]], label: str | None) -> dict[str, Any]:
    """Per-run metrics by controller: ``{label: {metric: [values]}}`` and the runs."""
    out: dict[str, dict[str, list[float | None]]] = {}
    for r in rows:
        key = label if label is not None else r["controller"]
        table = out.setdefault(key, {"run": []} | {m: [] for m in METRIC_NAMES})
        table["run"].append(int(r["run"]))
        for m in METRIC_NAMES:
            v = float(r[m])
            table[m].append(float(f"{v:.6g}") if math.isfinite(v) else None)
    return out


# --- the folders ----------------------------------------------------------------------------


def folder_replays(
    folder: str | Path, runs: str | None = None
) -> tuple[list[ControllerReplay], list[int]]:
    """The controllers' replays of a ``simulate`` or ``compare`` folder.

    Re-simulates runs ``min(runs) .. max(runs)`` of every controller from the folder's
    experiment files and checks them against its ``metrics.csv``
    (:func:`utpp.viz.report.replay.check_reproduced`).

    Returns
    -------
    replays : list of ControllerReplay
        In the folder's controller order.
    keep : list of int
        Indices of the wanted runs within each replay's runs.

    Raises
    ------
    ReportError
        A sweep folder (it keeps no runs), a missing file, bad ``runs``, a run that does
        not reproduce.
    """
    folder = Path(folder)
    kind = folder_kind(folder)
    if kind == "sweep":
        raise ReportError(
            f"{folder}: a sweep keeps no runs to replay; replay one of its cells with "
            "utpp compare and its configuration"
        )
    metrics = read_metrics(folder / "metrics.csv")
    if kind == "simulate":
        config = load_config_file(folder / "config.toml")
        entries = [(str(config.controller["type"]), config)]
        available = int(config.simulation["runs"])
    else:
        manifest = _read_json(folder / "comparison.json")
        entries = []
        for entry in manifest["controllers"]:
            label = entry["label"]
            name = entry.get("config_file", f"config_{sanitize_label(label)}.toml")
            entries.append((label, load_config_file(folder / name)))
        available = int(manifest["runs"])
    selected = parse_runs(runs, available)
    replays = []
    for label, config in entries:
        replay = replay_controller(label, config, (selected[0], selected[-1] + 1))
        rows = metrics if kind == "simulate" else [r for r in metrics if r["controller"] == label]
        check_reproduced(replay, rows, folder / "metrics.csv")
        replays.append(replay)
    return replays, [i - selected[0] for i in selected]


def _simulate_data(folder: Path, runs: str | None) -> dict[str, Any]:
    summary = _read_json(folder / "summary.json")
    replays, keep = folder_replays(folder, runs)
    label = replays[0].label
    rows = []
    stored = summary.get("metrics", {})
    for name in (n for n in METRIC_NAMES if n in stored):
        entry = stored[name]
        lo, hi = entry.get("ci95", [None, None])
        rows.append(["mean", label, "", name, int(summary["runs"]), entry["mean"], lo, hi, ""])
    return {
        "title": f"utpp simulate: {label}, {summary['runs']} runs of {summary['steps']} steps",
        "dt": float(summary["dt"]),
        "replays": replays,
        "keep": keep,
        "summary": rows,
        "perrun": _per_run(read_metrics(folder / "metrics.csv"), label),
    }


def _compare_data(folder: Path, runs: str | None) -> dict[str, Any]:
    manifest = _read_json(folder / "comparison.json")
    replays, keep = folder_replays(folder, runs)
    labels = ", ".join(manifest["labels"])
    return {
        "title": f"utpp compare: {labels}, {manifest['runs']} runs of up to "
        f"{manifest['steps']} steps",
        "dt": float(manifest["dt"]),
        "replays": replays,
        "keep": keep,
        "summary": _summary_rows(_read_csv(folder / "summary.csv")),
        "perrun": _per_run(read_metrics(folder / "metrics.csv"), None),
    }


def _sweep_data(folder: Path) -> dict[str, Any]:
    manifest = _read_json(folder / "sweep.json")
    if (folder / "sweep.csv").is_file():
        rows = _read_csv(folder / "sweep.csv")
    else:  # an interrupted sweep: the finished cells
        rows = [
            r for path in sorted((folder / "cells").glob("cell_*.csv")) for r in _read_csv(path)
        ]
    params = manifest.get("params", [])
    keys = [p["key"] for p in params]
    cells: dict[int, dict[str, Any]] = {}
    for r in rows:
        i = int(r["cell"])
        cell = cells.setdefault(i, {"cell": i, "values": [r[k] for k in keys], "rows": []})
        cell["rows"].append(_summary_rows([r])[0])
    shape = [len(p["values"]) for p in params]
    total = int(np.prod(shape)) if shape else 0
    return {
        "title": f"utpp sweep: {', '.join(manifest['controllers'])} over "
        f"{' x '.join(keys)} ({len(cells)} of {total} cells, {manifest['runs']} runs each)",
        "sweep": {
            "keys": keys,
            "values": [[str(v) for v in p["values"]] for p in params],
            "shape": shape,
            "controllers": manifest["controllers"],
            "cells": [cells[i] for i in sorted(cells)],
        },
        "replays": [],
        "summary": [],
        "perrun": {},
    }


def report_data(folder: str | Path, runs: str | None = None) -> dict[str, Any]:
    """The page's data (a JSON-able dict) of a result folder.

    Parameters
    ----------
    folder : path
        A folder written by ``utpp simulate``, ``compare`` or ``sweep``.
    runs : str, optional
        The runs to replay (``"0,3"`` or ``"0-4"``; default all). A sweep has no replays.

    Raises
    ------
    ReportError
        Not a result folder, a missing or unreadable file, a run that does not reproduce.
    """
    folder = Path(folder)
    kind = folder_kind(folder)
    if kind == "replay":  # a recorded drive: its poses, no re-simulation, no metrics
        scales = {"mm": MM, "steer": STEER, "yaw": YAW}
        page = replay_page_data(folder, encode, scales)
        return {
            "kind": kind, "title": page.pop("title"), "folder": folder.resolve().name,
            "version": __version__, "metrics": _metric_info(), "summary": [], "perrun": {},
            "scales": scales, **page,
        }  # fmt: skip
    if kind == "sweep":
        raw = _sweep_data(folder)
    elif kind == "compare":
        raw = _compare_data(folder, runs)
    else:
        raw = _simulate_data(folder, runs)
    data: dict[str, Any] = {
        "kind": kind,
        "title": raw["title"],
        "folder": folder.resolve().name,
        "version": __version__,
        "metrics": _metric_info(),
        "summary": raw["summary"],
        "perrun": raw["perrun"],
        "scales": {"mm": MM, "steer": STEER, "yaw": YAW},
    }
    if "sweep" in raw:
        data["sweep"] = raw["sweep"]
    replays: list[ControllerReplay] = raw["replays"]
    if replays:
        data["dt"] = raw["dt"]
        data["road"] = _road_payload(replays, LANE_HALF_WIDTH)
        payload = _replay_payload(replays)
        for entry in payload:
            entry["runs"] = [entry["runs"][i] for i in raw["keep"]]
        data["controllers"] = payload
    return data


_PLACEHOLDER = re.compile(r"@TITLE@|/\*@STYLE@\*/|/\*@SCRIPT@\*/|@DATA@")


def render(data: dict[str, Any]) -> str:
    """The HTML page of :func:`report_data`'s data: the template with the style, the script
    and the data inline (``<`` escaped in the JSON, so no text in it can end the script)."""
    here = resources.files("utpp.viz.report")
    template = (here / "page.html").read_text(encoding="utf-8")
    style = (here / "page.css").read_text(encoding="utf-8")
    script = (here / "page.js").read_text(encoding="utf-8")
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    title = data["title"].replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    parts = {"@TITLE@": title, "/*@STYLE@*/": style, "/*@SCRIPT@*/": script, "@DATA@": blob}
    # one pass: a placeholder inside a substituted text (a label's "@DATA@") stays text
    return _PLACEHOLDER.sub(lambda m: parts[m[0]], template)


def write_report(
    folder: str | Path, out: str | Path | None = None, runs: str | None = None
) -> Path:
    """Write ``report.html`` (or ``out``) for a result folder; returns the path.

    The file is written to a temporary name and renamed (:func:`utpp.sim.output.atomic_file`).
    """
    folder = Path(folder)
    target = Path(out) if out is not None else folder / "report.html"
    html = render(report_data(folder, runs))
    with atomic_file(target) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return target
