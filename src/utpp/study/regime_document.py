"""The document of the regime study: ``utpp study --regimes --out DIR`` writes
``DIR/regimes.md`` from the cells of :mod:`utpp.study.regimes`; every conclusion in it is
computed from its tables (a verdict, a count, a sign, a comparison)."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from utpp import __version__
from utpp.controllers.pure_pursuit import PHYSICAL_STEER_LIMIT
from utpp.sim.output import atomic_file, check_result_folder, write_table
from utpp.sim.progress import expect_runs
from utpp.study.compare import parse_specs
from utpp.study.regimes import (
    ALPHA,
    CONTROLLERS,
    FRONTIER_GAINS,
    PROBE_ALPHA,
    PROBE_SIGMA,
    QUICK,
    REGIMES,
    VEHICLE_ANCHOR,
    CellResult,
    Judged,
    judge,
    parting,
    regime_config,
    regime_frontier,
    run_cell,
    tangency_probe,
    with_extra,
)
from utpp.study.stats import Interval, paired_difference_ci

__all__ = ["run_regimes"]


def _sig(x: float) -> str:
    """Signed, 3 significant digits (at least 2 decimals for values above 1)."""
    return f"{x:+.2f}" if abs(x) >= 1.0 else f"{x:+.3g}"


def _mm(x: float) -> str:
    return _sig(1000.0 * x)


def _percent(x: float) -> str:
    """A signed percentage, one decimal, or two significant digits below 0.1 % (so that a
    small difference does not print as 0.0 %)."""
    return f"{x:+.1f}%" if abs(x) >= 0.1 or x == 0.0 else f"{x:+.2g}%"


def _ci_mm(ci: Interval) -> str:
    return f"{_mm(float(ci.mean))} [{_mm(float(ci.low))}, {_mm(float(ci.high))}]"


def _deg(x: float) -> str:
    return _sig(math.degrees(x))


def _ci_deg(ci: Interval) -> str:
    return f"{_deg(float(ci.mean))} [{_deg(float(ci.low))}, {_deg(float(ci.high))}]"


def _short_answer(lat: list[Judged], rate: list[Judged], cells: Sequence[CellResult],
                  frontier: Mapping[str, Any],
                  parting_rows: Sequence[Mapping[str, Any]]) -> list[str]:  # fmt: skip
    wins = [j for j in lat if j.verdict == "smaller"]
    losses = [j for j in lat if j.verdict == "larger"]
    aware = {"UTPP alpha 0.001", "UTPP alpha 1", "UTPP second order", "MC-PP", "CI-PP"}
    aware_wins = [j for j in wins if j.controller in aware]
    n = len(cells)
    lines = ["## Short answer", ""]
    if aware_wins:
        where: dict[str, list[Judged]] = {}
        for j in aware_wins:
            where.setdefault(j.cell, []).append(j)
        parts = []
        for cell, js in where.items():
            best = min(js, key=lambda j: float(j.holm.mean))
            parts.append(
                f"`{cell}` ({best.controller}: {_mm(float(best.holm.mean))} mm, "
                f"{_percent(100.0 * float(best.holm.mean) / best.reference)} of PP's "
                f"{1000.0 * best.reference:.1f} mm)"
            )
        lines.append(
            f"Using the pose uncertainty lowers the RMS lateral offset significantly (Holm, "
            f"family-wise 5% over {len(lat)} comparisons) in {len(where)} of {n} regimes: "
            + "; ".join(parts)
            + "."
        )
    else:
        lines.append(
            f"In none of the {n} regimes does a controller that uses the pose uncertainty "
            f"have a significantly smaller RMS lateral offset than PP (Holm, family-wise 5% "
            f"over {len(lat)} comparisons)."
        )
    others = [j for j in wins if j.controller not in aware]
    if others:
        cells_o = sorted({j.cell for j in others})
        lines.append(
            "A controller that ignores the uncertainty beats PP in "
            + ", ".join(f"`{c}`" for c in cells_o)
            + " ("
            + "; ".join(
                f"{j.controller} in `{j.cell}`: {_mm(float(j.holm.mean))} mm" for j in others
            )
            + ")."
        )
    ut_loss = [j for j in losses if j.controller == "UTPP alpha 0.001"]
    ut_win = [j for j in wins if j.controller == "UTPP alpha 0.001"]
    lines.append(
        f"UTPP at the paper's alpha = 0.001 is significantly worse than PP in "
        f"{len(ut_loss)} regimes and better in {len(ut_win)}"
        + (f" ({', '.join('`' + j.cell + '`' for j in ut_win)})" if ut_win else "")
        + "; its steering rate is lower in "
        f"{sum(1 for j in rate if j.controller == 'UTPP alpha 0.001' and j.verdict == 'smaller')}"
        f" of {n}."
    )
    lines.append(_second_order_words(cells, parting_rows))
    for road, (_, check) in frontier.items():
        if check.lateral is None:
            lines.append(f"On the paper's {road} PP's swept steering rates do not reach UTPP's.")
            continue
        lines.append(
            f"Is UTPP just a smoother PP? On the paper's {road}, PP at K_d = "
            f"{check.pp_gain:.3f} s has UTPP's steering rate (paired difference "
            f"{_ci_deg(check.rate)} deg/s); there UTPP's RMS lateral offset minus PP's is "
            f"{_ci_mm(check.lateral)} mm: {_check_words(check)}."
        )
    lines.append("")
    return lines


def _second_order_words(cells: Sequence[CellResult], parts: Sequence[Mapping[str, Any]]) -> str:
    """How far the second-order limit and UTPP at alpha = 0.001 are apart in the cells, and
    where along the closed-loop paths (:func:`parting`) they part most."""
    gap = max(
        abs(float(np.mean(c.metrics["UTPP alpha 0.001"].rms_lateral))
            - float(np.mean(c.metrics["UTPP second order"].rms_lateral)))
        for c in cells
    )  # fmt: skip
    apart = [
        c.regime.key
        for c in cells
        if not paired_difference_ci(
            c.metrics["UTPP second order"].rms_lateral, c.metrics["UTPP alpha 0.001"].rms_lateral
        ).contains(0.0)
    ]
    text = (
        'The second-order limit `[ut] method = "second_order"` and UTPP at alpha = 0.001 '
        f"have mean RMS lateral offsets within {1000.0 * gap:.2g} mm of each other in every "
        f"regime; their paired difference (95%) excludes 0 in {len(apart)} of {len(cells)}"
        + (f" ({', '.join(f'`{k}`' for k in apart)})" if apart else "")
        + (
            ": on these roads the paper's alpha behaves as its second-order limit"
            if not apart
            else ""
        )
    )
    if parts:
        worst = max(parts, key=lambda r: float(r["max_deg"]))
        text += (
            f". Along the closed-loop paths (below) the two laws part most at poses "
            f"'{worst['where']}' ({worst['case']}: up to {float(worst['max_deg']):.3g} deg)"
        )
    return text + "."


PART_DEG = 0.01
"""[deg]: the tangency probe calls two steering angles apart above this difference."""


def _tangency_words(
    probe: Sequence[Mapping[str, float]], parts: Sequence[Mapping[str, Any]]
) -> str:
    """What the tangency probe and the near-tangency poses of :func:`parting` show, read
    from their rows."""
    alpha, (_, sigma_y, _) = PROBE_ALPHA, PROBE_SIGMA
    spread = math.sqrt(3.0) * alpha * sigma_y
    weight = 1.0 / (2.0 * alpha**2 * 3.0)
    guard = math.degrees(PHYSICAL_STEER_LIMIT)
    apart = [r for r in probe if abs(r["difference_deg"]) > PART_DEG]
    close = [r for r in probe if abs(r["difference_deg"]) <= PART_DEG]
    text = (
        "On the paper's straight road, heading along it, d = 1 m, the paper's sigma, at "
        "lateral offset e = d - gap (`utpp.study.regimes.tangency_probe`); once the gap is "
        f"smaller than the sigma points' spread in y (sqrt(3) {alpha:g} sigma_y = "
        f"{spread:.2g} m), one sigma point's look-ahead circle misses the road and that point "
        f"falls back to the nearest road point, and the UT weights are {weight:.2g}. "
    )
    if apart:
        widest = max(float(r["gap_m"]) for r in apart)
        guarded = [r for r in apart if abs(abs(r["utpp_deg"]) - guard) < 1e-9]
        text += (
            f"UTPP at alpha = {alpha:g} and the second-order limit differ by more than "
            f"{PART_DEG:g} deg at {len(apart)} of the {len(probe)} gaps, at gaps of {widest:.0e} "
            f"m and {'smaller' if len(apart) > 1 else 'only'} ("
            + ("below" if widest < spread else "not below")
            + " the spread)"
            + (
                f", where UTPP's command sits at the +-{guard:.0f} degree guard in "
                f"{len(guarded)} of them"
                if guarded
                else ""
            )
            + (
                f"; at the other gaps they agree within "
                f"{max(abs(r['difference_deg']) for r in close):.2g} deg"
                if close
                else ""
            )
            + ". "
        )
    else:
        text += (
            f"UTPP at alpha = {alpha:g} and the second-order limit agree within {PART_DEG:g} deg "
            f"at all {len(probe)} gaps. "
        )
    so_pp = max(abs(r["second_order_deg"] - r["pp_deg"]) for r in probe)
    ut_pp = max(abs(r["utpp_deg"] - r["pp_deg"]) for r in probe)
    text += (
        f"The second-order limit, which differentiates the mean pose's own branch, stays within "
        f"{so_pp:.2g} deg of PP at every gap of the probe (UTPP: up to {ut_pp:.3g} deg). The "
        "probe heads along the road, where the terms of the Hessian that diverge at tangency "
        "(like 1/D^3, D = q.c' -> 0) meet the zero covariance between y and yaw; with a "
        "heading error they do not vanish"
    )
    tangent = [r for r in parts if r["where"] == "near tangency"]
    if not tangent:
        return text + ", and no pose along the closed-loop paths above is near tangency."
    poses = sum(int(r["poses"]) for r in tangent)
    worst = max(float(r["max_deg"]) for r in tangent)
    if worst > PART_DEG:
        return text + (
            f", and along the closed-loop paths above the {poses} 'near tangency' poses differ "
            f"by up to {worst:.0f} degrees"
            + (
                f" (two commands at the guard on opposite sides: 2 x {guard:.0f} = {2 * guard:.0f})"
                if abs(worst - 2 * guard) < 1e-6
                else ""
            )
            + ": near tangency neither law is reliable."
        )
    return text + (
        f"; yet along the closed-loop paths above the {poses} 'near tangency' poses differ by "
        f"at most {worst:.2g} degrees."
    )


def _check_words(check: Any) -> str:
    if check.lateral.high < 0:
        return "UTPP lies below PP's front, so it buys something a longer look-ahead does not"
    if check.lateral.low > 0:
        return "UTPP lies above PP's front: a longer look-ahead buys the same smoothness for less"
    return "UTPP lies on PP's front: it buys nothing a longer look-ahead does not"


def _samples_text(cells: Sequence[CellResult]) -> str:
    """``"32 samples in `a`, `b`; 16 samples in `c`"``: MC-PP's sample counts by cell."""
    parts = []
    for k in sorted({c.regime.samples for c in cells}, reverse=True):
        keys = ", ".join(f"`{c.regime.key}`" for c in cells if c.regime.samples == k)
        parts.append(f"{k} samples in {keys}")
    return "; ".join(parts)


def _runs_text(cells: Sequence[CellResult], runs: int) -> str:
    """``"10000 runs of 150 steps; 2000 runs of 150 steps in `a`, `b`"``: the cells' runs and
    steps, the most common first without its cells."""
    groups: dict[tuple[int, int], list[str]] = {}
    for c in cells:
        groups.setdefault((c.regime.cell_runs(runs), c.regime.steps), []).append(c.regime.key)
    order = sorted(groups, key=lambda g: -len(groups[g]))
    parts = [f"{order[0][0]} runs of {order[0][1]} steps"]
    parts += [
        f"{n} runs of {k} steps in " + ", ".join(f"`{c}`" for c in groups[(n, k)])
        for n, k in order[1:]
    ]
    return "; ".join(parts)


def _vehicle_design(cells: Sequence[CellResult]) -> str:
    """The design's words on the vehicle cells (none in the design: no words)."""
    vehicle = [c for c in cells if c.regime.axis]
    if not vehicle:
        return ""
    anchor = next(r for r in REGIMES if r.axis == "anchor")
    axes = list(dict.fromkeys(c.regime.axis for c in vehicle if c.regime.axis != "anchor"))
    return (
        f"; and {len(vehicle)} of vehicles as they are, from the dynamic anchor "
        f"`{anchor.key}` ({anchor.what}; K_d = "
        f"{VEHICLE_ANCHOR['controller.lookahead_gain']:g} s with d_min = "
        f"{VEHICLE_ANCHOR['controller.min_lookahead']:g} m, the paper's noise with sigma = "
        f"(0, 0.1 m, {VEHICLE_ANCHOR['uncertainty.vehicle.sigma_yaw_deg']:g} deg))"
        + (" one or two factors at a time along " + ", ".join(axes) if axes else "")
    )


_AWARE = ("UTPP alpha 0.001", "UTPP alpha 1", "UTPP second order", "MC-PP", "CI-PP")
"""The study's controllers that use the pose uncertainty."""


def _vehicle_section(
    cells: Sequence[CellResult], by_lat: Mapping[tuple[str, str], Judged], runs: int
) -> list[str]:
    """``## Vehicles as they are``: the vehicle cells by axis, every sentence counted from
    their Holm verdicts (no section without vehicle cells)."""
    vehicle = [c for c in cells if c.regime.axis]
    if not vehicle:
        return []
    n = len(vehicle)
    ut = [by_lat[(c.regime.key, "UTPP alpha 0.001")] for c in vehicle]

    def keys(js: Sequence[Judged]) -> str:
        return ", ".join(f"`{j.cell}`" for j in js) if js else "none"

    lines = ["", "## Vehicles as they are", ""]
    smaller = [j for j in ut if j.verdict == "smaller"]
    larger = [j for j in ut if j.verdict == "larger"]
    same = [j for j in ut if j.verdict == "not distinguishable"]
    text = (
        f"In the {n} vehicle cells UTPP at alpha = 0.001 has a significantly smaller RMS "
        f"lateral offset than PP in {len(smaller)} ({keys(smaller)}), a larger one in "
        f"{len(larger)} ({keys(larger)}) and is not distinguishable from PP in {len(same)} "
        f"({keys(same)})."
    )
    biggest = max(ut, key=lambda j: abs(float(j.holm.mean)))
    text += (
        f" Its largest difference from PP is {_mm(float(biggest.holm.mean))} mm in "
        f"`{biggest.cell}` ({100.0 * float(biggest.holm.mean) / biggest.reference:+.2f}% of "
        f"PP's {1000.0 * biggest.reference:.1f} mm)."
    )
    aware = [
        by_lat[(c.regime.key, name)]
        for c in vehicle
        for name in _AWARE
        if (c.regime.key, name) in by_lat
    ]
    wins = [j for j in aware if j.verdict == "smaller"]
    if wins:
        cells_won = list(dict.fromkeys(j.cell for j in wins))
        parts = []
        for cell in cells_won:
            best = min((j for j in wins if j.cell == cell), key=lambda j: float(j.holm.mean))
            parts.append(
                f"`{cell}` ({best.controller}: {_mm(float(best.holm.mean))} mm, "
                f"{100.0 * float(best.holm.mean) / best.reference:+.2f}%)"
            )
        text += (
            f" A controller that uses the pose uncertainty beats PP significantly in "
            f"{len(cells_won)} of the {n}: " + "; ".join(parts) + "."
        )
    else:
        text += (
            f" No controller that uses the pose uncertainty beats PP significantly in any of "
            f"the {n}."
        )
    lines += [text, ""]
    for axis in dict.fromkeys(c.regime.axis for c in vehicle):
        group = [c for c in vehicle if c.regime.axis == axis]
        js = [by_lat[(c.regime.key, "UTPP alpha 0.001")] for c in group]
        counts = {v: sum(1 for j in js if j.verdict == v)
                  for v in ("smaller", "larger", "not distinguishable")}  # fmt: skip
        worded = ", ".join(f"{v} in {k}" for v, k in counts.items() if k)
        lines.append(f"- {axis} ({', '.join(f'`{c.regime.key}`' for c in group)}): UTPP - PP "
                     f"{worded} of {len(group)}.")  # fmt: skip
    stanley = [by_lat[(c.regime.key, "Stanley")] for c in vehicle
               if (c.regime.key, "Stanley") in by_lat]  # fmt: skip
    if stanley:
        ratio = {j.cell: j.mean / j.reference for j in stanley if j.reference > 0.0}
        worst = max(ratio, key=ratio.__getitem__)
        far = [j.cell for j in stanley if j.mean >= LANE_WIDTH]
        lines.append(
            f"- Stanley: larger than PP in {sum(1 for j in stanley if j.verdict == 'larger')} "
            f"of {len(stanley)}, smaller in {sum(1 for j in stanley if j.verdict == 'smaller')}"
            f"; its RMS lateral offset is up to {ratio[worst]:.1f} times PP's (`{worst}`)"
            + (
                f"; in {len(far)} cells ({', '.join(f'`{c}`' for c in far)}) it is "
                f"{LANE_WIDTH:g} m or more (a lane's width) off on average: it leaves the lane"
                if far
                else ""
            )
            + "."
        )
    lines += ["", "RMS lateral offset [mm]: PP's mean; the differences against PP with their "
              "Holm-level intervals and verdicts.", ""]  # fmt: skip
    body = []
    for c in vehicle:
        k = c.regime.key
        u = by_lat[(k, "UTPP alpha 0.001")]
        aw = [by_lat[(k, name)] for name in _AWARE[1:] if (k, name) in by_lat]
        best = min(aw, key=lambda j: float(j.holm.mean))
        st = by_lat.get((k, "Stanley"))
        body.append([
            f"`{k}`", c.regime.axis, f"{c.regime.cell_runs(runs)} x {c.regime.steps}",
            f"{1000.0 * u.reference:.1f}", f"{_ci_mm(u.holm)}, {u.verdict}",
            f"{best.controller}: {_ci_mm(best.holm)}, {best.verdict}",
            f"{_ci_mm(st.holm)}, {st.verdict}" if st is not None else "-",
        ])  # fmt: skip
    lines += _table(
        ["cell", "axis", "runs x steps", "PP [mm]", "UTPP alpha 0.001 - PP",
         "best other uncertainty-aware - PP", "Stanley - PP"],
        body,
    )  # fmt: skip
    return lines


LANE_WIDTH = 3.5
"""[m]: a mean RMS lateral offset this large is a lane's width off the lane's centre."""


def _table(head: list[str], body: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in body]
    return out


def _document(
    cells: Sequence[CellResult],
    lat: list[Judged],
    rate: list[Judged],
    frontier: Mapping[str, Any],
    parts: list[dict[str, Any]],
    probe: list[dict[str, float]],
    *,
    runs: int,
    seed: int,
    quick: bool,
    controllers: Sequence[tuple[str, str]] = CONTROLLERS,
) -> str:
    by_lat = {(j.cell, j.controller): j for j in lat}
    by_rate = {(j.cell, j.controller): j for j in rate}
    names = list(cells[0].metrics)
    lines = ["# Where does uncertainty-aware steering pay?", ""]
    if quick:
        lines += ["**Quick mode** (`--quick`): a few cells and runs, for tests; not the study.", ""]
    lines += _short_answer(lat, rate, cells, frontier, parts)
    lines += [
        "## Design",
        "",
        f"{len(cells)} cells: {sum(1 for c in cells if not c.regime.axis)}, each one regime "
        "where the UT correction "
        "`1/2 sum Sigma_ij d2delta/dx_i dx_j` should matter, reached from the paper's anchors "
        "(straight road, circle of R = 5 m, d_l = K_d v = 1 m, sigma = (0, 0.1 m, 10 deg), "
        "the paper's noise) by moving one or two factors (see `utpp.study.regimes` for the "
        "reasons: a full factorial over the eight factors would be 256 cells)"
        + _vehicle_design(cells)
        + f". Every cell: {_runs_text(cells, runs)} (dt = 0.1 s) per controller, seed {seed}, "
        "all controllers on common random numbers (run k of every controller draws the same "
        "noise). Controllers: "
        + ", ".join(f"`{s}` ({n})" if s != n else f"`{s}`" for s, n in controllers)
        + "; MC-PP with "
        + _samples_text(cells)
        + " (a cheap MC-PP: its own sampling noise is part of its result)."
        + (
            " The UKF's covariance grows between measurements in `sparse-ukf` (corrected "
            "every 10th period)."
            if any(c.regime.key == "sparse-ukf" for c in cells)
            else ""
        ),
        "",
    ]
    lines += _table(
        ["cell", "noise", "what", "why", "runs x steps"],
        [[f"`{c.regime.key}`", "paper (eq. 46)" if c.regime.noise == "paper"
          else "measurement + UKF", c.regime.what, c.regime.why,
          f"{c.regime.cell_runs(runs)} x {c.regime.steps}"] for c in cells],
    )  # fmt: skip
    lines += [
        "",
        "**Statistics.** For each cell and controller the paired difference against PP of the "
        "per-run RMS lateral offset (and, separately, of the RMS steering rate). Multiple "
        f"comparisons: Holm's step-down procedure at family-wise level {ALPHA} over all "
        f"{len(lat)} lateral-offset differences (and over the {len(rate)} steering-rate "
        "differences), applied to intervals: the difference with the i-th smallest p-value "
        "(i from 0) is shown with its paired t-interval at level 1 - 0.05/(m - i), and the "
        "verdict is read from that interval: *smaller* or *larger* when it excludes 0, "
        "*not distinguishable* from the first interval in p-value order that contains 0 on.",
        "",
        "## Per regime: the best controller",
        "",
    ]
    body = []
    for c in cells:
        means = {n: float(np.mean(c.metrics[n].rms_lateral)) for n in names}
        best = min(means, key=means.__getitem__)
        if best == "PP":
            second = min((n for n in names if n != "PP"), key=means.__getitem__)
            j = by_lat[(c.regime.key, second)]
            what = f"PP; next {second}: {_ci_mm(j.holm)} mm, {j.verdict}"
        else:
            j = by_lat[(c.regime.key, best)]
            what = f"{best}: {_ci_mm(j.holm)} mm vs PP, {j.verdict}"
        u = by_lat[(c.regime.key, "UTPP alpha 0.001")]
        ur = by_rate[(c.regime.key, "UTPP alpha 0.001")]
        body.append([
            f"`{c.regime.key}`", f"{1000.0 * means['PP']:.1f}", what,
            f"{_ci_mm(u.holm)}, {u.verdict}", f"{_ci_deg(ur.holm)}, {ur.verdict}",
        ])  # fmt: skip
    lines += _table(
        ["cell", "PP RMS lateral [mm]", "smallest mean RMS lateral (difference vs PP [mm], "
         "Holm interval)", "UTPP (alpha 0.001) - PP, RMS lateral [mm]",
         "UTPP (alpha 0.001) - PP, RMS steering rate [deg/s]"],
        body,
    )  # fmt: skip
    lines += _vehicle_section(cells, by_lat, runs)
    lines += ["", "## Every controller, every cell", ""]
    lines.append(
        "RMS lateral offset: mean [mm], and the difference against PP [mm] with its Holm-level "
        "interval and verdict; the RMS steering rate's difference [deg/s] likewise; mean "
        "look-ahead fallback steps per run."
    )
    lines.append("")
    for c in cells:
        lines += [f"### `{c.regime.key}`: {c.regime.what}", ""]
        body = []
        for n in names:
            m = c.metrics[n]
            fb = f"{float(np.mean(m.fallback_count)):.2f}"
            if n == "PP":
                pp_rate = math.degrees(float(np.mean(m.rms_steer_rate)))
                pp_lat = 1000.0 * float(np.mean(m.rms_lateral))
                body.append([n, f"{pp_lat:.2f}", "", "", f"{pp_rate:.2f}", "", fb])
                continue
            jl, jr = by_lat[(c.regime.key, n)], by_rate[(c.regime.key, n)]
            body.append([n, f"{1000.0 * jl.mean:.2f}", f"{_ci_mm(jl.holm)} ({jl.level:.5f})",
                         jl.verdict, f"{math.degrees(jr.mean):.2f}",
                         f"{_ci_deg(jr.holm)}, {jr.verdict}", fb])  # fmt: skip
        lines += _table(
            ["controller", "RMS lateral [mm]", "- PP [mm] (Holm level)", "verdict",
             "RMS steering rate [deg/s]", "- PP [deg/s], verdict", "fallback steps"],
            body,
        )  # fmt: skip
        lines.append("")
    lines += ["## Is UTPP just a smoother PP?", ""]
    lines.append(
        "PP and UTPP (alpha = 0.001) over the look-ahead gain "
        f"`{FRONTIER_GAINS.split('=')[1]}` s on the paper's roads and noise, {runs} runs per "
        "cell (`utpp sweep ... --frontier rms_lateral,rms_steer_rate`; files under "
        "`regimes/frontier-*`). The physics check: PP's mean steering rate "
        "falls strictly with its look-ahead gain ("
        + ", ".join(
            f"{road}: {'yes' if ch.pp_rate_falls else 'NO'}" for road, (_, ch) in frontier.items()
        )
        + "). The matched-gain check: PP at the gain K* whose steering rate equals UTPP's at "
        "K_d = 1 s (interpolated, then refined on paired runs until the paired rate "
        "difference's 95% interval contains 0), and there the paired difference of the RMS "
        "lateral offset, UTPP - PP(K*)."
    )
    lines.append("")
    body = []
    for road, (_, ch) in frontier.items():
        if ch.lateral is None:
            body.append([road, "-", "-", "-", ch.verdict])
            continue
        body.append([road, f"{ch.pp_gain:.3f}", _ci_deg(ch.rate), _ci_mm(ch.lateral),
                     _check_words(ch)])  # fmt: skip
    lines += _table(["road", "K* [s]", "UTPP - PP(K*), steering rate [deg/s]",
                     "UTPP - PP(K*), RMS lateral [mm]", "reading"], body)  # fmt: skip
    lines.append("")
    for road, (table, _) in frontier.items():
        lines += [f"{road}: points (mean RMS lateral [mm], mean RMS steering rate [deg/s]); "
                  "`*` dominated by another point of either controller.", ""]  # fmt: skip
        rows = []
        for i in range(len(table["controller"])):
            rows.append([
                table["controller"][i], table["controller.lookahead_gain"][i],
                f"{1000.0 * table['rms_lateral_mean'][i]:.2f}",
                f"{math.degrees(table['rms_steer_rate_mean'][i]):.2f}",
                "*" if table["dominated"][i] == "yes" else "",
            ])  # fmt: skip
        lines += _table(["controller", "K_d [s]", "RMS lateral [mm]", "RMS steering rate [deg/s]",
                         "dominated"], rows)  # fmt: skip
        lines.append("")
    lines += ["## Second order against UTPP at alpha = 0.001: where they part", ""]
    lines.append(
        '`[ut] method = "second_order"` computes UTPP\'s alpha -> 0 limit '
        "`delta + 1/2 tr(Sigma H)` with the exact Hessian (implicit differentiation of the "
        "look-ahead intersection, or of the foot point on the fallback branch, on the mean "
        "pose's local road model). Along UTPP's own closed-loop paths (the paper's noise), "
        "both laws evaluated at every visited pose; the absolute difference [deg] by where the "
        "mean pose's target lies: the fallback branch; within 1 cm of a curvature jump of the "
        "road (a joint) or of an open road's end; near tangency of the look-ahead circle "
        "(the target within 10 deg of the road normal: next to the fallback switch, where the "
        "Hessian grows without bound); elsewhere."
    )
    lines.append("")
    lines += _table(
        ["road", "where", "poses", "median [deg]", "99th percentile [deg]", "max [deg]"],
        [[r["case"], r["where"], str(r["poses"]), f"{r['median_deg']:.2e}",
          f"{r['p99_deg']:.2e}", f"{r['max_deg']:.2e}"] for r in parts],
    )  # fmt: skip
    lines += [
        "",
        _tangency_words(probe, parts),
        "",
    ]
    lines += _table(
        ["gap [m]", "PP [deg]", "UTPP alpha 0.001 [deg]", "second order [deg]",
         "difference [deg]"],
        [[f"{r['gap_m']:.0e}", f"{r['pp_deg']:.4f}", f"{r['utpp_deg']:.4f}",
          f"{r['second_order_deg']:.4f}", f"{r['difference_deg']:.3g}"] for r in probe],
    )  # fmt: skip
    lines += [
        "",
        "## Reproduce",
        "",
        "```sh",
        "utpp study --regimes --out docs" + (" --quick" if quick else ""),
        "```",
        "",
        f"utpp {__version__}; per-cell tables with every metric in `regimes/cells.csv`.",
        "",
    ]
    return "\n".join(lines)


def _cells_table(lat: list[Judged], rate: list[Judged]) -> dict[str, np.ndarray]:
    rows = lat + rate
    return {
        "cell": np.asarray([j.cell for j in rows], dtype=str),
        "controller": np.asarray([j.controller for j in rows], dtype=str),
        "metric": np.asarray([j.metric for j in rows], dtype=str),
        "mean": np.asarray([j.mean for j in rows]),
        "pp_mean": np.asarray([j.reference for j in rows]),
        "difference": np.asarray([float(j.plain.mean) for j in rows]),
        "low95": np.asarray([float(j.plain.low) for j in rows]),
        "high95": np.asarray([float(j.plain.high) for j in rows]),
        "holm_level": np.asarray([j.level for j in rows]),
        "holm_low": np.asarray([float(j.holm.low) for j in rows]),
        "holm_high": np.asarray([float(j.holm.high) for j in rows]),
        "verdict": np.asarray([j.verdict for j in rows], dtype=str),
    }


def run_regimes(
    out_dir: str | Path,
    *,
    runs: int | None = None,
    seed: int = 0,
    quick: bool = False,
    log: Callable[[str], None] | None = None,
    force: bool = False,
    extra: Sequence[str] = (),
) -> Path:
    """Run the regime search and write ``out_dir/regimes.md`` (module docstring).

    Parameters
    ----------
    out_dir : path
    runs : int, optional
        Runs per controller and cell (default 10000; ``quick``: 200).
    seed : int
    quick : bool
        Only the cells :data:`QUICK`, one frontier, a short parting analysis.
    log : callable, optional
        Receives one progress line per cell (default: stderr).
    force : bool
        Replace ``out_dir/regimes`` even if it is not an earlier result of this function
        (:func:`utpp.sim.output.check_result_folder`).
    extra : sequence of str
        More controllers for every cell, as ``utpp compare``'s specs (a user's controller:
        ``python:controller.entry=mine.py:Mine``), judged against PP with the others (one
        Holm family over all comparisons of a metric); the frontiers and the parting
        analysis stay PP's and UTPP's.
    """
    import sys

    say = log if log is not None else (lambda s: print(s, file=sys.stderr, flush=True))
    runs = (200 if quick else 10_000) if runs is None else int(runs)
    controllers = with_extra(extra)
    if extra:  # every spec resolved on the first cell before the folder is touched
        first = REGIMES[0]
        base = regime_config(first, runs=runs, steps=first.steps, seed=seed)
        parse_specs(base, [s for s, _ in controllers[len(CONTROLLERS) :]], runs=runs)
    out = Path(out_dir)
    folder = out / "regimes"
    check_result_folder(folder, "regimes", force=force, out=out)  # before removing it
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    regimes = [r for r in REGIMES if r.key in QUICK] if quick else list(REGIMES)
    roads = ("circle",) if quick else ("circle", "straight")
    # the cells and the frontier sweeps; the matched-gain refinements and the parting
    # analysis announce their runs when they start
    gains = len(FRONTIER_GAINS.split("=")[1].split(","))
    cell_runs = sum(r.cell_runs(runs) for r in regimes)
    expect_runs(cell_runs * len(controllers) + len(roads) * gains * 2 * runs)
    cells = []
    for r in regimes:
        cells.append(
            run_cell(r, runs=r.cell_runs(runs), steps=r.steps, seed=seed, controllers=controllers)
        )
        say(f"regimes: {r.key} done in {cells[-1].seconds:.1f} s")
    lat = judge(cells, "rms_lateral")
    rate = judge(cells, "rms_steer_rate")
    frontier = {}
    for road in roads:
        frontier[road] = regime_frontier(road, folder / f"frontier-{road}", runs=runs, seed=seed)
        say(f"regimes: frontier on the {road} done")
    parts = parting(runs=10 if quick else 40, seed=seed, quick=quick)
    path = folder / "cells.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, _cells_table(lat, rate))
    path = folder / "parting.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, {k: np.asarray([p[k] for p in parts]) for k in parts[0]})
    probe = tangency_probe()
    path = folder / "tangency.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, {k: np.asarray([p[k] for p in probe]) for k in probe[0]})
    text = _document(cells, lat, rate, frontier, parts, probe, runs=runs, seed=seed,
                     quick=quick, controllers=controllers)  # fmt: skip
    target = out / "regimes.md"
    with atomic_file(target, out=out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target
