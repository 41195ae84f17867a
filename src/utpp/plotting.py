"""Figures. The only module that imports matplotlib; functions take results and an ``ax``."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from utpp.roads.base import Road
from utpp.simulate import SimulationResult

__all__ = ["CASE_COLORS", "paper_figure", "plot_paths", "plot_steering", "simulation_figure"]

CASE_COLORS = {"PP w/o noise": "tab:red", "PP w/ noise": "tab:blue", "UTPP w/ noise": "m"}
ROAD_COLOR = "tab:green"


def _bounds(results: Mapping[str, SimulationResult], margin: float = 1.0) -> tuple[float, ...]:
    xy = np.concatenate([r.poses[..., :2].reshape(-1, 2) for r in results.values()])
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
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
    ax.set_xlabel("$x^G$ [m]")
    ax.set_ylabel("$y^G$ [m]")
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
    ax.set_xlabel("$x^G$ [m]" if over == "x" else "t [s]")
    ax.set_ylabel(r"$\delta$ [deg]")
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
    """Paths of up to ``max_runs`` runs over the road, and their steering over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 8.0))
    shown = min(result.runs, max_runs)
    alpha = 1.0 if shown == 1 else max(0.08, 1.0 / shown**0.5)
    outline = road.outline(_bounds({"": result}))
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
    top.set_xlabel("$x^G$ [m]")
    top.set_ylabel("$y^G$ [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    top.legend(loc="best", fontsize=8)
    top.set_title(f"{shown} of {result.runs} run(s)")
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel(r"$\delta$ [deg]")
    bottom.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str) -> None:
    """Save and close a figure."""
    fig.savefig(path, dpi=130)
    plt.close(fig)
