"""Pareto fronts of a sweep and the matched-gain check: ``utpp sweep ... --frontier X,Y``.

Is UTPP just a smoother PP? A longer look-ahead also lowers PP's steering rate, at the cost
of lateral error. With ``--frontier METRIC_X,METRIC_Y`` a sweep writes, besides its own
files:

``frontier.csv``
    One row per controller and cell: ``controller``, ``cell``, the swept keys' values, for
    both metrics the mean over the runs with its 95% Student-t interval (``<metric>_mean``,
    ``_low``, ``_high``, stored SI units), and ``dominated``: ``yes`` when another row (any
    controller, any cell) has both means lower or equal and at least one strictly lower;
    ``dominated_in_controller``: the same among that controller's rows only (its own front).
    Both metrics are "smaller is better".
``frontier.png``
    The points with their interval bars, the non-dominated front of each controller drawn
    as a line, dominated points hollow (:func:`utpp.viz.plotting.frontier_figure`).
``frontier_check.csv`` (when ``controller.lookahead_gain`` is swept and the controllers
    include ``pp`` and ``utpp``)
    The matched-gain check, per combination of the other swept keys: UTPP at the base
    file's gain ``K_u``; the PP gain ``K*`` whose RMS steering rate matches UTPP's
    (interpolated on PP's swept curve, then refined by up to three secant steps on paired
    runs until the paired steering-rate difference's 95% interval contains 0); there, on
    common random numbers, the paired differences UTPP - PP(``K*``) of the RMS steering
    rate and of the RMS lateral offset with their 95% intervals and the verdict.
    ``pp_rate_falls`` records the physics check: PP's mean steering rate falls strictly
    with its look-ahead gain over the swept gains.

Dominance is a pure function of the means (:func:`dominated`); the intervals are shown, and
the matched-gain check is the statistical answer.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.sim.config import ConfigError, ExperimentConfig, apply_overrides
from utpp.sim.output import atomic_file, write_table
from utpp.sim.progress import expect_runs
from utpp.study.compare import TABLE_METRICS, compare, parse_specs
from utpp.study.stats import Interval, paired_difference_ci
from utpp.study.sweep import TABLE, read_table
from utpp.viz.plotting import frontier_figure, save_figure

__all__ = [
    "CHECK_COLUMNS",
    "GAIN_KEY",
    "MatchedGain",
    "dominated",
    "frontier_table",
    "matched_gain_check",
    "parse_frontier",
    "write_frontier",
]

GAIN_KEY = "controller.lookahead_gain"
RATE, LATERAL = "rms_steer_rate", "rms_lateral"
CHECK_COLUMNS = (
    "slice",
    "utpp",
    "pp",
    "utpp_gain",
    "utpp_rate",
    "matched_pp_gain",
    "rate_difference",
    "rate_low",
    "rate_high",
    "lateral_difference",
    "lateral_low",
    "lateral_high",
    "verdict",
    "runs",
    "evaluations",
    "pp_rate_falls",
)
"""Columns of ``frontier_check.csv`` (differences UTPP - PP(K*), stored SI units)."""


def parse_frontier(text: str) -> tuple[str, str]:
    """``"METRIC_X,METRIC_Y"`` -> the two metric names, checked.

    Raises
    ------
    ConfigError
        Naming the value and the metrics accepted.
    """
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"--frontier {text!r}: expected METRIC_X,METRIC_Y")
    for p in parts:
        if p not in TABLE_METRICS:
            raise ConfigError(
                f"--frontier {text!r}: unknown metric {p!r}; expected one of "
                + ", ".join(TABLE_METRICS)
            )
    if parts[0] == parts[1]:
        raise ConfigError(f"--frontier {text!r}: the two metrics must differ")
    return parts[0], parts[1]


def dominated(x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point ``(x_i, y_i)`` is dominated: some ``j`` has ``x_j <= x_i`` and
    ``y_j <= y_i`` with at least one strict (both smaller-is-better). Equal points do not
    dominate each other."""
    xa = np.asarray(x, dtype=np.float64).reshape(-1)
    ya = np.asarray(y, dtype=np.float64).reshape(-1)
    if xa.shape != ya.shape:
        raise ParameterError(f"x has {xa.size} points but y has {ya.size}; expected equal")
    if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
        raise ParameterError("dominance needs finite means")
    le = (xa[None, :] <= xa[:, None]) & (ya[None, :] <= ya[:, None])
    lt = (xa[None, :] < xa[:, None]) | (ya[None, :] < ya[:, None])
    return np.any(le & lt, axis=1)


def _sweep_means(rows: Sequence[Mapping[str, str]], metric: str) -> dict[tuple[int, str], Interval]:
    out = {}
    for r in rows:
        if r["kind"] == "mean" and r["metric"] == metric:
            out[(int(r["cell"]), r["controller"])] = Interval(
                float(r["mean"]), float(r["low"]), float(r["high"]), int(r["n"]), 0.95, r["method"]
            )
    return out


def frontier_table(
    rows: Sequence[Mapping[str, str]],
    keys: Sequence[str],
    labels: Sequence[str],
    metric_x: str,
    metric_y: str,
) -> dict[str, np.ndarray]:
    """The columns of ``frontier.csv`` from the rows of a ``sweep.csv`` (module docstring)."""
    mx, my = _sweep_means(rows, metric_x), _sweep_means(rows, metric_y)
    params = {int(r["cell"]): [r[k] for k in keys] for r in rows}
    order = sorted(mx, key=lambda cl: (labels.index(cl[1]), cl[0]))
    cols: dict[str, list[Any]] = {"controller": [], "cell": []}
    for k in keys:
        cols[k] = []
    for m in (metric_x, metric_y):
        for f in ("mean", "low", "high"):
            cols[f"{m}_{f}"] = []
    for cell, label in order:
        cols["controller"].append(label)
        cols["cell"].append(cell)
        for k, v in zip(keys, params[cell], strict=True):
            cols[k].append(v)
        for m, table in ((metric_x, mx), (metric_y, my)):
            ci = table[(cell, label)]
            cols[f"{m}_mean"].append(ci.mean)
            cols[f"{m}_low"].append(ci.low)
            cols[f"{m}_high"].append(ci.high)
    x = np.asarray(cols[f"{metric_x}_mean"], dtype=np.float64)
    y = np.asarray(cols[f"{metric_y}_mean"], dtype=np.float64)
    flags = dominated(x, y)
    own = np.zeros(len(x), dtype=bool)
    ctrl = np.asarray(cols["controller"], dtype=str)
    for label in labels:
        sel = ctrl == label
        if np.any(sel):
            own[sel] = dominated(x[sel], y[sel])
    out: dict[str, np.ndarray] = {}
    for k, values in cols.items():
        if k == "cell":
            out[k] = np.asarray(values, dtype=np.int64)
        elif k.endswith(("_mean", "_low", "_high")):
            out[k] = np.asarray(values, dtype=np.float64)
        else:
            out[k] = np.asarray(values, dtype=str)
    out["dominated"] = np.where(flags, "yes", "no")
    out["dominated_in_controller"] = np.where(own, "yes", "no")
    return out


@dataclass(frozen=True)
class MatchedGain:
    """The matched-gain check of one slice (see the module docstring).

    ``rate`` and ``lateral`` are the paired intervals of UTPP - PP(``pp_gain``); ``None``
    when PP's swept rates do not reach UTPP's (no extrapolation).
    """

    slice: str
    utpp: str
    pp: str
    utpp_gain: float
    utpp_rate: float
    pp_gain: float | None
    rate: Interval | None
    lateral: Interval | None
    runs: int
    evaluations: int
    pp_rate_falls: bool

    @property
    def verdict(self) -> str:
        if self.lateral is None:
            return "PP's swept steering rates do not reach UTPP's"
        if self.lateral.low > 0:
            return "UTPP larger"
        if self.lateral.high < 0:
            return "UTPP smaller"
        return "not distinguishable"


def _kind(config: ExperimentConfig, label: str, runs: int) -> str:
    return parse_specs(config, [label], runs=runs)[0].kind


def _spec_labels(config: ExperimentConfig, labels: Sequence[str], runs: int) -> tuple[str, str]:
    """The first plain ``utpp`` spec and the first ``pp`` spec (ConfigError if missing)."""
    kinds = {label: _kind(config, label, runs) for label in labels}
    utpp = [lb for lb in labels if kinds[lb] == "utpp"]
    pp = [lb for lb in labels if kinds[lb] == "pp"]
    if not utpp or not pp:
        raise ConfigError("--frontier: the matched-gain check needs a pp and a utpp controller")
    return utpp[0], pp[0]


def _with_gain(label: str, gain: float) -> str:
    sep = ";" if ":" in label else ":"
    return f"{label}{sep}{GAIN_KEY}={float(gain)!r}"


def matched_gain_check(
    config: ExperimentConfig,
    labels: Sequence[str],
    gains: ArrayLike,
    pp_rates: ArrayLike,
    *,
    runs: int,
    slice_name: str = "",
    max_steps: int = 3,
) -> MatchedGain:
    """UTPP at the base gain against PP at the gain whose steering rate matches it.

    Parameters
    ----------
    config : ExperimentConfig
        The slice's config (its ``controller.lookahead_gain`` is UTPP's gain ``K_u``).
    labels : sequence of str
        Controller specs; the first ``utpp`` and ``pp`` ones are used.
    gains, pp_rates : array_like
        PP's swept gains [s] and mean RMS steering rates [rad/s] in this slice.
    runs : int
        Runs of the paired comparisons (common random numbers, the sweep's seed).
    max_steps : int
        Secant refinements after the interpolated first guess.
    """
    u_label, p_label = _spec_labels(config, labels, runs)
    g = np.asarray(gains, dtype=np.float64)
    r = np.asarray(pp_rates, dtype=np.float64)
    order = np.argsort(g)
    g, r = g[order], r[order]
    falls = bool(g.size >= 2 and np.all(np.diff(r) < 0.0))
    k_u = float(config.controller["lookahead_gain"])
    expect_runs(runs)
    base = compare(config, [u_label], runs=runs)
    rate_u = float(np.mean(base[u_label].metrics.rms_steer_rate))
    # the first segment of PP's swept curve that brackets UTPP's rate
    guess = None
    for i in range(g.size - 1):
        lo, hi = sorted((r[i], r[i + 1]))
        if lo <= rate_u <= hi and r[i] != r[i + 1]:
            guess = float(g[i] + (rate_u - r[i]) * (g[i + 1] - g[i]) / (r[i + 1] - r[i]))
            slope = (r[i + 1] - r[i]) / (g[i + 1] - g[i])
            break
    if guess is None:
        return MatchedGain(slice_name, u_label, p_label, k_u, rate_u, None, None, None, runs,
                           0, falls)  # fmt: skip
    gain = guess
    rate = lateral = None
    evaluations = 0
    for _ in range(1 + max_steps):
        evaluations += 1
        spec = _with_gain(p_label, gain)
        expect_runs(2 * runs)
        pair = compare(config, [u_label, spec], runs=runs)
        mu, mp_ = pair[u_label].metrics, pair[spec].metrics
        rate = paired_difference_ci(mu.rms_steer_rate, mp_.rms_steer_rate)
        lateral = paired_difference_ci(mu.rms_lateral, mp_.rms_lateral)
        if rate.contains(0.0) or slope == 0.0:
            break
        # UTPP - PP(K) = rate.mean falls by slope per unit of K (PP's rate moves by slope):
        # the K that brings it to 0
        new = float(gain + float(rate.mean) / slope)
        if not (math.isfinite(new) and new > 0.0):
            break
        gain = new
    return MatchedGain(slice_name, u_label, p_label, k_u, rate_u, gain, rate, lateral, runs,
                       evaluations, falls)  # fmt: skip


def _check_columns(checks: Sequence[MatchedGain]) -> dict[str, np.ndarray]:
    def num(ci: Interval | None, field: str) -> float:
        return float("nan") if ci is None else float(getattr(ci, field))

    cols: dict[str, list[Any]] = {c: [] for c in CHECK_COLUMNS}
    for c in checks:
        cols["slice"].append(c.slice)
        cols["utpp"].append(c.utpp)
        cols["pp"].append(c.pp)
        cols["utpp_gain"].append(c.utpp_gain)
        cols["utpp_rate"].append(c.utpp_rate)
        cols["matched_pp_gain"].append(float("nan") if c.pp_gain is None else c.pp_gain)
        cols["rate_difference"].append(num(c.rate, "mean"))
        cols["rate_low"].append(num(c.rate, "low"))
        cols["rate_high"].append(num(c.rate, "high"))
        cols["lateral_difference"].append(num(c.lateral, "mean"))
        cols["lateral_low"].append(num(c.lateral, "low"))
        cols["lateral_high"].append(num(c.lateral, "high"))
        cols["verdict"].append(c.verdict)
        cols["runs"].append(c.runs)
        cols["evaluations"].append(c.evaluations)
        cols["pp_rate_falls"].append("yes" if c.pp_rate_falls else "no")
    out: dict[str, np.ndarray] = {}
    for k, v in cols.items():
        if k in ("slice", "utpp", "pp", "verdict", "pp_rate_falls"):
            out[k] = np.asarray(v, dtype=str)
        elif k in ("runs", "evaluations"):
            out[k] = np.asarray(v, dtype=np.int64)
        else:
            out[k] = np.asarray(v, dtype=np.float64)
    return out


def write_frontier(
    out: str | Path,
    plan: Any,
    metric_x: str,
    metric_y: str,
    *,
    check: bool = True,
) -> tuple[list[Path], list[MatchedGain]]:
    """Write ``frontier.csv``, ``frontier.png`` and (when possible) ``frontier_check.csv``
    for a finished sweep in ``out`` (:class:`utpp.study.sweep.SweepPlan` ``plan``).

    Returns the files written and the matched-gain checks.
    """

    out = Path(out)
    rows = read_table(out / TABLE)
    keys, labels = list(plan.keys), list(plan.labels)
    table = frontier_table(rows, keys, labels, metric_x, metric_y)
    files = []
    path = out / "frontier.csv"
    with atomic_file(path, out=out) as tmp:
        write_table(tmp, table)
    files.append(path)
    checks: list[MatchedGain] = []
    if check and GAIN_KEY in keys:
        try:
            _spec_labels(plan.base, labels, plan.runs)
        except ConfigError:
            check = False
    else:
        check = False
    if check:
        k = keys.index(GAIN_KEY)
        others = [j for j in range(len(keys)) if j != k]
        rate = _sweep_means(rows, RATE)
        _, p_label = _spec_labels(plan.base, labels, plan.runs)
        for combo in itertools.product(*(range(len(plan.values[j])) for j in others)):
            assignment = {keys[j]: plan.values[j][c] for j, c in zip(others, combo, strict=True)}
            cells = []
            for i in range(len(plan.values[k])):
                idx = list(combo)
                idx.insert(k, i)
                cells.append(int(np.ravel_multi_index(idx, plan.shape)))
            gains = [float(plan.values[k][i]) for i in range(len(cells))]
            rates = [float(rate[(c, p_label)].mean) for c in cells]
            name = ", ".join(f"{key}={v!r}" for key, v in assignment.items())
            cfg = apply_overrides(plan.base, assignment) if assignment else plan.base
            checks.append(
                matched_gain_check(cfg, labels, gains, rates, runs=plan.runs, slice_name=name)
            )
        path = out / "frontier_check.csv"
        with atomic_file(path, out=out) as tmp:
            write_table(tmp, _check_columns(checks))
        files.append(path)
    fig = frontier_figure(
        table,
        metric_x,
        metric_y,
        labels,
        matched=[c.pp_gain for c in checks if c.pp_gain is not None],
        title=f"{', '.join(labels)}: mean over {plan.runs} runs per cell (95% t-intervals)",
    )
    path = out / "frontier.png"
    with atomic_file(path, out=out) as tmp:
        save_figure(fig, str(tmp))
    files.append(path)
    return files, checks
