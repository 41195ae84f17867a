"""Figures. The only module that imports matplotlib; functions take results and an ``ax``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from utpp.sim.metrics import METRIC_UNITS

if TYPE_CHECKING:  # figures take roads and results, never the simulator or a map reader
    from utpp.roads.base import Road
    from utpp.roads.opendrive import SampledLane
    from utpp.sim.maneuver import ManeuverResult
    from utpp.sim.simulate import SimulationResult
    from utpp.study.stats import Interval  # intervals are drawn, never computed, here

__all__ = [
    "CASE_COLORS",
    "comparison_paths_figure",
    "frontier_figure",
    "lateral_bands_figure",
    "maneuver_figure",
    "metric_distribution_figure",
    "paper_figure",
    "plot_lateral_bands",
    "plot_maneuver",
    "plot_metric_distribution",
    "plot_paths",
    "plot_steering",
    "plot_sweep_lines",
    "road_lanes_figure",
    "simulation_figure",
    "sweep_heatmap_figure",
    "sweep_metric_figure",
]

CASE_COLORS = {"PP w/o noise": "tab:red", "PP w/ noise": "tab:blue", "UTPP w/ noise": "m"}
ROAD_COLOR = "tab:green"
# axis labels in plain text (Unicode superscripts), not mathtext: the first mathtext label of
# a process builds matplotlib's TeX parser, a tenth of a second of every one-run command
X_LABEL = "x\u1d33 [m]"  # x^G, the global frame's x of the paper
Y_LABEL = "y\u1d33 [m]"
STEER_LABEL = "\u03b4 [deg]"  # delta, the steering angle


def _bounds(
    results: Mapping[str, SimulationResult], margin: float = 1.0
) -> tuple[float, float, float, float]:
    xy = np.concatenate([r.poses[..., :2].reshape(-1, 2) for r in results.values()])
    return _box(xy, margin)


def _box(xy: np.ndarray, margin: float = 1.0) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` [m] of the points ``xy`` ``(n, 2)``, ``margin`` around."""
    lo, hi = np.nanmin(xy, axis=0) - margin, np.nanmax(xy, axis=0) + margin  # NaN: ended runs
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def plot_paths(
    ax: Axes,
    road: Road,
    results: Mapping[str, SimulationResult],
    *,
    run: int = 0,
    equal_aspect: bool = True,
) -> Axes:
    """Rear-axle paths ``(x, y)`` of one run per result, over the reference road."""
    outline = road.outline(_bounds(results))
    ax.plot(outline[:, 0], outline[:, 1], color=ROAD_COLOR, lw=2.5, alpha=0.6, label="road")
    for label, result in results.items():
        xy = result.poses[run, :, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=CASE_COLORS.get(label), lw=1.2, label=label)
    ax.plot(*results[next(iter(results))].poses[run, 0, :2], "ko", ms=4, label="start")
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    if equal_aspect:
        ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_steering(
    ax: Axes, results: Mapping[str, SimulationResult], *, run: int = 0, over: str = "x"
) -> Axes:
    """Steering angle [deg] of one run per result over ``x`` [m] or time ``t`` [s]."""
    for label, result in results.items():
        abscissa = result.poses[run, :, 0] if over == "x" else result.time
        ax.plot(
            abscissa,
            np.degrees(result.steer[run]),
            color=CASE_COLORS.get(label),
            lw=1.0,
            label=label,
        )
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(X_LABEL if over == "x" else "t [s]")
    ax.set_ylabel(STEER_LABEL)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def paper_figure(
    road: Road,
    results: Mapping[str, SimulationResult],
    *,
    title: str,
    caption: str,
    equal_aspect: bool = True,
    time_panel: bool = False,
) -> Figure:
    """The layout of the paper's Figures 9 and 10: paths over x, then steering over x.

    ``time_panel`` adds the steering over time, readable where x is not monotone (a circle).
    """
    rows = 3 if time_panel else 2
    ratios = (1.4, 1.0, 1.0) if time_panel else (1.2, 1.0)
    fig, axes = plt.subplots(rows, 1, figsize=(8.0, 4.0 * rows), height_ratios=ratios)
    plot_paths(axes[0], road, results, equal_aspect=equal_aspect)
    plot_steering(axes[1], results, over="x")
    if time_panel:
        plot_steering(axes[2], results, over="t")
    axes[0].set_title(title)
    fig.text(0.01, 0.005, caption, fontsize=7.5, wrap=True, va="bottom")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def simulation_figure(road: Road, result: SimulationResult, *, max_runs: int = 50) -> Figure:
    """Paths of the first ``max_runs`` runs (at most those ``result`` kept) over the road
    (drawn over the box of those paths), and their steering over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 8.0))
    shown = min(result.kept_runs, max_runs)
    alpha = 1.0 if shown == 1 else max(0.08, 1.0 / shown**0.5)
    outline = road.outline(_box(result.poses[:shown, :, :2].reshape(-1, 2)))
    top.plot(outline[:, 0], outline[:, 1], color=ROAD_COLOR, lw=2.5, alpha=0.6, label="road")
    for k in range(shown):
        top.plot(
            result.poses[k, :, 0],
            result.poses[k, :, 1],
            color="tab:blue",
            lw=0.8,
            alpha=alpha,
            label="path" if k == 0 else None,
        )
        bottom.plot(result.time, np.degrees(result.steer[k]), color="tab:blue", lw=0.8, alpha=alpha)
    top.set_xlabel(X_LABEL)
    top.set_ylabel(Y_LABEL)
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    top.legend(loc="best", fontsize=8)
    top.set_title(f"{shown} of {result.runs} run(s)")
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel(STEER_LABEL)
    bottom.grid(True, alpha=0.3)
    # fixed margins [fraction of 8 in] that fit tick labels of up to 7 characters: the figure
    # of every `utpp simulate`, where tight_layout's text measuring doubles the drawing time
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.07, top=0.95, hspace=0.22)
    return fig


def save_figure(fig: Figure, path: str) -> None:
    """Save and close a figure."""
    fig.savefig(path, dpi=130)
    plt.close(fig)


# --- comparisons (``utpp compare``) ---------------------------------------------------------


def plot_lateral_bands(
    ax: Axes,
    bands: Mapping[str, tuple[np.ndarray, Interval]],
    *,
    colors: Mapping[str, str] | None = None,
) -> Axes:
    """Mean ``|e(t)|`` [m] over time [s] per controller with its confidence band.

    ``bands`` maps a label to ``(time, interval)``, the interval's fields being arrays of the
    shape of ``time`` (e.g. ``mean_ci(abs(lateral), axis=0)``).
    """
    for i, (label, (time, ci)) in enumerate(bands.items()):
        color = (colors or {}).get(label, f"C{i % 10}")
        ax.fill_between(time, ci.low, ci.high, color=color, alpha=0.25, lw=0)
        ax.plot(time, ci.mean, color=color, lw=1.4, label=f"{label}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mean |e| [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, title="line: mean; band: 95% CI", title_fontsize=8)
    return ax


def plot_metric_distribution(
    ax: Axes,
    values: Mapping[str, np.ndarray],
    *,
    colors: Mapping[str, str] | None = None,
    xlabel: str = "",
) -> Axes:
    """Per-run values of one metric per controller: horizontal box plots (quartiles, whiskers
    at 1.5 IQR) over the individual runs (jittered dots), with the mean as a black diamond."""
    labels = list(values)
    positions = np.arange(len(labels))[::-1].astype(float)  # first controller on top
    data = [np.asarray(values[label], dtype=np.float64) for label in labels]
    box = ax.boxplot(
        data,
        positions=positions,
        orientation="horizontal",
        widths=0.55,
        showfliers=False,
        patch_artist=True,
        medianprops={"color": "k", "lw": 1.2},
    )
    jitter = np.random.default_rng(0)  # fixed: the figure is reproducible
    for i, (label, v) in enumerate(zip(labels, data, strict=True)):
        color = (colors or {}).get(label, f"C{i % 10}")
        box["boxes"][i].set(facecolor=color, alpha=0.35, edgecolor=color)
        y = positions[i] + jitter.uniform(-0.2, 0.2, v.size)
        ax.plot(v, y, ".", color=color, ms=3, alpha=0.5)
        ax.plot(v.mean(), positions[i], "D", color="k", ms=5, label="mean" if i == 0 else None)
    ax.set_yticks(positions, labels)
    ax.set_xlabel(xlabel)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def comparison_paths_figure(
    panels: Mapping[str, tuple[Road, np.ndarray]],
    *,
    colors: Mapping[str, str] | None = None,
    runs: int | None = None,
) -> Figure:
    """One panel per controller: a faint overlay of its paths ``(n, steps + 1, 2)`` [m] over
    the road, all panels on the same axes limits. ``runs`` (the total) goes in the titles."""
    n = len(panels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4.6 * cols, 4.4 * rows), sharex=True, sharey=True, squeeze=False
    )
    xy = np.concatenate([paths.reshape(-1, 2) for _, paths in panels.values()])
    lo, hi = np.nanmin(xy, axis=0) - 0.5, np.nanmax(xy, axis=0) + 0.5  # NaN: ended runs
    bounds = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
    for i, (label, (road, paths)) in enumerate(panels.items()):
        ax = axes.flat[i]
        color = (colors or {}).get(label, f"C{i % 10}")
        outline = road.outline(bounds)
        ax.plot(outline[:, 0], outline[:, 1], color=ROAD_COLOR, lw=2.5, alpha=0.6, label="road")
        alpha = 1.0 if len(paths) == 1 else max(0.08, 1.0 / len(paths) ** 0.5)
        for k, path in enumerate(paths):
            ax.plot(
                path[:, 0],
                path[:, 1],
                color=color,
                lw=0.7,
                alpha=alpha,
                label="paths" if k == 0 else None,
            )
        ax.plot(*paths[0, 0], "ko", ms=4, label="start")
        total = f" of {runs}" if runs is not None else ""
        ax.set_title(f"{label} ({len(paths)}{total} runs)", fontsize=10)
        ax.set_xlim(bounds[0], bounds[1])
        ax.set_ylim(bounds[2], bounds[3])
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(X_LABEL)
        if i % cols == 0:
            ax.set_ylabel(Y_LABEL)
        if i == 0:
            ax.legend(loc="best", fontsize=8)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


def lateral_bands_figure(
    bands: Mapping[str, tuple[np.ndarray, Interval]],
    *,
    differences: Mapping[str, tuple[np.ndarray, Interval]] | None = None,
    reference: str = "",
    colors: Mapping[str, str] | None = None,
    title: str = "",
) -> Figure:
    """A figure of :func:`plot_lateral_bands`; with ``differences`` (label -> ``(time,
    paired interval of |e| - |e_reference|)``) a second panel shows them around 0."""
    if not differences:
        fig, ax = plt.subplots(figsize=(8.0, 4.5))
        plot_lateral_bands(ax, bands, colors=colors)
        ax.set_title(title)
        fig.tight_layout()
        return fig
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(8.0, 7.0), sharex=True, height_ratios=(1.4, 1.0)
    )
    plot_lateral_bands(top, bands, colors=colors)
    top.set_xlabel("")
    top.set_title(title)
    order = list(bands)
    for label, (time, ci) in differences.items():
        i = order.index(label) if label in order else 0
        color = (colors or {}).get(label, f"C{i % 10}")
        bottom.fill_between(time, ci.low, ci.high, color=color, alpha=0.25, lw=0)
        bottom.plot(time, ci.mean, color=color, lw=1.2, label=f"{label} - {reference}")
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel(f"|e| - |e| of {reference} [m]")
    bottom.grid(True, alpha=0.3)
    bottom.legend(loc="best", fontsize=8, title="paired difference, 95% band", title_fontsize=8)
    fig.tight_layout()
    return fig


def metric_distribution_figure(
    values: Mapping[str, np.ndarray],
    *,
    colors: Mapping[str, str] | None = None,
    xlabel: str = "",
    title: str = "",
) -> Figure:
    """A figure of :func:`plot_metric_distribution`, its height growing with the controllers."""
    fig, ax = plt.subplots(figsize=(8.0, 1.6 + 0.9 * len(values)))
    plot_metric_distribution(ax, values, colors=colors, xlabel=xlabel)
    ax.set_title(title)
    fig.tight_layout()
    return fig


# --- parameter sweeps (``utpp sweep``) ------------------------------------------------------


def plot_sweep_lines(
    ax: Axes,
    x: np.ndarray,
    lines: Mapping[str, Interval],
    *,
    colors: Mapping[str, str] | None = None,
    factor: float = 1.0,
    xticklabels: list[str] | None = None,
) -> Axes:
    """One line per controller over the swept values ``x`` with its confidence band.

    ``lines`` maps a label to an interval whose fields are arrays of the shape of ``x``;
    values are multiplied by ``factor`` (e.g. rad to deg). With ``xticklabels`` the values are
    categories placed at ``x``.
    """
    for i, (label, ci) in enumerate(lines.items()):
        color = (colors or {}).get(label, f"C{i % 10}")
        low, high = np.asarray(ci.low) * factor, np.asarray(ci.high) * factor
        ax.fill_between(x, low, high, color=color, alpha=0.25, lw=0)
        ax.plot(x, np.asarray(ci.mean) * factor, "o-", color=color, lw=1.4, ms=4, label=label)
    if xticklabels is not None:
        ax.set_xticks(x, xticklabels)
    ax.grid(True, alpha=0.3)
    return ax


def sweep_metric_figure(
    x: np.ndarray,
    panels: Mapping[str, Mapping[str, Mapping[str, Interval]]],
    *,
    metrics: Mapping[str, tuple[str, float]],
    xlabel: str,
    xticklabels: list[str] | None = None,
    colors: Mapping[str, str] | None = None,
    title: str = "",
) -> Figure:
    """Metrics against one swept parameter: a row of panels per metric, a column per
    combination of the other swept parameters.

    ``panels`` maps a column title (the other parameters' values, ``""`` if none) to metric
    -> label -> interval over ``x``; ``metrics`` maps a metric to ``(y label, factor)``. The
    panels of a row share their y axis.
    """
    cols, rows = len(panels), len(metrics)
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(max(6.5, 3.6 * cols), 3.2 * rows + 0.6),
        sharex=True,
        sharey="row",
        squeeze=False,
    )
    for c, (column, panel) in enumerate(panels.items()):
        for r, (metric, (ylabel, factor)) in enumerate(metrics.items()):
            ax = axes[r, c]
            plot_sweep_lines(
                ax, x, panel[metric], colors=colors, factor=factor, xticklabels=xticklabels
            )
            if c == 0:
                ax.set_ylabel(ylabel)
            if r == 0 and column:
                ax.set_title(column, fontsize=9)
            if r == rows - 1:
                ax.set_xlabel(xlabel)
    axes[0, 0].legend(loc="best", fontsize=8, title="line: mean; band: 95% CI", title_fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def sweep_heatmap_figure(
    mean: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    *,
    xticklabels: list[str],
    yticklabels: list[str],
    xlabel: str,
    ylabel: str,
    title: str = "",
    cbar_label: str = "",
) -> Figure:
    """A grid of paired differences ``mean[i, j]`` (rows: ``yticklabels``, columns:
    ``xticklabels``) with a diverging colormap centred at 0. Each cell is annotated with its
    value; cells whose interval ``[low, high]`` excludes 0 get a ``*`` and a black outline."""
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.patches import Rectangle

    mean, low, high = (np.asarray(a, dtype=np.float64) for a in (mean, low, high))
    rows, cols = mean.shape
    fig, ax = plt.subplots(figsize=(max(6.4, 2.6 + 1.3 * cols), max(4.6, 1.8 + 0.8 * rows)))
    span = float(np.max(np.abs(mean))) or 1.0
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span)
    image = ax.imshow(mean, cmap="RdBu_r", norm=norm, origin="lower", aspect="auto")
    significant = (low > 0.0) | (high < 0.0)
    for i in range(rows):
        for j in range(cols):
            strong = abs(mean[i, j]) > 0.6 * span
            ax.text(
                j,
                i,
                f"{mean[i, j]:+.3g}" + ("*" if significant[i, j] else ""),
                ha="center",
                va="center",
                fontsize=8,
                color="white" if strong else "black",
            )
            if significant[i, j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="k", lw=1.5))
    ax.set_xticks(np.arange(cols), xticklabels)
    ax.set_yticks(np.arange(rows), yticklabels)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9, wrap=True)
    fig.colorbar(image, ax=ax, label=cbar_label)
    fig.text(0.01, 0.01, "* and outline: 95% paired interval excludes 0", fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


# --- Pareto fronts (``utpp sweep --frontier``) ----------------------------------------------


def frontier_figure(
    table: Mapping[str, np.ndarray],
    metric_x: str,
    metric_y: str,
    labels: Sequence[str],
    *,
    matched: Sequence[float] = (),
    title: str = "",
) -> Figure:
    """Every (controller, cell) point of a ``frontier.csv`` table (:mod:`utpp.study.frontier`)
    with its 95% interval bars in both metrics; each controller's non-dominated front as a
    line through its front points (sorted by ``metric_x``); points dominated within their
    controller hollow. ``matched``: PP gains [s] of the matched-gain check, named in the x
    axis label. Angles are drawn in degrees."""
    deg = 180.0 / np.pi

    def scale(metric: str) -> tuple[float, str]:
        unit = METRIC_UNITS[metric]
        if unit.startswith("rad"):
            return deg, unit.replace("rad", "deg")
        return 1.0, unit

    sx, ux = scale(metric_x)
    sy, uy = scale(metric_y)
    fig, ax = plt.subplots(figsize=(7.4, 5.4))
    ctrl = np.asarray(table["controller"])
    own = np.asarray(table["dominated_in_controller"]) == "yes"
    for i, label in enumerate(labels):
        sel = ctrl == label
        if not np.any(sel):
            continue
        color = f"C{i % 10}"
        x = np.asarray(table[f"{metric_x}_mean"])[sel] * sx
        y = np.asarray(table[f"{metric_y}_mean"])[sel] * sy
        xerr = np.abs(
            np.vstack(
                [x - table[f"{metric_x}_low"][sel] * sx, table[f"{metric_x}_high"][sel] * sx - x]
            )
        )
        yerr = np.abs(
            np.vstack(
                [y - table[f"{metric_y}_low"][sel] * sy, table[f"{metric_y}_high"][sel] * sy - y]
            )
        )
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="none", ecolor=color, alpha=0.5, lw=0.8)
        dom = own[sel]
        ax.scatter(x[~dom], y[~dom], color=color, s=24, zorder=3, label=label)
        ax.scatter(x[dom], y[dom], facecolors="none", edgecolors=color, s=24, zorder=3)
        order = np.argsort(x[~dom])
        ax.plot(x[~dom][order], y[~dom][order], color=color, lw=1.2)
    note = ""
    if matched:
        note = "; matched PP gain K* = " + ", ".join(f"{g:.3g} s" for g in matched)
    ax.set_xlabel(f"{metric_x} [{ux}]{note}")
    ax.set_ylabel(f"{metric_y} [{uy}]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, title="line: front; hollow: dominated", title_fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


# --- OpenDRIVE lanes (``utpp plot-road``) ---------------------------------------------------


def road_lanes_figure(
    lanes: Sequence[SampledLane],
    labels: Sequence[str] | None = None,
    *,
    title: str = "",
    arrows: int = 6,
) -> Figure:
    """Sampled lane centre lines: the x-y plan view (equal aspect) with a start marker and
    ``arrows`` direction arrows per line, and the curvature [1/m] against the station s [m].
    The reference line (``lane_id`` ``"reference"``) is drawn in black, dashed. The figure is not
    registered with pyplot (no ``plt.close`` needed if it is not saved)."""
    labels = list(labels) if labels is not None else [f"lane {lane.lane_id}" for lane in lanes]
    fig = Figure(figsize=(12.0, 5.2))
    plan, curv = fig.subplots(1, 2, gridspec_kw={"width_ratios": (1.0, 1.15)})
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    others = 0
    for lane, label in zip(lanes, labels, strict=True):
        color = "k" if lane.lane_id == 0 else cycle[others % len(cycle)]
        others += lane.lane_id != 0
        width = 1.6 if lane.lane_id == 0 else 1.2
        plan.plot(lane.x, lane.y, color=color, lw=width, label=label)
        curv.plot(lane.s, lane.curvature, color=color, lw=width, label=label)
        if len(lane) > 1:
            # arrows along the line, pointing in the direction of increasing s
            at = np.unique(np.linspace(0, len(lane) - 1, arrows + 2).round().astype(int)[1:-1])
            nxt = np.minimum(at + 1, len(lane) - 1)
            prv = nxt - 1
            dx, dy = lane.x[nxt] - lane.x[prv], lane.y[nxt] - lane.y[prv]
            norm = np.hypot(dx, dy)
            norm[norm == 0.0] = 1.0
            plan.quiver(
                lane.x[at],
                lane.y[at],
                dx / norm,
                dy / norm,
                color=color,
                angles="xy",
                scale_units="inches",
                scale=5.0,
                width=0.005,
                pivot="mid",
                zorder=3,
            )
        plan.plot(lane.x[0], lane.y[0], "o", color=color, ms=6, mfc="white", mew=1.5, zorder=4)
    plan.plot([], [], "o", color="0.3", mfc="white", mew=1.5, label="start")
    plan.set_aspect("equal", adjustable="datalim")
    plan.set_xlabel("x [m]")
    plan.set_ylabel("y [m]")
    plan.set_title("plan view (arrows: direction of s)", fontsize=9)
    plan.legend(fontsize=7, loc="best")
    plan.grid(alpha=0.3)
    curv.axhline(0.0, color="0.6", lw=0.8)
    curv.set_xlabel("station s [m]")
    curv.set_ylabel("curvature [1/m]")
    curv.set_title("curvature of each centre line (> 0: turning left)", fontsize=9)
    curv.legend(fontsize=7, loc="best")
    curv.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


# --- manoeuvres with cusps (``utpp.sim.maneuver``) ----------------------------------------------

MANEUVER_COLORS = ("tab:blue", "m", "tab:orange", "tab:red", "tab:cyan")


def plot_maneuver(
    ax: Axes, results: Mapping[str, ManeuverResult], *, run: int = 0, arrows: int = 3
) -> Axes:
    """Plan view of a manoeuvre: its path (forward segments solid, reversing ones dashed,
    ``arrows`` arrows per segment in the direction of travel, cusps as black crosses) and
    run ``run``'s rear-axle track per result (colours of :data:`CASE_COLORS` for its labels),
    with the body heading at the end of each segment."""
    first = next(iter(results.values()))
    for j, seg in enumerate(first.segments):
        p = seg.points
        style = "-" if seg.direction > 0 else "--"
        what = "forward" if seg.direction > 0 else "reversing"
        shown = {ln.get_label() for ln in ax.get_lines()}
        label = f"path, {what}" if f"path, {what}" not in shown else None
        ax.plot(p[:, 0], p[:, 1], style, color=ROAD_COLOR, lw=2.5, alpha=0.7, label=label)
        at = np.unique(np.linspace(0, len(p) - 1, arrows + 2).round().astype(int)[1:-1])
        nxt = np.minimum(at + 1, len(p) - 1)
        d = p[nxt] - p[nxt - 1]
        d /= np.hypot(d[:, 0], d[:, 1])[:, None]
        ax.quiver(
            p[at, 0], p[at, 1], d[:, 0], d[:, 1], color=ROAD_COLOR, angles="xy",
            scale_units="inches", scale=4.0, width=0.006, pivot="mid", zorder=3,
        )  # fmt: skip
        if j > 0:
            ax.plot(*p[0], "kx", ms=9, mew=2, zorder=5, label="cusp" if j == 1 else None)
    for i, (label, result) in enumerate(results.items()):
        color = CASE_COLORS.get(label, MANEUVER_COLORS[i % len(MANEUVER_COLORS)])
        track = result.track(run)
        ax.plot(track["x"], track["y"], color=color, lw=1.2, label=label)
        for j in range(len(result.segments)):
            x, y, yaw = result.final_poses(j)[run]
            ax.quiver(
                x, y, np.cos(yaw), np.sin(yaw), color=color, angles="xy", scale_units="inches",
                scale=3.0, width=0.004, zorder=4,
            )  # fmt: skip
    ax.plot(*first.results[0].poses[run, 0, :2], "ko", ms=4, label="start")
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def maneuver_figure(
    results: Mapping[str, ManeuverResult], *, run: int = 0, title: str = ""
) -> Figure:
    """A manoeuvre: the plan view (:func:`plot_maneuver`), then run ``run``'s lateral offset
    [m] (left of the vehicle positive) and steering [deg] over time per result; the cusps of
    the first result's run are dotted vertical lines."""
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 10.0), height_ratios=(1.5, 1.0, 1.0))
    plot_maneuver(axes[0], results, run=run)
    first = next(iter(results.values()))
    for i, (label, result) in enumerate(results.items()):
        color = CASE_COLORS.get(label, MANEUVER_COLORS[i % len(MANEUVER_COLORS)])
        track = result.track(run)
        axes[1].plot(track["t"], track["lateral"], color=color, lw=1.0, label=label)
        axes[2].plot(track["t"], np.degrees(track["steer"]), color=color, lw=1.0, label=label)
    for ax, ylabel in zip(axes[1:], ("lateral offset [m]", STEER_LABEL), strict=True):
        for t in first.start_times[run, 1:]:
            ax.axvline(t, color="k", ls=":", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig
