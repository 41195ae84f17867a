"""The quantitative study of the paper's question: ``utpp study --out DIR``.

Does UTPP track better than PP under uncertainty, where, and by how much? On the paper's two
roads (section 3.1) it compares PP, UTPP with the paper's ``alpha = 0.001`` and UTPP with
``alpha = 1`` on common random numbers, then sweeps the yaw and lateral uncertainty from a
tenth of the paper's values to twice them. It writes ``DIR/results.md`` (the tables and a
plain answer whose wording follows the signs of the intervals) and, under ``DIR/study/``,
every comparison and sweep with its figures.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from utpp import __version__
from utpp.sim.config import ExperimentConfig
from utpp.sim.output import check_result_folder
from utpp.sim.progress import expect_runs, runs_done
from utpp.sim.scenarios import paper_config
from utpp.study.compare import (
    Comparison,
    compare,
    summary_markdown,
    summary_table,
    write_comparison,
)
from utpp.study.stats import paired_difference_ci
from utpp.study.sweep import SweepPlan, parse_params, plan_sweep, read_table, run_sweep

__all__ = ["SPECS", "SWEEP", "run_study"]

SPECS = ("pp", "utpp", "utpp:ut.alpha=1")
"""PP, UTPP with the paper's alpha, UTPP with alpha = 1 (sigma points at sqrt(3) sigma)."""

SWEEP = (
    "uncertainty.vehicle.sigma_yaw_deg=1,2.5,5,10,20",
    "uncertainty.vehicle.sigma_y=0.01,0.025,0.05,0.1,0.2",
)
"""From a tenth of the paper's sigma (10 deg, 0.1 m) to twice it."""

ROADS = ("straight", "circle")
_ROAD_NAMES = {"straight": "straight road", "circle": "circular road"}


def planned_runs(plan: SweepPlan) -> int:
    """The runs a sweep simulates: every controller of every cell."""
    return sum(len(task.controllers) * task.runs for task in plan.tasks)


def _verdict(low: float, high: float, better_when_negative: bool = True) -> str:
    if low > 0:
        return "larger than" if better_when_negative else "smaller than"
    if high < 0:
        return "smaller than" if better_when_negative else "larger than"
    return "not distinguishable from"


def _diff(comparison: Comparison, label: str, metric: str) -> dict[str, float]:
    table = summary_table(comparison)
    for i in range(len(table["kind"])):
        if (table["kind"][i], table["controller"][i], table["metric"][i]) == (
            "difference",
            label,
            metric,
        ):
            return {k: float(table[k][i]) for k in ("mean", "low", "high")}
    raise KeyError((label, metric))


def _mean(comparison: Comparison, label: str, metric: str) -> float:
    return float(np.mean(getattr(comparison.metrics[label], metric)))


def _fmt(d: dict[str, float], scale: float = 1.0, unit: str = "") -> str:
    return f"{d['mean'] * scale:+.4g}{unit} [{d['low'] * scale:+.4g}, {d['high'] * scale:+.4g}]"


def _sweep_counts(rows: list[dict[str, str]], label: str) -> dict[str, int]:
    counts = {"worse": 0, "better": 0, "same": 0}
    for row in rows:
        if (row["kind"], row["controller"], row["metric"]) != ("difference", label, "rms_lateral"):
            continue
        low, high = float(row["low"]), float(row["high"])
        counts["worse" if low > 0 else "better" if high < 0 else "same"] += 1
    return counts


def _heat_table(rows: list[dict[str, str]], label: str, keys: list[str]) -> list[str]:
    cells = [
        r
        for r in rows
        if (r["kind"], r["controller"], r["metric"]) == ("difference", label, "rms_lateral")
    ]
    ys = sorted({float(r[keys[0]]) for r in cells})
    xs = sorted({float(r[keys[1]]) for r in cells})
    head = "| sigma_yaw [deg] \\ sigma_y [m] | " + " | ".join(f"{x:g}" for x in xs) + " |"
    lines = [head, "|" + "---|" * (len(xs) + 1)]
    for y in ys:
        out = []
        for x in xs:
            (r,) = [c for c in cells if float(c[keys[0]]) == y and float(c[keys[1]]) == x]
            mm = [1000 * float(r[k]) for k in ("mean", "low", "high")]
            star = "*" if r["excludes_zero"] == "yes" else ""
            out.append(f"{mm[0]:+.2f}{star} [{mm[1]:+.2f}, {mm[2]:+.2f}]")
        lines.append(f"| {y:g} | " + " | ".join(out) + " |")
    return lines


def _roads_text(roads: list[str]) -> str:
    return " and the ".join(_ROAD_NAMES[r] for r in roads)


def _sign_word(d: dict[str, float], smaller: str, larger: str, same: str) -> str:
    return larger if d["low"] > 0 else smaller if d["high"] < 0 else same


def _in_words(comparisons: dict[str, Comparison]) -> str:
    """A plain answer whose every claim follows from the signs of the intervals."""
    facts = {}
    for r in ROADS:
        c = comparisons[r]
        a1 = paired_difference_ci(
            c.metrics["utpp:ut.alpha=1"].rms_lateral, c.metrics["utpp"].rms_lateral
        )
        facts[r] = {
            "lateral": _diff(c, "utpp", "rms_lateral"),
            "rate": _diff(c, "utpp", "rms_steer_rate"),
            "pp": _mean(c, "pp", "rms_lateral"),
            "alpha": {"mean": float(a1.mean), "low": float(a1.low), "high": float(a1.high)},
        }
    return answer_words(facts)


def answer_words(facts: dict[str, dict[str, Any]]) -> str:
    """The plain answer from its numbers, per road (a key of ``ROADS``): ``lateral`` and
    ``rate``, UTPP minus PP's RMS lateral offset [m] and RMS steering rate [rad/s];
    ``alpha``, UTPP at alpha = 1 minus at alpha = 0.001, RMS lateral offset [m] (each a
    ``{"mean", "low", "high"}`` paired interval); ``pp``, PP's mean RMS lateral offset [m]."""
    lateral = {r: facts[r]["lateral"] for r in ROADS}
    rate = {r: facts[r]["rate"] for r in ROADS}
    pp = {r: facts[r]["pp"] for r in ROADS}
    worse = [r for r in ROADS if lateral[r]["low"] > 0]
    better = [r for r in ROADS if lateral[r]["high"] < 0]
    same = [r for r in ROADS if r not in worse and r not in better]
    every = "both roads" if len(ROADS) == 2 else f"all {len(ROADS)} roads"
    sizes = ", ".join(
        f"{100 * lateral[r]['mean'] / pp[r]:+.1f}% of PP's on the {_ROAD_NAMES[r]}" for r in ROADS
    )
    if len(worse) == len(ROADS):
        head = (
            "In words: with the paper's parameters UTPP does not track better than PP: its "
            f"lateral error is significantly larger on {every} ({sizes})."
        )
    elif len(better) == len(ROADS):
        head = f"In words: UTPP tracks better than PP on {every}, significantly ({sizes})."
    else:
        groups = [
            f"{word} on the {_roads_text(roads)}"
            for word, roads in (
                ("significantly larger", worse),
                ("significantly smaller", better),
                ("not distinguishable from PP's", same),
            )
            if roads
        ]
        head = (
            "In words: the answer depends on the road: UTPP's lateral error is "
            + ", ".join(groups)
            + f" ({sizes})."
        )
    smoother = [r for r in ROADS if rate[r]["high"] < 0]
    rougher = [r for r in ROADS if rate[r]["low"] > 0]
    if smoother:
        head += (
            " What UTPP does buy is a smoother command: a significantly lower RMS steering "
            f"rate on the {_roads_text(smoother)}."
        )
    if rougher:
        head += f" Its RMS steering rate is significantly higher on the {_roads_text(rougher)}."
    effects = {
        _sign_word(lateral[r], "lowers", "raises", "does not distinguishably change")
        + " the lateral error and "
        + _sign_word(rate[r], "lowers", "raises", "does not distinguishably change")
        + " the steering rate"
        for r in ROADS
    }
    effect = (
        f", a term that here {effects.pop()} on {every}"
        if len(effects) == 1
        else ", a term whose effect differs between the roads (above)"
    )
    alpha = []
    for r in ROADS:
        d = facts[r]["alpha"]
        share = abs(d["mean"]) / abs(lateral[r]["mean"]) if lateral[r]["mean"] else math.inf
        alpha.append(
            f"on the {_ROAD_NAMES[r]} its RMS lateral offset minus alpha = 0.001's is "
            f"{_fmt(d, 1000, ' mm')}, "
            + _sign_word(d, "smaller", "larger", "not distinguishable")
            + f", {100 * share:.0f}% of the size of UTPP's difference from PP"
        )
    return (
        head + " Why: with alpha = 0.001 the UT is a finite-difference second derivative, so UTPP"
        " is PP plus 1/2 sum sigma_j^2 d2(delta)/dx_j^2"
        + effect
        + ". With alpha = 1 the seven points are a proper quadrature: "
        + "; ".join(alpha)
        + "."
    )


def _setting(config: ExperimentConfig) -> str:
    """The set-up of the comparisons, read from their base config."""
    v, c, u, sim = config.vehicle, config.controller, config.uncertainty_vehicle, config.simulation
    return (
        f"Setting: the paper's section 3.1 (start ({sim['start_x']:g}, {sim['start_y']:g}) m, "
        f"yaw {sim['start_yaw_deg']:g} deg; K_d = {c['lookahead_gain']:g} s, "
        f"v = {v['speed']:g} m/s, L_V = {v['wheelbase']:g} m, T = {sim['dt']:g} s, "
        f"{sim['steps']} steps; sigma = ({u['sigma_x']:g} m, {u['sigma_y']:g} m, "
        f"{u['sigma_yaw_deg']:g} deg); the paper's pose update and noise model eq. 46 with "
        f"our lateral bound of {config.noise['lateral_limit']:g} m)."
    )


def run_study(
    out_dir: str | Path,
    *,
    runs: int = 1000,
    sweep_runs: int = 300,
    seed: int = 0,
    workers: int = 1,
    force: bool = False,
) -> Path:
    """Run the study and write ``out_dir/results.md``; returns its path.

    ``out_dir/study`` is replaced: it must be missing, empty or an earlier study, unless
    ``force`` (:func:`utpp.sim.output.check_result_folder`)."""
    out = Path(out_dir)
    study = out / "study"
    check_result_folder(study, "study", force=force, out=out)  # before removing it
    if study.exists():
        shutil.rmtree(study)
    comparisons: dict[str, Comparison] = {}
    sweeps: dict[str, list[dict[str, str]]] = {}
    keys = [p.key for p in parse_params(list(SWEEP))]
    bases = {road: paper_config(road, "utpp_with_noise", runs=runs, seed=seed) for road in ROADS}
    plans = {
        road: plan_sweep(base, parse_params(list(SWEEP)), "pp,utpp", runs=sweep_runs)
        for road, base in bases.items()
    }
    expect_runs(sum(len(SPECS) * runs + planned_runs(plan) for plan in plans.values()))
    for road in ROADS:
        comparisons[road] = compare(bases[road], list(SPECS))
        write_comparison(study / road / "compare", comparisons[road])
        run_sweep(plans[road], study / road / "sweep", workers=workers, progress=False)
        if workers > 1:  # simulated in worker processes, which report nothing
            runs_done(planned_runs(plans[road]), planned_runs(plans[road]))
        sweeps[road] = read_table(study / road / "sweep" / "sweep.csv")
    text = _document(comparisons, sweeps, keys, runs=runs, sweep_runs=sweep_runs, seed=seed)
    target = out / "results.md"
    target.write_text(text, encoding="utf-8")
    return target


def _document(
    comparisons: dict[str, Comparison],
    sweeps: dict[str, list[dict[str, str]]],
    keys: list[str],
    *,
    runs: int,
    sweep_runs: int,
    seed: int,
) -> str:
    lines: list[Any] = [
        "# Does UTPP track better than PP under uncertainty?",
        "",
        f"Generated by `utpp study --out docs` (utpp {__version__}, seed {seed}). The paper "
        "compares pure pursuit (PP) and UTPP only by looking at single noisy runs; here every "
        "number is a mean over Monte Carlo runs with a 95% interval, and every difference is "
        "a per-run paired difference on common random numbers (run k of every controller "
        "draws the same noise) with a 95% paired t-interval.",
        "",
        _setting(comparisons[ROADS[0]].reference.spec.config),
        "",
        "## Answer",
        "",
    ]
    for road in ROADS:
        c = comparisons[road]
        pp = _mean(c, "pp", "rms_lateral")
        parts = []
        for label, name in (
            ("utpp", "UTPP (alpha = 0.001)"),
            ("utpp:ut.alpha=1", "UTPP (alpha = 1)"),
        ):
            d = _diff(c, label, "rms_lateral")
            s = _diff(c, label, "rms_steer_rate")
            parts.append(
                f"{name} has an RMS lateral offset {_verdict(d['low'], d['high'])} PP's "
                f"({_fmt(d, 1000, ' mm')}, i.e. {100 * d['mean'] / pp:+.1f}% of PP's "
                f"{pp:.4f} m) and an RMS steering rate "
                f"{_verdict(s['low'], s['high'])} PP's ({_fmt(s, 180 / np.pi, ' deg/s')})"
            )
        road_name = _ROAD_NAMES[road]
        lines.append(f"- **{road_name}, {runs} runs:** " + "; ".join(parts) + ".")
    for road in ROADS:
        n = _sweep_counts(sweeps[road], "utpp")
        total = sum(n.values())
        lines.append(
            f"- **Uncertainty sweep, {_ROAD_NAMES[road]} "
            f"({total} cells, {sweep_runs} runs each):** "
            f"UTPP's RMS lateral offset is larger than PP's in {n['worse']} cells, smaller in "
            f"{n['better']}, and not distinguishable in {n['same']}."
        )
    lines += ["", _in_words(comparisons), ""]
    for road in ROADS:
        lines += [
            f"## The {road} road: PP, UTPP (alpha = 0.001), UTPP (alpha = 1)",
            "",
            f"Figures: [mean |e| over time](study/{road}/compare/lateral_over_time.png), "
            f"[per-run RMS |e|](study/{road}/compare/rms_lateral_distribution.png), "
            f"[50 paths](study/{road}/compare/paths.png).",
            "",
            f"![mean |e| over time, {road}](study/{road}/compare/lateral_over_time.png)",
            "",
        ]
        md = summary_markdown(comparisons[road]).splitlines()
        lines += [line.replace("## ", "### ") for line in md if not line.startswith("# ")]
        lines.append("")
    for road in ROADS:
        lines += [
            f"## Uncertainty sweep, {road} road: RMS lateral offset of UTPP minus PP [mm]",
            "",
            "Mean [95% paired t-interval]; * marks cells whose interval excludes 0. Every cell "
            "uses the same seed, so the noise is the same standard normals rescaled by the "
            "cell's sigma. Figures: "
            f"[heat map](study/{road}/sweep/heatmap_{keys[0]}_{keys[1]}.png), "
            f"[RMS |e| against sigma_yaw](study/{road}/sweep/metric_vs_{keys[0]}.png), "
            f"[against sigma_y](study/{road}/sweep/metric_vs_{keys[1]}.png).",
            "",
            *_heat_table(sweeps[road], "utpp", keys),
            "",
        ]
    return "\n".join(lines)
