"""Parameter sweeps of a controller comparison: ``utpp sweep``.

A sweep runs :func:`utpp.study.compare.compare` once per *cell* of a grid of config values::

    utpp sweep exp.toml --param uncertainty.vehicle.sigma_yaw_deg=1,5,10 \\
        --param uncertainty.vehicle.sigma_y=0.05,0.1 --controllers pp,utpp --runs 100 --out DIR

Cells
-----
The cells are the cartesian product of the ``--param`` values, in the order given, the last
parameter varying fastest (cell ``i`` is ``numpy.unravel_index(i, shape)``). Each cell is the
base config with the cell's values set (:func:`utpp.sim.config.apply_overrides`), compared over
the ``--controllers``. Every cell is validated (schema and cross-field checks of every
controller) before anything runs or is written. ``controller.type`` (given by
``--controllers``) and ``simulation.runs`` (``--runs``) cannot be swept, and a controller
spec may not override a swept key.

Seeding: common random numbers across cells
-------------------------------------------
Every cell uses the same root seed (``--seed``, default ``[simulation] seed``), exactly as
every controller within a cell does. The paper's noise is drawn independently of the
controller and of the covariance: run ``k`` draws the standard normals ``z`` of its noise
stream (Philox, :mod:`utpp.sim.simulate`) and the noise is ``S z`` for the cell's covariance
factor ``S``. Sweeping a sigma therefore rescales the *same* disturbances, so the curves over
a parameter are smooth and differences between cells reflect the parameter, not a new draw
of the noise (the lateral clamp, which depends on the pose, is the only exception). The
price: cells are not independent samples, so the intervals of two cells must not be combined
as if they were (treating them as independent is conservative for positively correlated
cells). For independent replicates, sweep ``simulation.seed`` itself.

Each cell is a pure function of its config, the controller specs and the runs, so the results
are identical to the last bit whichever backend (in-process, local processes, Dask) or number
of workers computes them.

Execution
---------
``workers=1`` runs in-process; ``workers > 1`` uses a ``ProcessPoolExecutor`` (spawned
processes); ``dask="local"`` starts a ``dask.distributed.LocalCluster`` of ``workers``
single-threaded worker processes; ``dask="tcp://HOST:PORT"`` connects to a running scheduler
(its workers need ``utpp`` installed). Workers only compute: the results come back to this
process, which writes the files, so remote workers need no shared file system.

Files in ``DIR`` (written incrementally, so not with :func:`utpp.sim.output.atomic_output`)
---------------------------------------------------------------------------------------
``sweep.json``
    The manifest, written before the first cell runs: params and values, controllers, runs,
    seed, the base config as a dict, cell count, package versions, and ``cell_checksums``:
    for every finished cell file its sha256 and row count. ``--resume`` refuses when params,
    controllers, runs or config differ from the command, and when the road file's bytes
    differ from the ones the sweep started on.
``road/``
    A copy of the road file (map or waypoint file); the manifest's config names it relative
    to the folder, with its SHA-256 (:mod:`utpp.sim.inputs`).
``cells/cell_<index>.csv`` (index zero-padded to 4 digits)
    The rows of one cell (columns as ``sweep.csv``), written as soon as the cell finishes, to
    a temporary file then renamed, so a half-written cell file never exists; then its
    checksum is added to ``sweep.json`` (rewritten the same way). An interrupted sweep keeps
    them; ``--resume`` reuses a cell only when its file matches its recorded checksum and row
    count, its header and its cell values: any other cell (never run, cut, grown, edited,
    without a checksum) is computed again, a damaged one with a line on stderr, so the
    resumed ``sweep.csv`` is byte for byte the one of an uninterrupted sweep.

The checksums live in the manifest rather than beside the cells so that ``cells/`` holds only
the cell tables; a crash between a cell file and its checksum costs recomputing that cell.
Stale temporary files of killed processes are removed on ``--resume``
(:func:`utpp.sim.output.remove_stale`).
``sweep.csv``
    All cells' rows in cell order: ``cell``, one column per swept key (by its dotted name;
    the resolved value, floats as their shortest round-trip ``repr``), then the columns of
    ``compare``'s ``summary.csv``: ``kind`` (``mean``, ``proportion`` or ``difference``:
    paired difference vs the first controller), ``controller``, ``reference``, ``metric``,
    ``unit``, ``n``, ``mean``, ``low``, ``high`` (95%), ``method``, ``excludes_zero``.
    Statistics in stored SI units with 17 significant digits: two sweeps of the same command
    give byte-identical files.
``metric_vs_<key>.png``
    Per swept key: RMS lateral offset [m] (top) and RMS steering angle [deg] (bottom) against
    the key's values, one line per controller with its 95% t-band; with other swept keys, one
    column of panels per combination of their values.
``heatmap_<key1>_<key2>.png``
    Exactly two swept keys and at least two controllers: the paired difference of the RMS
    lateral offset (second controller - first) over the grid, diverging colours centred at 0,
    each cell annotated (in mm), ``*`` and an outline where the 95% interval excludes 0.

Final files are each written to a temporary name and renamed at the end.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from utpp.errors import InterruptedRun, UtppError, one_line
from utpp.sim.config import ConfigError, ExperimentConfig, apply_overrides
from utpp.sim.experiment import build_experiment
from utpp.sim.inputs import FolderInputs, file_sha256
from utpp.sim.output import (
    OutputError,
    atomic_file,
    atomic_output,
    check_output,
    make_folder,
    provenance,
    remove_stale,
    sanitize_label,
    write_json,
    write_table,
)
from utpp.sim.progress import Progress
from utpp.sim.simulate import TooLargeError, check_memory
from utpp.study.compare import (
    SUMMARY_COLUMNS,
    compare,
    parse_specs,
    summary_table,
    toml_scalar,
)
from utpp.study.executors import DaskBackend, Results, in_process, in_processes
from utpp.study.stats import Interval
from utpp.viz.plotting import save_figure, sweep_heatmap_figure, sweep_metric_figure

__all__ = [
    "MANIFEST",
    "CellTask",
    "SweepCellFailed",
    "SweepInterrupted",
    "SweepParam",
    "SweepPlan",
    "SweepResult",
    "parse_params",
    "plan_sweep",
    "read_table",
    "run_cell",
    "run_sweep",
]

MANIFEST = "sweep.json"
CELLS = "cells"
TABLE = "sweep.csv"
CHECKSUMS = "cell_checksums"
"""Seconds to wait for a ``--dask`` scheduler before giving up."""
_RESERVED = {
    "controller.type": "given by --controllers",
    "simulation.runs": "given by --runs",
}
_FIGURE_METRICS = {
    "rms_lateral": ("RMS lateral offset [m]", 1.0),
    "rms_steer": ("RMS steering angle [deg]", 180.0 / math.pi),
}


class SweepInterrupted(InterruptedRun):
    """A sweep stopped before every cell finished (Ctrl-C, a lost worker, a failing cell).

    The finished cells are on disk; ``--resume`` runs the rest.
    """

    def __init__(self, message: str, *, done: int, total: int, keyboard: bool = False):
        super().__init__(message)
        self.done = done
        self.total = total
        self.keyboard = keyboard


class SweepCellFailed(UtppError, RuntimeError):
    """A cell refused its input (a user's controller that raised or returned a bad steering,
    a UKF that lost positive definiteness): rerunning would fail the same way, so the sweep
    stops with this error (exit code 2), and a sweep in which no cell finished leaves nothing
    in ``--out``."""


# --- parameters and cells -------------------------------------------------------------------


@dataclass(frozen=True)
class SweepParam:
    """One swept config key and its values (TOML scalars, as given)."""

    key: str
    values: tuple[Any, ...]


def parse_params(items: Sequence[str]) -> list[SweepParam]:
    """Parse ``--param KEY=V1,V2,...`` items (values are TOML scalars).

    Raises
    ------
    ConfigError
        Naming the item: no ``=``, empty key or value, a key given twice, a value given twice,
        a reserved key. Unknown keys and bad values are found by :func:`plan_sweep`.
    """
    if not items:
        raise ConfigError("--param: give at least one KEY=V1,V2,...")
    out: list[SweepParam] = []
    for item in items:
        key, eq, rest = (s.strip() for s in item.partition("="))
        if not eq:
            raise ConfigError(f"--param {item!r}: expected KEY=V1,V2,...")
        if not key:
            raise ConfigError(f"--param {item!r}: empty key")
        if key in _RESERVED:
            raise ConfigError(f"--param {key}: cannot be swept, it is {_RESERVED[key]}")
        if any(p.key == key for p in out):
            raise ConfigError(f"--param {key}: given twice")
        texts = [t.strip() for t in rest.split(",")]
        if not rest or any(not t for t in texts):
            raise ConfigError(f"--param {key}={rest}: empty value")
        try:
            values = tuple(toml_scalar(t) for t in texts)
        except ConfigError as exc:
            raise ConfigError(f"--param {key}: {exc}") from None
        for i, v in enumerate(values):
            if any(_same(v, w) for w in values[:i]):
                raise ConfigError(f"--param {key}={rest}: value {texts[i]} given twice")
        out.append(SweepParam(key, values))
    return out


def _same(a: Any, b: Any) -> bool:
    return (type(a) is type(b) and a == b) or (_number(a) and _number(b) and a == b)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _lookup(config: ExperimentConfig, dotted: str) -> Any:
    table: Any = config.to_dict()
    for part in dotted.split("."):
        table = table[part]
    return table


@dataclass(frozen=True)
class CellTask:
    """What a worker needs to compute one cell (picklable)."""

    index: int
    config: ExperimentConfig
    controllers: tuple[str, ...]
    runs: int


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the base config, the params and every cell's task.

    ``values[k][j]`` is the resolved (schema-typed) ``j``-th value of ``params[k]``.
    """

    base: ExperimentConfig
    params: tuple[SweepParam, ...]
    values: tuple[tuple[Any, ...], ...]
    controllers: tuple[str, ...]
    runs: int
    tasks: tuple[CellTask, ...]

    @property
    def labels(self) -> tuple[str, ...]:
        """The controller labels; the first is the reference."""
        return self.controllers

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.params)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)

    def cell_values(self, index: int) -> tuple[Any, ...]:
        """The resolved value of every key in cell ``index``."""
        idx = np.unravel_index(index, self.shape)
        return tuple(vals[int(j)] for vals, j in zip(self.values, idx, strict=True))

    def manifest(self) -> dict[str, Any]:
        """The contents of ``sweep.json``."""
        return {
            **provenance(),
            "params": [{"key": p.key, "values": list(p.values)} for p in self.params],
            "controllers": list(self.controllers),
            "runs": self.runs,
            "seed": int(self.base.simulation["seed"]),
            "seeding": "common random numbers: every cell and controller uses the same seed",
            "cells": len(self.tasks),
            "shape": list(self.shape),
            # the road file as the folder's copy, relative to it, with its SHA-256
            "config": FolderInputs().portable(self.base),
        }


def plan_sweep(
    config: ExperimentConfig,
    params: Sequence[SweepParam] | Sequence[str],
    controllers: str | Sequence[str],
    *,
    runs: int | None = None,
    seed: int | None = None,
) -> SweepPlan:
    """Validate a sweep and build every cell, before anything runs.

    Parameters
    ----------
    config : ExperimentConfig
        Base experiment.
    params : sequence of SweepParam or of ``"KEY=V1,V2"`` strings
    controllers : str or sequence of str
        Controller specs (:func:`utpp.study.compare.parse_specs`); the first is the reference.
    runs : int, optional
        Runs per controller and cell, >= 2 (default ``[simulation] runs``).
    seed : int, optional
        Root seed of every cell (default ``[simulation] seed``), see the module docstring.

    Raises
    ------
    ConfigError
        Naming the key and value (or the cell) that fails.
    """
    if all(isinstance(p, SweepParam) for p in params) and params:
        plist = [p for p in params if isinstance(p, SweepParam)]  # all of them
    else:
        plist = parse_params([str(p) for p in params])
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"--seed = {seed!r}: must be an integer >= 0")
        config = apply_overrides(config, {"simulation.seed": seed})
    runs = int(config.simulation["runs"]) if runs is None else runs
    specs = parse_specs(config, controllers, runs=runs)  # spec syntax and runs >= 2
    for spec in specs:
        for key, _ in spec.overrides:
            if any(p.key == key for p in plist):
                raise ConfigError(
                    f"--param {key}: also overridden by controller spec {spec.label!r}"
                )
    resolved: list[tuple[Any, ...]] = []
    for p in plist:
        vals = []
        for v in p.values:
            try:
                cfg = apply_overrides(config, {p.key: v})
                build_experiment(cfg)
                vals.append(_lookup(cfg, p.key))
            except ConfigError as exc:
                raise ConfigError(f"--param {p.key}={_text(v)}: {exc}") from None
        resolved.append(tuple(vals))
    labels = tuple(s.label for s in specs)
    tasks = []
    for index, combo in enumerate(itertools.product(*(p.values for p in plist))):
        assignment = {p.key: v for p, v in zip(plist, combo, strict=True)}
        try:
            cell = apply_overrides(config, assignment)
            built = parse_specs(cell, labels, runs=runs)  # every controller of the cell builds
        except ConfigError as exc:
            where = ", ".join(f"{k}={_text(v)}" for k, v in assignment.items())
            raise ConfigError(f"--param cell {index} ({where}): {exc}") from None
        for spec in built:  # before any cell runs
            samples = int(spec.config.controller.get("samples", 0)) if spec.kind == "mc-pp" else 0
            try:  # a cell's compare keeps the trajectories of every run
                check_memory(runs, int(spec.config.simulation["steps"]), runs, samples)
            except TooLargeError as exc:
                where = ", ".join(f"{k}={_text(v)}" for k, v in assignment.items())
                raise TooLargeError(
                    f"--param cell {index} ({where}), controller {spec.label!r}: {exc.estimate}",
                    exc.kept,
                    "use fewer runs (--runs) or steps ([simulation] steps)",
                ) from None
        tasks.append(CellTask(index, cell, labels, runs))
    return SweepPlan(
        base=config,
        params=tuple(plist),
        values=tuple(resolved),
        controllers=labels,
        runs=runs,
        tasks=tuple(tasks),
    )


def _text(v: Any) -> str:
    """A swept value as written in the tables: TOML-like, floats as shortest repr."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


# --- one cell -------------------------------------------------------------------------------


def run_cell(task: CellTask) -> dict[str, np.ndarray]:
    """Compare the controllers of one cell: the columns of ``compare``'s ``summary.csv``."""
    comparison = compare(task.config, list(task.controllers), runs=task.runs)
    return summary_table(comparison)


def _columns(plan: SweepPlan) -> list[str]:
    return ["cell", *plan.keys, *SUMMARY_COLUMNS]


def _cell_path(out: Path, index: int) -> Path:
    return out / CELLS / f"cell_{index:04d}.csv"


def _cell_columns(
    plan: SweepPlan, index: int, summary: Mapping[str, np.ndarray]
) -> dict[str, np.ndarray]:
    n = len(summary["kind"])
    columns: dict[str, np.ndarray] = {"cell": np.full(n, index, dtype=np.int64)}
    for key, value in zip(plan.keys, plan.cell_values(index), strict=True):
        columns[key] = np.asarray([_text(value)] * n, dtype=str)
    for name in SUMMARY_COLUMNS:
        columns[name] = np.asarray(summary[name])
    return columns


def _write_cell(out: Path, plan: SweepPlan, index: int, summary: Mapping[str, np.ndarray]) -> bytes:
    """Write the file of cell ``index`` atomically; return its bytes."""
    with atomic_file(_cell_path(out, index), out=out) as tmp:
        write_table(tmp, _cell_columns(plan, index, summary))
        data = tmp.read_bytes()
    return data


def _rows(data: bytes) -> list[list[str]]:
    """The CSV rows of a cell file, header first (UnicodeDecodeError, csv.Error)."""
    return list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))


def _checksum(data: bytes) -> dict[str, Any]:
    """The record of a cell file kept in the manifest: sha256 and number of data rows."""
    return {"rows": len(_rows(data)) - 1, "sha256": hashlib.sha256(data).hexdigest()}


def _verify_cell(
    out: Path, plan: SweepPlan, index: int, record: Any
) -> tuple[bytes | None, str | None]:
    """The bytes of cell ``index`` if its file can be trusted, else why not.

    Returns ``(bytes, None)`` for a file that matches its recorded checksum and row count and
    holds the plan's header and cell values in every row; ``(None, None)`` when there is no
    file (a cell never run); ``(None, reason)`` for a file that must not be reused.
    """
    path = _cell_path(out, index)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None, None
    except OSError as exc:
        return None, f"unreadable: {exc.strerror or exc}"
    if not isinstance(record, Mapping) or not {"rows", "sha256"} <= set(record):
        return None, f"no checksum recorded in {MANIFEST}"
    if hashlib.sha256(data).hexdigest() != record["sha256"]:
        return None, "checksum mismatch"
    try:
        rows = _rows(data)
    except (UnicodeDecodeError, csv.Error) as exc:
        return None, f"not a CSV table ({type(exc).__name__})"
    header, body = (rows[0], rows[1:]) if rows else (None, [])
    if header != _columns(plan):
        return None, "columns differ from the sweep's"
    if len(body) != record["rows"] or not body:
        return None, f"{len(body)} rows, {record['rows']} recorded"
    expected = [str(index), *(_text(v) for v in plan.cell_values(index))]
    for row in body:
        if len(row) != len(header) or row[: len(expected)] != expected:
            return None, "a row that is not of this cell"
    return data, None


def _where(plan: SweepPlan, index: int) -> str:
    values = plan.cell_values(index)
    return ", ".join(f"{k}={_text(v)}" for k, v in zip(plan.keys, values, strict=True))


# --- the sweep ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : Path
    plan : SweepPlan
    ran : tuple of int
        Cells computed by this call, in cell order.
    resumed : tuple of int
        Cells found finished on disk (``resume=True``).
    files : list of Path
        The final files: ``sweep.csv`` and the figures.
    elapsed : float
        Wall time [s] of this call.
    backend : str
    damaged : tuple of int
        Cells whose file on disk failed verification (``resume=True``) and were computed
        again (they are also in ``ran``).
    """

    out: Path
    plan: SweepPlan
    ran: tuple[int, ...]
    resumed: tuple[int, ...]
    files: list[Path] = field(default_factory=list)
    elapsed: float = 0.0
    backend: str = ""
    damaged: tuple[int, ...] = ()


def _normalize(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True))


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _check_manifest(out: Path, plan: SweepPlan) -> dict[str, Any]:
    """The manifest in ``out``, after checking it describes ``plan``."""
    path = out / MANIFEST
    if not path.is_file():
        raise ConfigError(f"--resume: {path} not found (nothing to resume)")
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--resume: cannot read {path} ({one_line(exc)})") from None
    if not isinstance(old, dict):
        raise ConfigError(f"--resume: {path} is not a sweep manifest")
    new = _normalize(plan.manifest())
    old_road = (old.get("config") or {}).get("road") or {}
    was, now = old_road.get("sha256"), new["config"]["road"].get("sha256")
    if now is not None and was is None and "file" in old_road:
        # a manifest of a utpp before portable folders: the road file by its absolute path
        new = _normalize({**plan.manifest(), "config": plan.base.to_dict()})
    elif now is not None and was != now:
        raise ConfigError(
            f"--resume: [road] file = {plan.base.road['file']!r} has sha256 {now!r}, the sweep "
            f"in {out} ran on {was!r} ({MANIFEST}): the file changed; restore it, or start the "
            "sweep in another folder"
        )
    for name in ("params", "controllers", "runs"):
        if old.get(name) != new[name]:
            raise ConfigError(
                f"--resume: {name} differ from {path}: {json.dumps(old.get(name))} there, "
                f"{json.dumps(new[name])} now"
            )
    if old.get("config") != new["config"]:
        a, b = _flat(old.get("config") or {}), _flat(new["config"])
        diff = sorted(k for k in set(a) | set(b) if a.get(k, None) != b.get(k, None))
        key = diff[0] if diff else "?"
        raise ConfigError(
            f"--resume: config {key} differs from {path}: {a.get(key)!r} there, {b.get(key)!r} now"
        )
    return old


def _write_road(out: Path, plan: SweepPlan) -> None:
    """Copy the road file of the sweep to ``out/road/`` (:mod:`utpp.sim.inputs`), unless the
    copy is there with the same bytes (a resumed sweep)."""
    inputs = FolderInputs()
    road = inputs.portable(plan.base)["road"]
    if "sha256" not in road:
        return
    copy = out / road["file"]
    if copy.is_file() and file_sha256(copy) == road["sha256"]:
        return
    with atomic_output(out) as stage:
        inputs.write(stage)


def _write_manifest(out: Path, manifest: Mapping[str, Any]) -> None:
    with atomic_file(out / MANIFEST, out=out) as tmp:
        write_json(tmp, manifest)


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    resume: bool = False,
    progress: bool | None = None,
    figures: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run (or resume) a planned sweep into ``out``; see the module docstring for the files.

    Parameters
    ----------
    plan : SweepPlan
        From :func:`plan_sweep`.
    out : path
        Output folder.
    workers : int, optional
        Worker processes, >= 1 (default ``os.cpu_count()``); 1 runs in-process (without
        ``dask``). Workers are spawned, so a script calling this with ``workers > 1`` needs
        the usual ``if __name__ == "__main__":`` guard. For cheap cells (a few ms each)
        process start-up dominates and ``workers=1`` is fastest.
    dask : str, optional
        ``"local"`` for a LocalCluster of ``workers`` processes, or a scheduler address
        ``"tcp://HOST:PORT"``.
    resume : bool
        Continue the sweep in ``out``: refuse if its manifest differs from ``plan``, reuse
        only the cell files that pass verification (checksum, row count, header, cell
        values) and compute every other cell.
    progress : bool, optional
        Draw a progress bar on stderr; default: when stderr is a terminal.
    figures : bool
        Write the figures (``sweep.csv`` is always written).
    log : callable, optional
        Receives one line per damaged cell found by ``resume``, e.g. ``cell 3 (KEY=0.1):
        damaged (checksum mismatch), recomputed``; default: print it on stderr.

    Raises
    ------
    ConfigError
        Before anything is written: bad workers or dask address (or no scheduler there),
        dask not installed, an existing sweep in ``out`` without ``resume``, a manifest that
        differs with ``resume``.
    OutputError
        ``out`` cannot be written (checked before anything runs).
    SweepCellFailed
        A cell refused its input (:class:`~utpp.errors.UtppError`, e.g. a user's controller
        that failed); the finished cells are kept, and nothing is left if none finished.
    SweepInterrupted
        Ctrl-C, a lost worker or a cell that failed otherwise; the finished cells are kept.
    """
    t0 = time.perf_counter()
    out = Path(out)
    say = log if log is not None else _stderr_line
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers = {workers!r}: must be an integer >= 1")
    if dask is not None and dask != "local" and "://" not in dask:
        raise ConfigError(
            f"--dask {dask!r}: must be 'local' or a scheduler address tcp://HOST:PORT"
        )
    check_output(out)
    cells: dict[int, bytes] = {}  # verified or written bytes of every finished cell
    damaged: list[tuple[int, str]] = []
    if resume:
        manifest = _check_manifest(out, plan)
        recorded = manifest.get(CHECKSUMS)
        recorded = recorded if isinstance(recorded, Mapping) else {}
        for t in plan.tasks:
            name = _cell_path(out, t.index).name
            data, problem = _verify_cell(out, plan, t.index, recorded.get(name))
            if data is not None:
                cells[t.index] = data
            elif problem is not None:
                damaged.append((t.index, problem))
    else:
        if (out / MANIFEST).exists() or (out / CELLS).exists():
            raise ConfigError(
                f"--out {out}: already holds a sweep; use --resume to continue it, "
                "or choose another folder"
            )
        manifest = plan.manifest()
    done = sorted(cells)
    checksums = {_cell_path(out, i).name: _checksum(data) for i, data in cells.items()}
    manifest = {**manifest, CHECKSUMS: checksums}
    pending = [t for t in plan.tasks if t.index not in cells]
    backend_name = "in-process"
    backend: DaskBackend | None = None
    if pending and dask is not None:
        backend = DaskBackend(dask, workers)
        backend_name = f"dask {dask}" + (f" ({workers} workers)" if dask == "local" else "")
        backend.start()  # before writing anything: a bad address writes nothing
    elif pending and workers > 1:
        backend_name = f"{min(workers, len(pending))} processes"
    for index, problem in damaged:
        say(f"cell {index} ({_where(plan, index)}): damaged ({problem}), recomputed")
    show = sys.stderr.isatty() if progress is None else progress
    bar: Progress | None = None
    ran: list[int] = []
    # a new sweep into a missing or empty folder: what it wrote goes if no cell finishes
    fresh = not resume and not (out.is_dir() and any(out.iterdir()))
    existed = out.is_dir()
    try:
        make_folder(out / CELLS, out=out)
        _write_road(out, plan)
        if resume:
            remove_stale(out)
            remove_stale(out / CELLS)
        else:
            _write_manifest(out, manifest)
        if pending:
            results: Results[dict[str, np.ndarray]]
            if backend is not None:
                results = backend.run(run_cell, pending)
            elif workers > 1:
                results = in_processes(run_cell, pending, workers)
            else:
                results = in_process(run_cell, pending)
            if show:
                bar = Progress("sweep", len(plan.tasks), "cells", show=True, delay=0.0)
                bar.update(len(done))
            try:
                for index, summary in results:
                    cells[index] = _write_cell(out, plan, index, summary)
                    checksums[_cell_path(out, index).name] = _checksum(cells[index])
                    _write_manifest(out, manifest)  # after the cell: a record means a file
                    ran.append(index)
                    if bar is not None:
                        bar.update(len(done) + len(ran))
            except KeyboardInterrupt:
                raise SweepInterrupted(
                    f"interrupted after {len(done) + len(ran)} of {len(plan.tasks)} cells",
                    done=len(done) + len(ran),
                    total=len(plan.tasks),
                    keyboard=True,
                ) from None
            except OutputError:
                raise
            except UtppError as exc:  # the cell's input: the same on a rerun
                finished = len(done) + len(ran)
                if fresh and finished == 0:
                    _remove_written(out, existed)
                    kept = "nothing was written"
                else:
                    kept = (
                        f"the {finished} finished cells are kept in {out}: fix the cause, then "
                        "rerun with --resume"
                    )
                raise SweepCellFailed(
                    f"a cell failed after {finished} of {len(plan.tasks)} cells: "
                    f"{one_line(exc, limit=1000)}; {kept}"  # our own message: whole
                ) from exc
            except Exception as exc:
                raise SweepInterrupted(
                    f"stopped after {len(done) + len(ran)} of {len(plan.tasks)} cells: "
                    f"{type(exc).__name__}: {one_line(exc)}",
                    done=len(done) + len(ran),
                    total=len(plan.tasks),
                ) from exc
            finally:
                results.close()  # stops the workers now, not when garbage collected
                if bar is not None:
                    bar.close()
    finally:
        if backend is not None:
            backend.close()
    files = [_write_table(out, plan, cells)]
    if figures:
        files += _write_figures(out, plan)
    return SweepResult(
        out=out,
        plan=plan,
        ran=tuple(sorted(ran)),
        resumed=tuple(done),
        files=files,
        elapsed=time.perf_counter() - t0,
        backend=backend_name,
        damaged=tuple(index for index, _ in damaged),
    )


def _remove_written(out: Path, existed: bool) -> None:
    """Remove what a new sweep wrote into ``out`` (missing or empty before it began)."""
    if not existed:
        shutil.rmtree(out, ignore_errors=True)
        return
    for entry in out.iterdir():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def _stderr_line(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _write_table(out: Path, plan: SweepPlan, cells: Mapping[int, bytes]) -> Path:
    """Concatenate the cells' verified bytes (in cell order) into ``sweep.csv``.

    The cell files end their lines with ``\\r\\n`` (:func:`utpp.sim.output.write_table`);
    ``sweep.csv`` with ``\\n``.
    """
    parts = []
    for i, task in enumerate(plan.tasks):
        text = cells[task.index].decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
        _, _, body = text.partition("\n")
        parts.append(text if i == 0 else body)
    path = out / TABLE
    with atomic_file(path, out=out) as tmp:
        tmp.write_text("".join(parts), encoding="utf-8", newline="")
    return path


def read_table(path: str | Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv`` as dicts of strings."""
    with Path(path).open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- figures --------------------------------------------------------------------------------


def _axis(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Numeric abscissae, or positions with tick labels for non-numeric values."""
    if all(_number(v) for v in values):
        return np.asarray(values, dtype=np.float64), None
    return np.arange(len(values), dtype=np.float64), [_text(v) for v in values]


def _save(fig: Any, path: Path) -> Path:

    with atomic_file(path, out=path.parent) as tmp:  # the temporary name ends in .png
        save_figure(fig, str(tmp))
    return path


def _write_figures(out: Path, plan: SweepPlan) -> list[Path]:

    rows = read_table(out / TABLE)
    by = {(int(r["cell"]), r["kind"], r["controller"], r["metric"]): r for r in rows}
    shape, keys, labels = plan.shape, plan.keys, plan.labels
    colors = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    files = []
    for k, key in enumerate(keys):
        x, ticks = _axis(plan.values[k])
        others = [j for j in range(len(keys)) if j != k]
        panels: dict[str, dict[str, dict[str, Interval]]] = {}
        for combo in itertools.product(*(range(shape[j]) for j in others)):
            title = ", ".join(
                f"{keys[j]} = {_text(plan.values[j][c])}"
                for j, c in zip(others, combo, strict=True)
            )
            panel: dict[str, dict[str, Interval]] = {}
            for metric in _FIGURE_METRICS:
                lines = {}
                for label in labels:
                    cells = []
                    for i in range(shape[k]):
                        idx = list(combo)
                        idx.insert(k, i)
                        cells.append(int(np.ravel_multi_index(idx, shape)))
                    got = [by[(c, "mean", label, metric)] for c in cells]
                    lines[label] = Interval(
                        mean=np.asarray([float(r["mean"]) for r in got]),
                        low=np.asarray([float(r["low"]) for r in got]),
                        high=np.asarray([float(r["high"]) for r in got]),
                        n=plan.runs,
                        level=0.95,
                        method=got[0]["method"],
                    )
                panel[metric] = lines
            panels[title] = panel
        fig = sweep_metric_figure(
            x,
            panels,
            metrics=_FIGURE_METRICS,
            xlabel=key,
            xticklabels=ticks,
            colors=colors,
            title=f"{', '.join(labels)}: mean over {plan.runs} runs per cell (95% t-band)",
        )
        files.append(_save(fig, out / f"metric_vs_{sanitize_label(key)}.png"))
    if len(keys) == 2 and len(labels) >= 2:
        ref, other = labels[0], labels[1]
        mean, low, high = (np.empty(shape) for _ in range(3))
        for i, j in itertools.product(range(shape[0]), range(shape[1])):
            r = by[(int(np.ravel_multi_index((i, j), shape)), "difference", other, "rms_lateral")]
            mean[i, j], low[i, j], high[i, j] = (
                1000.0 * float(r[f]) for f in ("mean", "low", "high")
            )
        fig = sweep_heatmap_figure(
            mean,
            low,
            high,
            yticklabels=[_text(v) for v in plan.values[0]],
            xticklabels=[_text(v) for v in plan.values[1]],
            ylabel=keys[0],
            xlabel=keys[1],
            title=f"RMS lateral offset, paired difference {other} - {ref} [mm]\n"
            f"mean over {plan.runs} runs per cell",
            cbar_label=f"{other} - {ref} [mm]",
        )
        name = f"heatmap_{sanitize_label(keys[0])}_{sanitize_label(keys[1])}.png"
        files.append(_save(fig, out / name))
    return files
