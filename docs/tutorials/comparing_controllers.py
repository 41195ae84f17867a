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
# # Comparing controllers
#
# Is one controller better than another? On the paper's circle, with its noise model, this page
# compares pure pursuit (PP), UTPP and the field's trackers on common random numbers, reads a
# paired interval, then sweeps the look-ahead gain to draw the Pareto front of lateral error
# against steering rate. Small run counts keep it short: **300 runs** for the comparison and
# **100 runs per cell** for the sweep (the studies on the results pages use 1000 to 10^4).
# Result folders go into a temporary folder.

# %%
# %matplotlib inline
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.examples import EXAMPLES

folder = tempfile.TemporaryDirectory(
    prefix="utpp-tutorial-compare-"
)  # removed when the kernel ends
work = Path(folder.name)
circle = EXAMPLES / "paper_circle_utpp.toml"
config = utpp.load_config(circle)

# %% [markdown]
# ## `compare`: several controllers on the same random numbers
#
# A spec is a controller type, optionally with keys set (`utpp:ut.alpha=1` is UTPP with
# alpha = 1). Run k of every controller draws the same noise, so differences are taken run by
# run against the first spec. `utpp.write_comparison` writes what `utpp compare` writes: the
# per-run metrics, `summary.md` and three figures.

# %%
specs = "pp,utpp,utpp:ut.alpha=1,stanley,mc-pp:controller.samples=200"
comparison = utpp.compare(config, specs, runs=300)
text, files = utpp.write_comparison(work / "compare", comparison)
print(sorted(p.name for p in files))

# %%
labels = comparison.labels
rms = [1e3 * comparison[label].metrics.rms_lateral for label in labels]
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.boxplot(rms, showfliers=False)
ax.set_xticks(range(1, len(labels) + 1), labels, rotation=15)
ax.set_ylabel("per-run RMS |e| [mm]")
ax.set_title("paper circle, 300 runs per controller")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Reading a paired interval
#
# The boxes overlap widely: run-to-run spread is far larger than the differences between
# controllers. The paired difference removes the spread the controllers share (the same noise),
# so its interval is much narrower than the intervals of the two means. An interval that
# excludes 0 says the difference is significant at the 5% level; its width says how precisely it
# is known; its size against PP's mean says whether it matters.

# %%
reference = comparison.reference.metrics.rms_lateral
for label in labels[1:]:
    ours = comparison[label].metrics.rms_lateral
    d = utpp.paired_difference_ci(ours, reference)
    m = utpp.mean_ci(ours)
    side = "smaller" if d.high < 0 else "larger" if d.low > 0 else "not distinguishable"
    print(
        f"{label:30s} mean {1e3 * m.mean:6.1f} [{1e3 * m.low:6.1f}, {1e3 * m.high:6.1f}] mm;"
        f" minus pp {1e3 * d.mean:+6.2f} [{1e3 * d.low:+6.2f}, {1e3 * d.high:+6.2f}] mm: {side}"
    )

# %% [markdown]
# ## `sweep` and the Pareto front
#
# A smaller lateral error usually costs a busier steering. `utpp sweep` runs a comparison in
# every cell of a parameter grid (here the look-ahead gain K_d, for PP and UTPP, 100 runs per
# cell); `--frontier rms_lateral,rms_steer_rate` marks the rows no other row beats on both
# metrics and, as the gain is swept with `pp` and `utpp`, finds PP's gain with UTPP's steering
# rate and the paired lateral difference there (`frontier_check.csv`).

# %%
subprocess.run(
    [
        sys.executable, "-m", "utpp.cli", "sweep", str(circle),
        "--param", "controller.lookahead_gain=0.6,0.8,1,1.3,1.8",
        "--controllers", "pp,utpp", "--runs", "100", "--workers", "1",
        "--frontier", "rms_lateral,rms_steer_rate", "--out", str(work / "front"),
    ],
    check=True,
)  # fmt: skip
with open(work / "front" / "frontier.csv", newline="") as f:
    rows = list(csv.DictReader(f))

# %%
fig, ax = plt.subplots(figsize=(7, 4.5))
for controller, marker in (("pp", "o"), ("utpp", "s")):
    mine = [r for r in rows if r["controller"] == controller]
    x = np.array([float(r["rms_steer_rate_mean"]) for r in mine])
    y = 1e3 * np.array([float(r["rms_lateral_mean"]) for r in mine])
    ax.plot(np.degrees(x), y, marker=marker, label=controller)
    for r, xi, yi in zip(mine, x, y, strict=True):
        ax.annotate(
            f"K_d={float(r['controller.lookahead_gain']):g}", (np.degrees(xi), yi), fontsize=7
        )
front = [r for r in rows if r["dominated"] == "no"]
ax.scatter(
    [np.degrees(float(r["rms_steer_rate_mean"])) for r in front],
    [1e3 * float(r["rms_lateral_mean"]) for r in front],
    s=160, facecolors="none", edgecolors="k", label="Pareto front (not dominated)",
)  # fmt: skip
ax.set_xlabel("RMS steering rate [deg/s]")
ax.set_ylabel("RMS lateral offset [mm]")
ax.legend()
fig.tight_layout()
plt.show()

with open(work / "front" / "frontier_check.csv", newline="") as f:
    check = next(csv.DictReader(f))
mm = {k: 1e3 * float(check[f"lateral_{k}"]) for k in ("difference", "low", "high")}
print(
    f"PP at K_d = {float(check['matched_pp_gain']):.3f} s steers as fast as UTPP at"
    f" K_d = {check['utpp_gain']} s; UTPP - PP lateral: {mm['difference']:+.2f}"
    f" [{mm['low']:+.2f}, {mm['high']:+.2f}] mm ({check['verdict']})"
)

# %% [markdown]
# At the same gain UTPP tracks a little worse than PP but steers more smoothly; compared at the
# same steering rate, the question becomes whether UTPP's point lies below PP's curve. The
# check answers it with a paired interval on fresh runs (the last line above): a controller
# that is worse at one setting of a knob can be better at equal cost. The full version of
# this question over 19 designed regimes, with 10^4 runs each, is [Regimes](../regimes.md).
