"""Side-by-side Monte Carlo comparison of controllers: ``utpp compare``.

A comparison runs several variants of one experiment file, e.g. ``pp,utpp,utpp:ut.alpha=1``:
each *controller spec* is a registered controller type (``pp``, ``utpp``, ``mc-pp``,
``ci-pp``, ``stanley`` or one registered with :func:`utpp.controllers.register`), optionally
followed by ``:`` and ``key=value`` overrides of config keys, separated by ``;`` or further ``:``
(``utpp:ut.alpha=1:controller.min_lookahead=0.5``). Values are TOML scalars (``1``, ``0.5``,
``true``, ``"cw"``; a bare word that is not TOML is taken as a string). The spec text is the
controller's label.

Common random numbers
---------------------
Every controller is simulated with the same root seed, so run ``k`` of every controller draws
the same standard normals ``z`` (Philox stream 0 of ``(seed, k)``, see :mod:`utpp.sim.simulate`).
The paper's noise model (eq. 46) draws the noise independently of the controller's actions:
the noise added at step ``j`` is ``S z_j`` for the covariance factor ``S``, ``z_j`` a pure
function of ``(seed, k, j)``. Paired differences of per-run metrics
(:func:`utpp.study.stats.paired_difference_ci`) therefore remove the run-to-run variation common to
both controllers and are much narrower than two independent intervals.

Controllers that sample (``mc-pp``) draw from a separate stream (1), and the measurement
model's measurement and road error draws come from streams 2 and 3 (see
:mod:`utpp.sim.simulate`), so the noise of run ``k`` stays common to every controller.

The *realized* noise is not exactly common, though: the lateral bound of
:class:`utpp.uncertainty.noise.PaperNoise` clamps a redrawn pose to a band around the road, and
whether
(and how far) it clamps depends on the pose. Once two controllers' paths diverge, the same
``z_k`` may be clamped for one and not the other. The pairing stays valid (same ``z``, and the
differences are computed per run), it is just not a perfect "same disturbance" pairing.

Outputs (:func:`write_comparison`)
----------------------------------
``metrics.csv``
    One long table, one row per controller and run: ``controller, run`` then every metric of
    :data:`utpp.sim.metrics.METRIC_NAMES` (SI units as stored: m, rad, rad/s, s).
``summary.csv``
    One row per interval: ``kind`` (``mean``, ``proportion`` or ``difference``),
    ``controller``, ``reference`` (the first controller, for differences), ``metric``, ``unit``,
    ``n``, ``mean``, ``low``, ``high`` (95%), ``method``, ``excludes_zero`` (``yes``/``no`` for
    differences, empty otherwise). Differences are ``controller - reference``.
``summary.md``
    The same as two markdown tables (angles in degrees), also returned for printing.
``config_<label>.toml``
    The resolved configuration of each controller (re-runnable with ``utpp simulate``);
    its road file is the folder's copy, named relative to it with its SHA-256.
``road/``
    A copy of the road file (map or waypoint file) the controllers ran on
    (:mod:`utpp.sim.inputs`), so the folder reports wherever it is moved.
``comparison.json``
    Labels, file names, runs, seed, steps, package versions.
``lateral_over_time.png``, ``rms_lateral_distribution.png``, ``paths.png``
    Mean ``|e(t)|`` with a 95% t-band (below it, the paired difference of ``|e(t)|`` vs the
    first controller with its 95% paired band); the per-run RMS lateral offsets; up to 50
    paths per controller over the road.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from utpp.controllers import registry
from utpp.roads.base import Road
from utpp.sim.config import (
    CONTROLLER_TYPES,  # noqa: F401 - re-exported, the built-in types
    ConfigError,
    ExperimentConfig,
    apply_overrides,
)
from utpp.sim.experiment import Experiment, build_experiment
from utpp.sim.inputs import FolderInputs
from utpp.sim.metrics import METRIC_DISPLAY, METRIC_NAMES, METRIC_UNITS, RunMetrics
from utpp.sim.output import atomic_output, provenance, sanitize_label, write_json, write_table
from utpp.sim.simulate import SimulationResult, result_metrics, simulate
from utpp.study.stats import Interval, mean_ci, paired_difference_ci, proportion_ci
from utpp.viz.plotting import (
    comparison_paths_figure,
    lateral_bands_figure,
    metric_distribution_figure,
    save_figure,
)

__all__ = [
    "MAX_PATHS",
    "SUMMARY_COLUMNS",
    "Comparison",
    "ControllerResult",
    "ControllerSpec",
    "compare",
    "parse_specs",
    "summary_markdown",
    "summary_table",
    "write_comparison",
]

MAX_PATHS = 50
"""Paths per controller kept for the overlay figure."""

SUMMARY_COLUMNS = (
    "kind",
    "controller",
    "reference",
    "metric",
    "unit",
    "n",
    "mean",
    "low",
    "high",
    "method",
    "excludes_zero",
)
"""Columns of ``summary.csv``."""

#: Metrics of the tables: all but ``settled``, which is reported as a proportion.
TABLE_METRICS: tuple[str, ...] = tuple(n for n in METRIC_NAMES if n != "settled")

# Set for every controller by the comparison itself; a spec may not change them.
_RESERVED = {
    "controller.type": "given by the spec's controller type",
    "simulation.runs": "set for all controllers (use --runs)",
    "simulation.seed": "set for all controllers (use --seed): common random numbers",
}


# --- controller specs -----------------------------------------------------------------------


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a comparison: its label (the spec text) and resolved config, and
    the experiment :func:`parse_specs` built from it to validate it (:meth:`built`)."""

    label: str
    kind: str
    overrides: tuple[tuple[str, Any], ...]
    config: ExperimentConfig
    experiment: Experiment | None = dataclasses.field(default=None, compare=False, repr=False)

    def built(self) -> Experiment:
        """The experiment of :attr:`config`: the one built when the spec was parsed, or a
        new one for a spec made by hand."""
        return self.experiment if self.experiment is not None else build_experiment(self.config)

    @property
    def file_stem(self) -> str:
        """The label made safe for file names (see :func:`sanitize_label`)."""
        return sanitize_label(self.label)


def toml_scalar(text: str) -> Any:
    """A command-line value as a TOML scalar: ``1`` an int, ``0.5`` a float, ``true`` a bool,
    ``"a b"`` a string; a bare word that is no TOML value is kept as the string itself.

    Raises
    ------
    ConfigError
        For a TOML value that is not a scalar (an array or a table).
    """
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string; the schema says whether a string is allowed
    if not isinstance(value, bool | int | float | str):
        raise ConfigError(f"{text!r}: must be a TOML scalar (number, true/false or string)")
    try:  # inside brackets, a comment after the value would swallow the closing one
        tomllib.loads(f"v = [{text}]")
    except tomllib.TOMLDecodeError:
        raise _TrailingText(
            f"{text!r}: not one TOML value (text after it, such as a # comment, is not allowed)"
        ) from None
    return value


class _TrailingText(ConfigError):
    """A value followed by more text (a ``# comment``), which the label would carry."""


def _split_item(item: str) -> tuple[str, tuple[tuple[str, Any], ...]]:
    kind, sep, rest = item.partition(":")
    kind = kind.strip()
    registry.controller_class(kind)  # unknown controller type 'kind' (allowed: ...)
    overrides: list[tuple[str, Any]] = []
    if sep:
        # a ':' inside a value (entry=my.py:Mine) does not start an override: only one
        # followed by key=
        for part in re.split(r"[;:](?=\s*[\w.]+\s*=)", rest):
            key, eq, value = (s.strip() for s in part.partition("="))
            if not eq or not key:
                raise ConfigError(f"{part.strip()!r}: expected an override key=value")
            if key in _RESERVED:
                raise ConfigError(
                    f"{key}: cannot be overridden per controller, it is {_RESERVED[key]}"
                )
            if key in dict(overrides):
                raise ConfigError(f"{key}: given twice")
            try:
                overrides.append((key, toml_scalar(value)))
            except _TrailingText:
                raise ConfigError(
                    f"{key} = {value!r}: not one TOML value (text after it, such as a # "
                    "comment, is not allowed in a label)"
                ) from None
    return kind, tuple(overrides)


def parse_specs(
    config: ExperimentConfig,
    specs: str | Sequence[str],
    *,
    runs: int | None = None,
    seed: int | None = None,
) -> list[ControllerSpec]:
    """Resolve controller specs against a base config.

    Parameters
    ----------
    config : ExperimentConfig
        The base experiment.
    specs : str or sequence of str
        A comma-separated list (``"pp,utpp:ut.alpha=1"``) or its items.
    runs : int, optional
        Monte Carlo runs for every controller (>= 2); default ``[simulation] runs``.
    seed : int, optional
        Root seed for every controller (>= 0); default ``[simulation] seed``.

    Returns
    -------
    list of ControllerSpec
        In the given order; each config is validated and buildable.

    Raises
    ------
    ConfigError
        One line naming the spec and the problem: unknown controller type, malformed
        override, unknown key or bad value (from the schema), duplicate label, fewer than
        2 runs.
    """
    items = specs.split(",") if isinstance(specs, str) else list(specs)
    items = [item.strip() for item in items]
    if not items or any(not item for item in items):
        raise ConfigError(f"--controllers {','.join(items)!r}: empty controller spec")
    runs = config.simulation["runs"] if runs is None else runs
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 2:
        raise ConfigError(f"runs = {runs!r}: a comparison needs >= 2 runs (use --runs N)")
    common: dict[str, Any] = {"simulation.runs": runs}
    if seed is not None:
        common["simulation.seed"] = seed
    out: list[ControllerSpec] = []
    labels: dict[str, str] = {}
    stems: dict[str, str] = {}
    for item in items:
        if item in labels:
            raise ConfigError(f"controller spec {item!r}: duplicate label")
        try:
            kind, overrides = _split_item(item)
            resolved = apply_overrides(
                config, {**common, "controller.type": kind, **dict(overrides)}
            )
            experiment = build_experiment(resolved)  # cross-field checks before simulating
        except ConfigError as exc:
            raise ConfigError(f"controller spec {item!r}: {exc}") from None
        stem = sanitize_label(item)
        if stem in stems:
            raise ConfigError(
                f"controller specs {stems[stem]!r} and {item!r} give the same file name "
                f"{stem!r}; write one differently"
            )
        labels[item] = kind
        stems[stem] = item
        out.append(ControllerSpec(item, kind, overrides, resolved, experiment))
    return out


# --- computation ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ControllerResult:
    """What a comparison keeps of one controller's runs.

    Attributes
    ----------
    spec : ControllerSpec
    metrics : RunMetrics
        Per-run metrics, runs ``0 .. runs-1``.
    time : ndarray, shape (steps + 1,)
        Sample times [s].
    abs_lateral : Interval
        Mean over runs of ``|e(t)|`` [m] per time step with its 95% Student-t band; fields
        are arrays of shape (steps + 1,).
    paths : ndarray, shape (min(runs, 50), steps + 1, 2)
        Rear-axle ``(x, y)`` [m] of the first runs, for the overlay figure.
    road : Road
    fallback_steps : int
        Total number of look-ahead fallbacks over all runs and steps.
    abs_lateral_difference : Interval or None
        Mean over runs of ``|e(t)| - |e_ref(t)|`` [m] per time step, against the first
        controller, with its 95% paired t-band; None for the first controller itself and
        where the time axes differ.
    """

    spec: ControllerSpec
    metrics: RunMetrics
    time: NDArray[np.float64]
    abs_lateral: Interval
    paths: NDArray[np.float64]
    road: Road
    fallback_steps: int
    abs_lateral_difference: Interval | None = None

    @property
    def label(self) -> str:
        return self.spec.label


@dataclass(frozen=True, eq=False)
class Comparison:
    """Controllers simulated on the same random numbers; the first is the reference.

    Attributes
    ----------
    results : tuple of ControllerResult
        In spec order.
    runs : int
    seed : int
        Root seed shared by every controller.
    steps : int
        Configured steps per run (a run on an open road ends earlier, at the road's end).
    """

    results: tuple[ControllerResult, ...]
    runs: int
    seed: int
    steps: int = 0

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(r.label for r in self.results)

    @property
    def reference(self) -> ControllerResult:
        """The first controller, against which differences are taken."""
        return self.results[0]

    @property
    def metrics(self) -> dict[str, RunMetrics]:
        """Per-run metrics by label."""
        return {r.label: r.metrics for r in self.results}

    def __getitem__(self, label: str) -> ControllerResult:
        for r in self.results:
            if r.label == label:
                return r
        raise KeyError(label)


def compare(
    config: ExperimentConfig,
    specs: str | Sequence[str],
    *,
    runs: int | None = None,
    seed: int | None = None,
) -> Comparison:
    """Simulate every controller spec with common random numbers.

    Parameters
    ----------
    config : ExperimentConfig
        Base experiment; each spec sets ``controller.type`` and its overrides on it.
    specs : str or sequence of str
        Controller specs, see :func:`parse_specs`; the first is the reference.
    runs : int, optional
        Monte Carlo runs per controller, >= 2 (default ``[simulation] runs``).
    seed : int, optional
        Root seed shared by all controllers (default ``[simulation] seed``).

    Returns
    -------
    Comparison

    Raises
    ------
    ConfigError
        For a bad spec, before anything is simulated.
    """
    parsed = parse_specs(config, specs, runs=runs, seed=seed)
    results = []
    reference: SimulationResult | None = None
    for spec in parsed:
        experiment = spec.built()  # built once, by parse_specs
        result = simulate(**experiment.simulate_kwargs())
        # over time: the rows every run reached (runs on an open road end at its end)
        n = int(result.row_counts.min())
        difference = None
        if reference is None:
            reference = result
            n_ref = n
        elif np.array_equal(result.time[:n], reference.time[:n]) and n == n_ref:
            difference = paired_difference_ci(
                np.abs(result.lateral[:, :n]), np.abs(reference.lateral[:, :n]), axis=0
            )
        metrics = result_metrics(result)  # the loop's, computed as the runs ended
        results.append(
            ControllerResult(
                spec=spec,
                metrics=metrics,
                time=result.time[:n],
                abs_lateral=mean_ci(np.abs(result.lateral[:, :n]), axis=0),
                paths=result.poses[:MAX_PATHS, :, :2].copy(),
                road=experiment.road,
                fallback_steps=int(metrics.fallback_count.sum()),
                abs_lateral_difference=difference,
            )
        )
    first = parsed[0].config.simulation
    return Comparison(
        results=tuple(results),
        runs=int(first["runs"]),
        seed=int(first["seed"]),
        steps=int(first["steps"]),
    )


# --- tables ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Row:
    kind: str
    controller: str
    reference: str
    metric: str
    interval: Interval

    @property
    def excludes_zero(self) -> str:
        if self.kind != "difference":
            return ""
        return "no" if self.interval.contains(0.0) else "yes"


def _rows(comparison: Comparison) -> list[_Row]:
    rows: list[_Row] = []
    for r in comparison.results:
        for name in TABLE_METRICS:
            rows.append(_Row("mean", r.label, "", name, mean_ci(getattr(r.metrics, name))))
        settled = proportion_ci(int(r.metrics.settled.sum()), r.metrics.runs)
        rows.append(_Row("proportion", r.label, "", "settled", settled))
    ref = comparison.reference
    for r in comparison.results[1:]:
        for name in TABLE_METRICS:
            ci = paired_difference_ci(getattr(r.metrics, name), getattr(ref.metrics, name))
            rows.append(_Row("difference", r.label, ref.label, name, ci))
    return rows


def summary_table(comparison: Comparison) -> dict[str, np.ndarray]:
    """The columns of ``summary.csv`` (:data:`SUMMARY_COLUMNS`), stored units."""
    rows = _rows(comparison)
    text = {
        "kind": [r.kind for r in rows],
        "controller": [r.controller for r in rows],
        "reference": [r.reference for r in rows],
        "metric": [r.metric for r in rows],
        "unit": [METRIC_UNITS[r.metric] for r in rows],
    }
    columns: dict[str, np.ndarray] = {k: np.asarray(v, dtype=str) for k, v in text.items()}
    columns["n"] = np.asarray([r.interval.n for r in rows], dtype=np.int64)
    for field in ("mean", "low", "high"):
        columns[field] = np.asarray([float(getattr(r.interval, field)) for r in rows])
    columns["method"] = np.asarray([r.interval.method for r in rows], dtype=str)
    columns["excludes_zero"] = np.asarray([r.excludes_zero for r in rows], dtype=str)
    assert tuple(columns) == SUMMARY_COLUMNS
    return columns


def _number(x: float, decimals: int, signed: bool) -> str:
    s = f"{x:+.{decimals}f}" if signed else f"{x:.{decimals}f}"
    if float(s) == 0.0:  # no "-0.000"
        s = f"{0.0:.{decimals}f}"
    return s


def _cell(ci: Interval, display: tuple[str, str, float, int], signed: bool = False) -> str:
    _, _, factor, p = display
    m, lo, hi = (_number(float(v) * factor, p, signed) for v in (ci.mean, ci.low, ci.high))
    return f"{m} [{lo}, {hi}]"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _table(head: list[str], body: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return lines


def summary_markdown(comparison: Comparison) -> str:
    """Two markdown tables: per-controller means and differences vs the first controller."""
    rows = _rows(comparison)
    labels = comparison.labels
    ref = labels[0]
    r0 = comparison.reference
    steps = comparison.steps or len(r0.time) - 1
    by_key = {(r.kind, r.controller, r.metric): r for r in rows}
    lines = [
        f"# Comparison: {_md(', '.join(labels))}",
        "",
        f"{comparison.runs} runs per controller, up to {steps} steps of "
        f"{float(r0.time[1] - r0.time[0]):g} s, seed {comparison.seed}. Common random "
        "numbers: run k of every controller draws the same standard normals (the noise is "
        "drawn independently of the controller; only the lateral clamp, which depends on the "
        "pose, can make the realized noise differ once paths diverge).",
        "",
        "Intervals are 95% Student-t intervals over the runs; the settled fraction has a 95% "
        "Wilson score interval. Differences are per-run paired differences (controller - "
        f"{_md(ref)}) with a 95% paired t-interval; 'excludes 0' = yes means the difference "
        "is significant at the 5% level.",
        "",
        "## Mean [95% CI] per controller",
        "",
    ]
    body = []
    for name in (*TABLE_METRICS, "settled"):
        display = METRIC_DISPLAY[name]
        kind = "proportion" if name == "settled" else "mean"
        cells = [_cell(by_key[(kind, label, name)].interval, display) for label in labels]
        body.append([f"{display[0]} [{display[1]}]", *cells])
    lines += _table(["metric", *(f"`{_md(label)}`" for label in labels)], body)
    if len(labels) > 1:
        lines += ["", f"## Difference vs `{_md(ref)}`: mean [95% paired CI]", ""]
        head = ["metric"]
        for label in labels[1:]:
            head += [f"`{_md(label)}` - `{_md(ref)}`", "excludes 0"]
        body = []
        for name in TABLE_METRICS:
            display = METRIC_DISPLAY[name]
            cells = [f"{display[0]} [{display[1]}]"]
            for label in labels[1:]:
                row = by_key[("difference", label, name)]
                cells += [_cell(row.interval, display, signed=True), row.excludes_zero]
            body.append(cells)
        lines += _table(head, body)
    lines += [
        "",
        "Settling time: first time after which |e| stays below 0.1 m; runs that never settle "
        "count with the full duration (a lower bound). Look-ahead fallback steps: steps where "
        "the look-ahead circle missed the road.",
    ]
    return "\n".join(lines)


# --- files ----------------------------------------------------------------------------------


def write_comparison(out_dir: str | Path, comparison: Comparison) -> tuple[str, list[Path]]:
    """Write every output file (see the module docstring) atomically into ``out_dir``.

    Returns
    -------
    (str, list of Path)
        The markdown summary and the files written.
    """

    out = Path(out_dir)
    markdown = summary_markdown(comparison)
    colors = {label: f"C{i % 10}" for i, label in enumerate(comparison.labels)}
    with atomic_output(out) as stage:
        labels, runs = [], []
        columns: dict[str, list[np.ndarray]] = {name: [] for name in METRIC_NAMES}
        for r in comparison.results:
            labels += [r.label] * r.metrics.runs
            runs.append(np.arange(r.metrics.runs))
            for name, values in r.metrics.as_columns().items():
                columns[name].append(values)
        write_table(
            stage / "metrics.csv",
            {
                "controller": np.asarray(labels, dtype=str),
                "run": np.concatenate(runs),
                **{name: np.concatenate(v) for name, v in columns.items()},
            },
        )
        write_table(stage / "summary.csv", summary_table(comparison))
        (stage / "summary.md").write_text(markdown + "\n", encoding="utf-8")
        inputs = FolderInputs()  # the road file copied to road/, named relative to the folder
        for r in comparison.results:
            (stage / f"config_{r.spec.file_stem}.toml").write_text(
                inputs.toml(r.spec.config), encoding="utf-8"
            )
        inputs.write(stage)
        r0 = comparison.reference
        write_json(
            stage / "comparison.json",
            {
                **provenance(),
                "labels": list(comparison.labels),
                "reference": r0.label,
                "runs": comparison.runs,
                "seed": comparison.seed,
                "steps": comparison.steps or len(r0.time) - 1,
                "dt": float(r0.time[1] - r0.time[0]),
                "numba": numba.__version__,
                "common_random_numbers": True,
                "controllers": [
                    {
                        "label": r.label,
                        "type": r.spec.kind,
                        "overrides": dict(r.spec.overrides),
                        "config_file": f"config_{r.spec.file_stem}.toml",
                        "fallback_steps": r.fallback_steps,
                    }
                    for r in comparison.results
                ],
            },
        )

        fig = lateral_bands_figure(
            {r.label: (r.time, r.abs_lateral) for r in comparison.results},
            differences={
                r.label: (r.time, r.abs_lateral_difference)
                for r in comparison.results
                if r.abs_lateral_difference is not None
            },
            reference=r0.label,
            colors=colors,
            title=f"Mean |lateral offset| over {comparison.runs} runs (95% t-band)",
        )
        save_figure(fig, str(stage / "lateral_over_time.png"))
        fig = metric_distribution_figure(
            {r.label: r.metrics.rms_lateral for r in comparison.results},
            colors=colors,
            xlabel="RMS lateral offset per run [m]",
            title=f"RMS lateral offset, {comparison.runs} runs per controller",
        )
        save_figure(fig, str(stage / "rms_lateral_distribution.png"))
        fig = comparison_paths_figure(
            {r.label: (r.road, r.paths) for r in comparison.results},
            colors=colors,
            runs=comparison.runs,
        )
        save_figure(fig, str(stage / "paths.png"))
        written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
    return markdown, [out / name for name in written]
