# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The paper in ten minutes
#
# The paper proposes UTPP: pure pursuit (PP) whose steering is the unscented-transform average
# of PP's steering over sigma points of the pose's uncertainty. It compares the two on a
# straight road and on a circle of radius 5 m (section 3.1: start (0, 0.5) m, look-ahead gain
# K_d = 1 s, speed 1 m/s, wheelbase 1 m, period 0.1 s, 300 steps, pose uncertainty
# sigma = (0 m, 0.1 m, 10 deg)), by looking at single noisy runs. Here both roads are run from
# the bundled experiment files with **200 Monte Carlo runs per controller** (`utpp reproduce`
# and `utpp study` use 1000; 200 keeps this page under a minute), on common random numbers:
# run k of PP and run k of UTPP draw the same noise, so their difference is measured run by run.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.examples import EXAMPLES

RUNS = 200
print("utpp", utpp.__version__)

# %% [markdown]
# ## The experiment files
#
# `utpp examples paper_circle_utpp --out DIR` writes the same file for editing; here it is
# read where the package keeps it. `load_config` checks every key (a bad value is refused
# with a one-line error naming it): see the [experiment-file reference](../reference/schema.md).

# %%
configs = {
    "straight": utpp.load_config(EXAMPLES / "paper_straight_utpp.toml"),
    "circle": utpp.load_config(EXAMPLES / "paper_circle_utpp.toml"),
}
print(configs["circle"].controller["type"], dict(configs["circle"].uncertainty_vehicle))

# %% [markdown]
# ## PP against UTPP on common random numbers
#
# `utpp.compare` runs each controller spec (here `pp` and `utpp`; `utpp:ut.alpha=1` would set a
# key) on the same random numbers, the first one being the reference.

# %%
comparisons = {name: utpp.compare(config, "pp,utpp", runs=RUNS) for name, config in configs.items()}

# %% [markdown]
# ## The paper's figures: one noisy run of each

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for ax, (name, comparison) in zip(axes, comparisons.items(), strict=True):
    paths = np.concatenate([comparison[label].paths[0] for label in ("pp", "utpp")])
    low, high = paths.min(axis=0) - 0.5, paths.max(axis=0) + 0.5
    outline = comparison["pp"].road.outline((low[0], high[0], low[1], high[1]))
    ax.plot(outline[:, 0], outline[:, 1], "k--", lw=1, label="road")
    for label in ("pp", "utpp"):
        path = comparison[label].paths[0]
        ax.plot(path[:, 0], path[:, 1], lw=1, label=f"{label}, run 0")
    ax.set_title(f"{name} road")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if name == "circle":
        ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Beyond one run: the mean offset over time, with 95% bands

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
for ax, (name, comparison) in zip(axes, comparisons.items(), strict=True):
    for label in ("pp", "utpp"):
        result = comparison[label]
        band = result.abs_lateral
        ax.plot(result.time, band.mean, label=label)
        ax.fill_between(result.time, band.low, band.high, alpha=0.3)
    ax.set_title(f"{name}: mean |lateral offset| over {RUNS} runs")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [m]")
    ax.legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# ## What the paired intervals say
#
# For each road: the mean RMS lateral offset of each controller with its 95% Student-t
# interval (`utpp.mean_ci`), and the paired difference UTPP - PP with its 95% paired
# t-interval (`utpp.paired_difference_ci`). A difference whose interval excludes 0 is a
# difference at the 5% level; one whose interval holds 0 is not evidence either way at this
# number of runs.


# %%
def verdict(diff: utpp.Interval) -> str:
    return "excludes 0" if diff.low > 0 or diff.high < 0 else "holds 0"


print(f"{'road':8s} {'metric':22s} {'PP':>8s} {'UTPP':>8s}   UTPP - PP [95% paired]")
for name, comparison in comparisons.items():
    for metric, unit, scale in (
        ("rms_lateral", "mm", 1e3),
        ("rms_steer_rate", "deg/s", 180 / np.pi),
    ):
        pp = getattr(comparison["pp"].metrics, metric)
        ut = getattr(comparison["utpp"].metrics, metric)
        d = utpp.paired_difference_ci(ut, pp)
        print(
            f"{name:8s} {metric + ' [' + unit + ']':22s} {scale * utpp.mean_ci(pp).mean:8.2f}"
            f" {scale * utpp.mean_ci(ut).mean:8.2f}   {scale * d.mean:+.2f}"
            f" [{scale * d.low:+.2f}, {scale * d.high:+.2f}] {verdict(d)}"
        )

# %% [markdown]
# Read the intervals, not the single runs: with the paper's parameters UTPP's RMS lateral
# offset is *larger* than PP's on both roads (by a few millimetres, a few percent of PP's, and
# the paired intervals exclude 0), while its RMS steering rate is clearly *smaller*: what UTPP
# buys here is a smoother command, not a closer track. With alpha = 0.001 the sigma points sit
# within a hair of the mean pose, so UTPP's steering is PP's plus a second-order correction.
# The full study with 1000 runs, more metrics and an uncertainty sweep is on the
# [UTPP against PP](../results.md) page (written by `utpp study --out docs`); the
# uncertainty-aware baselines are on [Baselines](../baselines.md) and where using the
# uncertainty does pay on [Regimes](../regimes.md).
