"""UTPP against the uncertainty-aware baselines: ``utpp baselines --out DIR``.

Compares PP, UTPP (alpha = 0.001 and alpha = 1), Monte Carlo PP, confidence-band PP and
Stanley with :func:`utpp.study.compare.compare` (common random numbers) on the paper's two roads and
on esmini's ``curves.xodr`` (lane -1), under both noise models: the paper's pose redraw
(eq. 46) and the measurement model with a pose UKF in the loop. It then measures whether the
adaptive look-ahead (``lateral_gain`` or ``sigma_gain`` > 0) reduces UTPP's lateral error once
the vehicle is on the track. It writes ``DIR/baselines.md`` (tables and a paragraph whose
every claim follows from the intervals) and every comparison with its figures under
``DIR/baselines/``.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from utpp import __version__
from utpp.sim.config import ExperimentConfig, apply_overrides, parse_config
from utpp.sim.examples import MAPS
from utpp.sim.experiment import build_experiment
from utpp.sim.output import check_result_folder
from utpp.sim.progress import expect_runs
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate
from utpp.study.compare import Comparison, compare, write_comparison
from utpp.study.stats import Interval, mean_ci, paired_difference_ci

__all__ = ["ADAPTIVE", "CURVES_FILE", "SPECS", "run_baselines"]

SPECS = ("pp", "utpp", "utpp:ut.alpha=1", "mc-pp", "ci-pp", "stanley")
"""The controllers; PP first (the reference of the paired differences)."""

ADAPTIVE = {
    "lateral_gain = 1": {"controller.lateral_gain": 1.0},
    "sigma_gain = 3": {"controller.sigma_gain": 3.0},
}
"""Adaptive look-ahead variants of UTPP, against UTPP with the paper's law."""

CURVES_FILE = MAPS / "opendrive" / "esmini" / "curves.xodr"
NOISE_MODELS = {
    "paper": {},
    "measurement": {"noise.model": "measurement", "estimator.type": "ukf"},
}
ON_TRACK = 10.0
"""[s]: the adaptive look-ahead is judged on the RMS lateral offset after this time."""


@dataclass(frozen=True)
class _Scenario:
    key: str
    title: str
    config: ExperimentConfig
    mc_samples: int


def _curves(runs: int, steps: int, seed: int) -> ExperimentConfig:
    """``examples/curves_utpp.toml``'s settings, shorter: from s = 0 for ``steps`` periods."""
    return parse_config(
        {
            "road": {
                "type": "opendrive",
                "file": str(CURVES_FILE),
                "road_id": "1",
                "lane_id": -1,
                "s_start": 0.0,
            },
            "vehicle": {"wheelbase": 2.7, "speed": 5.0, "model": "exact"},
            "controller": {"type": "utpp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "ut": {"alpha": 1e-3, "kappa": 0.0, "beta": 2.0},
            "uncertainty": {"vehicle": {"sigma_x": 0.0, "sigma_y": 0.1, "sigma_yaw_deg": 10.0}},
            "noise": {"enabled": True, "lateral_limit": 0.5},
            "simulation": {
                "dt": 0.1,
                "steps": steps,
                "runs": runs,
                "seed": seed,
                "start_lateral": 0.5,
                "start_heading_deg": 0.0,
            },
        }
    )


def _scenarios(runs: int, curve_runs: int, curve_steps: int, seed: int) -> list[_Scenario]:
    bases = [
        ("straight", "straight road", paper_config("straight", "utpp_with_noise", runs=runs), 1000),
        ("circle", "circular road", paper_config("circle", "utpp_with_noise", runs=runs), 1000),
        ("curves", "curves.xodr lane -1", _curves(curve_runs, curve_steps, seed), 200),
    ]
    out = []
    for key, title, base, samples in bases:
        base = apply_overrides(base, {"simulation.seed": seed})
        for model, overrides in NOISE_MODELS.items():
            name = "paper noise (eq. 46)" if model == "paper" else "measurement model + UKF"
            out.append(
                _Scenario(f"{key}-{model}", f"{title}, {name}", apply_overrides(base, overrides),
                          samples)
            )  # fmt: skip
    return out


def _specs(samples: int) -> list[str]:
    return [f"mc-pp:controller.samples={samples}" if s == "mc-pp" else s for s in SPECS]


def _label(spec: str) -> str:
    return "mc-pp" if spec.startswith("mc-pp") else spec


def _on_track_rms(config: ExperimentConfig) -> np.ndarray:
    result = simulate(**build_experiment(config).simulate_kwargs())
    late = result.time >= ON_TRACK
    return np.sqrt(np.mean(result.lateral[:, late] ** 2, axis=1))


def _verdict(ci: Interval) -> str:
    if ci.low > 0:
        return "larger"
    if ci.high < 0:
        return "smaller"
    return "not distinguishable"


def _than(ci: Interval) -> str:
    v = _verdict(ci)
    return v + (" from" if v == "not distinguishable" else " than")


def _mm(ci: Interval, signed: bool = True) -> str:
    f = "{:+.1f}" if signed else "{:.1f}"
    return (
        f"{f.format(1000 * float(ci.mean))} [{f.format(1000 * float(ci.low))}, "
        f"{f.format(1000 * float(ci.high))}]"
    )


def run_baselines(
    out_dir: str | Path,
    *,
    runs: int = 100,
    curve_runs: int = 20,
    curve_steps: int = 600,
    seed: int = 0,
    force: bool = False,
) -> Path:
    """Run every comparison and write ``out_dir/baselines.md``; returns its path.

    ``out_dir/baselines`` is replaced: it must be missing, empty or an earlier result of this
    function, unless ``force`` (:func:`utpp.sim.output.check_result_folder`)."""
    out = Path(out_dir)
    folder = out / "baselines"
    check_result_folder(folder, "baselines", force=force, out=out)  # before removing it
    if folder.exists():
        shutil.rmtree(folder)
    comparisons: dict[str, Comparison] = {}
    adaptive: dict[str, dict[str, Interval]] = {}
    base_rms: dict[str, Interval] = {}
    scenarios = _scenarios(runs, curve_runs, curve_steps, seed)
    # per scenario: the comparison, then UTPP and its adaptive variants once more
    expect_runs(
        sum((len(SPECS) + 1 + len(ADAPTIVE)) * sc.config.simulation["runs"] for sc in scenarios)
    )
    for sc in scenarios:
        comparisons[sc.key] = compare(sc.config, _specs(sc.mc_samples))
        write_comparison(folder / sc.key, comparisons[sc.key])
        utpp = apply_overrides(sc.config, {"controller.type": "utpp"})
        ref = _on_track_rms(utpp)
        base_rms[sc.key] = mean_ci(ref)
        adaptive[sc.key] = {
            name: paired_difference_ci(_on_track_rms(apply_overrides(utpp, ov)), ref)
            for name, ov in ADAPTIVE.items()
        }
    text = _document(scenarios, comparisons, adaptive, base_rms, runs, curve_runs, seed)
    target = out / "baselines.md"
    target.write_text(text, encoding="utf-8")
    return target


def _pair(c: Comparison, label: str, reference: str, metric: str = "rms_lateral") -> Interval:
    a = getattr(c.metrics[_find(c, label)], metric)
    b = getattr(c.metrics[_find(c, reference)], metric)
    return paired_difference_ci(a, b)


def _find(c: Comparison, label: str) -> str:
    (hit,) = [x for x in c.labels if _label(x) == label]
    return hit


def _words(scenarios: list[_Scenario], comparisons: dict[str, Comparison]) -> list[str]:
    """Claims computed from the intervals, one bullet per scenario."""
    lines = []
    for sc in scenarios:
        c = comparisons[sc.key]
        means = {_label(x): float(np.mean(c.metrics[x].rms_lateral)) for x in c.labels}
        best = min(means, key=means.__getitem__)
        tied = [
            x for x in means if x != best and _verdict(_pair(c, x, best)) == "not distinguishable"
        ]
        u_pp = _pair(c, "utpp", "pp")
        mc_u = _pair(c, "mc-pp", "utpp")
        ci_u = _pair(c, "ci-pp", "utpp")
        st_u = _pair(c, "stanley", "utpp")
        tie = f" (not distinguishable from {', '.join(f'`{t}`' for t in tied)})" if tied else ""
        lines.append(
            f"- **{sc.title}:** the smallest mean RMS lateral offset is `{best}`'s "
            f"({1000 * means[best]:.1f} mm){tie}. UTPP's is {_than(u_pp)} PP's "
            f"({_mm(u_pp)} mm); against UTPP's, MC-PP's is {_verdict(mc_u)} ({_mm(mc_u)} mm), "
            f"CI-PP's {_verdict(ci_u)} ({_mm(ci_u)} mm), Stanley's {_verdict(st_u)} "
            f"({_mm(st_u)} mm)."
        )
    return lines


def _table(c: Comparison) -> list[str]:
    head = (
        "| controller | RMS lateral [mm] | minus PP [mm] | RMS steering rate [deg/s] "
        "| max abs lateral [mm] |"
    )
    lines = [head, "|---|---|---|---|---|"]
    deg = 180.0 / np.pi
    for label in c.labels:
        m = c.metrics[label]
        rms = mean_ci(m.rms_lateral)
        diff = "(reference)" if label == c.labels[0] else _mm(_pair(c, _label(label), "pp"))
        rate = mean_ci(m.rms_steer_rate)
        mx = mean_ci(m.max_lateral)
        lines.append(
            f"| `{label}` | {_mm(rms, signed=False)} | {diff} | {deg * float(rate.mean):.1f} "
            f"[{deg * float(rate.low):.1f}, {deg * float(rate.high):.1f}] | "
            f"{_mm(mx, signed=False)} |"
        )
    return lines


def _document(
    scenarios: list[_Scenario],
    comparisons: dict[str, Comparison],
    adaptive: dict[str, dict[str, Interval]],
    base_rms: dict[str, Interval],
    runs: int,
    curve_runs: int,
    seed: int,
) -> str:
    curve_steps = comparisons[scenarios[-1].key].reference.time.size - 1
    first, curves = scenarios[0].config, scenarios[-1].config
    ctrl, sim, cv, cc = first.controller, first.simulation, curves.vehicle, curves.controller
    noise = next(sc.config.noise for sc in scenarios if sc.config.noise["model"] != "paper")
    samples = "; ".join(
        f"{k} on the "
        + " and the ".join(dict.fromkeys(sc.title.split(", ")[0] for sc in scenarios
                                         if sc.mc_samples == k))
        for k in sorted({sc.mc_samples for sc in scenarios}, reverse=True)
    )  # fmt: skip
    sigmas = {
        tuple(sc.config.uncertainty_vehicle[k] for k in ("sigma_x", "sigma_y", "sigma_yaw_deg"))
        for sc in scenarios
    }
    sigma = ", ".join(f"({x:g} m, {y:g} m, {yaw:g} deg)" for x, y, yaw in sorted(sigmas))
    lines: list[Any] = [
        "# UTPP against uncertainty-aware baselines",
        "",
        f"Generated by `utpp baselines --out docs` (utpp {__version__}, seed {seed}). Every "
        "number is a mean over Monte Carlo runs with a 95% Student-t interval; every "
        "difference is a per-run paired difference on common random numbers "
        "(run k of every controller draws the same noise) with a 95% paired t-interval. "
        "Differences are 'larger'/'smaller' only when their interval excludes 0.",
        "",
        "Controllers: `pp` pure pursuit; `utpp` UTPP with the paper's alpha = "
        f"{first.ut['alpha']:g}; "
        "`utpp:ut.alpha=1`; `mc-pp` Monte Carlo PP (the mean PP steering over K sampled "
        f"poses: K = {samples}; its samples "
        "come from the run's own Philox stream 1, independent of the noise); `ci-pp` "
        f"confidence-band PP ({100 * ctrl['confidence']:g}% band); `stanley` Stanley "
        f"(k = {ctrl['gain']:g}, softening {ctrl['softening']:g} m/s).",
        "",
        f"Roads: the paper's straight and circular roads (section 3.1 settings, {runs} runs of "
        f"{sim['steps']} steps of {sim['dt']:g} s); esmini's `curves.xodr` lane -1 with "
        f"`examples/curves_utpp.toml`'s settings ({cv['speed']:g} m/s, L = {cv['wheelbase']:g} m, "
        f"K_d = {cc['lookahead_gain']:g} s, d_min = {cc['min_lookahead']:g} m, "
        f"{cv['model']} bicycle) from s = {curves.road['s_start']:g} for {curve_steps} steps "
        f"({curve_steps * curves.simulation['dt']:.0f} s, "
        f"{curve_steps * curves.simulation['dt'] * cv['speed']:.0f} m), {curve_runs} runs. "
        f"Uncertainty sigma = {sigma} everywhere, all of it in "
        "Sigma_V (Sigma_R = 0, as the paper's scenarios).",
        "",
        "Noise models: *paper*: the pose is redrawn from N(pose, Sigma) each step (eq. 46, "
        f"lateral bound {first.noise['lateral_limit']:g} m) and the controller sees it; "
        "*measurement + UKF*: the true pose moves with process noise (sigma "
        f"{noise['process_sigma_x']:g} m, {noise['process_sigma_y']:g} m, "
        f"{noise['process_sigma_yaw_deg']:g} deg per step), the controller "
        "never sees it but gets the mean and covariance of a pose UKF fed with measurements "
        "N(true pose, Sigma_V); metrics are on the true pose.",
        "",
        "## In words",
        "",
        *_words(scenarios, comparisons),
        "",
        "## Does the adaptive look-ahead help UTPP once on the track?",
        "",
        f"RMS lateral offset over t >= {ON_TRACK:g} s (after the initial 0.5 m offset is "
        "corrected) of UTPP with d_l = K_d v + k_e |e| (`lateral_gain`) or "
        "K_d v + k_sigma sigma_lat (`sigma_gain`), minus UTPP with the paper's d_l = K_d v, "
        "paired per run [mm].",
        "",
        "| scenario | UTPP, paper's law [mm] | "
        + " | ".join(f"`{n}` minus UTPP [mm]" for n in ADAPTIVE)
        + " |",
        "|---|---|" + "---|" * len(ADAPTIVE),
    ]
    helped: list[str] = []
    hurt: list[str] = []
    same: list[str] = []
    for sc in scenarios:
        cells = []
        for name, ci in adaptive[sc.key].items():
            v = _verdict(ci)
            cells.append(f"{_mm(ci)} ({v})")
            (helped if v == "smaller" else hurt if v == "larger" else same).append(
                f"{name} on the {sc.title}"
            )
        lines.append(
            f"| {sc.title} | {_mm(base_rms[sc.key], signed=False)} | " + " | ".join(cells) + " |"
        )
    total = len(helped) + len(hurt) + len(same)
    lines += [
        "",
        f"Of the {total} (variant, scenario) pairs, the adaptive look-ahead significantly "
        f"reduces UTPP's on-track lateral error in {len(helped)}, increases it in {len(hurt)} "
        f"and makes no distinguishable difference in {len(same)}."
        + (f" It helps: {'; '.join(helped)}." if helped else "")
        + (f" It hurts: {'; '.join(hurt)}." if hurt else ""),
        "",
    ]
    for sc in scenarios:
        c = comparisons[sc.key]
        lines += [
            f"## {sc.title}",
            "",
            f"{c.runs} runs. Figures: "
            f"[mean |e| over time](baselines/{sc.key}/lateral_over_time.png), "
            f"[per-run RMS |e|](baselines/{sc.key}/rms_lateral_distribution.png), "
            f"[paths](baselines/{sc.key}/paths.png); all metrics in "
            f"[summary.md](baselines/{sc.key}/summary.md).",
            "",
            *_table(c),
            "",
        ]
    return "\n".join(lines)
