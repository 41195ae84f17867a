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
# # Your own controller
#
# A controller written in Python runs in the compiled closed loop like the built-in ones, on
# the same random numbers: `[controller] type = "python"` with `entry = "FILE.py:Class"`
# (see [Trackers and your own controller](../trackers.md)). The class has three methods:
#
# ```python
# class Mine:
#     def __init__(self, config): ...           # the [controller] table, its own keys too
#     def reset(self, runs, road, config): ...  # the road and the whole experiment
#     def steer(self, obs): ...                 # -> (runs,) steering [rad], left positive
# ```
#
# The loop pauses once per period for *all* runs, so `steer` works on arrays: `obs.pose`
# (runs, 3) is the pose the controller sees, `obs.covariance` (runs, 3, 3) its covariance,
# `obs.speed`, `obs.station` (the road station of each pose) and more. This page writes a pure
# pursuit whose look-ahead grows with the pose's lateral uncertainty, checks that with that
# growth set to zero it reproduces the built-in `pp`, and compares it with PP and UTPP on the
# paper's circle with **200 runs per controller**. Files go into a temporary folder.

# %%
# %matplotlib inline
import tempfile
import tomllib
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.examples import EXAMPLES

folder = tempfile.TemporaryDirectory(
    prefix="utpp-tutorial-controller-"
)  # removed when the kernel ends
work = Path(folder.name)
(work / "mine.py").write_text(
    '''
import numpy as np


class SigmaLookahead:
    """Pure pursuit with look-ahead d = K_d v + c sigma_lateral [m]."""

    def __init__(self, config):
        self.gain = float(config["lookahead_gain"])             # K_d [s], the key pp reads
        self.growth = float(config.get("sigma_lookahead", 0.0))  # c [-], a key of its own

    def reset(self, runs, road, config):
        self.road = road
        self.wheelbase = float(config["vehicle"]["wheelbase"])

    def steer(self, obs):
        # the pose's standard deviation across the road, from its covariance
        heading = self.road.heading_at(obs.pose[:, :2], obs.station)
        normal = np.column_stack([-np.sin(heading), np.cos(heading)])
        var = np.einsum("ni,nij,nj->n", normal, obs.covariance[:, :2, :2], normal)
        d = self.gain * obs.speed + self.growth * np.sqrt(var)
        target = self.road.lookahead(obs.pose, d, obs.station)  # in the vehicle frame
        x, y = target.point[:, 0], target.point[:, 1]
        r2 = np.where(target.fallback, x * x + y * y, d * d)
        return np.arctan(self.wheelbase * 2.0 * y / r2)         # the arc through the point
''',
    encoding="utf-8",
)

# %% [markdown]
# ## The experiment
#
# The paper's circle from the bundled file, with the `[controller]` table replaced: the entry
# is relative to `base_dir`, the folder an experiment file would be in.

# %%
with open(EXAMPLES / "paper_circle_utpp.toml", "rb") as f:
    raw = tomllib.load(f)
raw["controller"] = {
    "type": "python",
    "entry": "mine.py:SigmaLookahead",
    "lookahead_gain": 1.0,
    "sigma_lookahead": 0.0,
}
config = utpp.parse_config(raw, base_dir=work)

# %% [markdown]
# ## First, a check: with c = 0 it is pure pursuit
#
# With no growth the class is the pure-pursuit law, so on common random numbers its per-run
# metrics should equal the built-in `pp`'s to rounding. A controller of your own deserves such
# a check against something known before any comparison.

# %%
check = utpp.compare(config, ["pp", "python"], runs=50)
a, b = check["pp"].metrics.rms_lateral, check["python"].metrics.rms_lateral
print(f"largest relative difference of per-run RMS |e| against pp: {np.max(np.abs(a - b) / a):.1e}")

# %% [markdown]
# ## Then, the comparison
#
# Specs set keys of the file (`python:controller.sigma_lookahead=3`); the first spec is the
# reference of the paired differences.

# %%
specs = ["pp", "utpp", "python:controller.sigma_lookahead=1", "python:controller.sigma_lookahead=3"]
comparison = utpp.compare(config, specs, runs=200)
for label in comparison.labels[1:]:
    d = utpp.paired_difference_ci(
        comparison[label].metrics.rms_lateral, comparison.reference.metrics.rms_lateral
    )
    r = utpp.paired_difference_ci(
        comparison[label].metrics.rms_steer_rate, comparison.reference.metrics.rms_steer_rate
    )
    e_mm = [1e3 * v for v in (d.mean, d.low, d.high)]
    rate = [np.degrees(v) for v in (r.mean, r.low, r.high)]
    print(
        f"{label:36s} - pp: RMS |e| {e_mm[0]:+6.2f} [{e_mm[1]:+6.2f}, {e_mm[2]:+6.2f}] mm,"
        f" RMS steering rate {rate[0]:+6.2f} [{rate[1]:+6.2f}, {rate[2]:+6.2f}] deg/s"
    )

# %%
fig, ax = plt.subplots(figsize=(8, 4))
for label in comparison.labels:
    result = comparison[label]
    ax.plot(result.time, 1e3 * result.abs_lateral.mean, label=label)
ax.set_xlabel("t [s]")
ax.set_ylabel("mean |e| over 200 runs [mm]")
ax.set_title("the paper's circle: your controller against PP and UTPP")
ax.legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# A longer look-ahead is a smoother, lazier pure pursuit: the paired intervals above say what it
# costs in offset and what it buys in steering rate, as in
# [comparing controllers](comparing_controllers.py), where the question is asked at equal
# steering rate. On the command line the same comparison is
# `utpp compare FILE --controllers pp,utpp,python:controller.sigma_lookahead=3`.
# An exception in `steer`, a wrong shape, NaN or inf stops the run with the controller, the
# period and the runs named, and nothing is written.
