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
# # A dynamic vehicle
#
# The paper's vehicle is a kinematic bicycle at walking pace: no tyre slip, the steering on
# the wheels the instant it is commanded. `[vehicle] model = "st"` is CommonRoad's single
# track with linear tyres and load transfer (`parameters = "bmw_320i"`, CommonRoad's vehicle
# 2), and the bundled `commonroad_st_curves` example puts it on the curved OpenDRIVE lane with
# a steering actuator that lags (0.1 s dead time, 0.1 s time constant) and a speed that
# follows its command within acceleration and braking limits. This page runs PP, UTPP and
# Stanley on it at **25 m/s** (the example's slow-down in tight curves turned off: a
# `regulated_min_radius` of 0), **10 runs per controller** on common random numbers, and looks
# at where the rear axle drifts: the side slip, the difference between the direction the rear
# axle travels and its yaw, which the kinematic models do not have.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.config import apply_overrides
from utpp.sim.examples import EXAMPLES

config = utpp.load_config(EXAMPLES / "commonroad_st_curves.toml")
config = apply_overrides(
    config, {"vehicle.speed": 25.0, "vehicle.regulated_min_radius": 0.0, "simulation.steps": 460}
)
comparison = utpp.compare(config, ["pp", "utpp", "stanley"], runs=10)
for label in comparison.labels:
    m = comparison[label].metrics
    print(
        f"{label:8s} RMS |e| {1e3 * np.mean(m.rms_lateral):6.1f} mm, max |e| "
        f"{1e3 * np.mean(m.max_lateral):6.1f} mm, RMS steering rate "
        f"{np.degrees(np.mean(m.rms_steer_rate)):5.2f} deg/s"
    )

# %% [markdown]
# Stanley runs here as its basic law (Thrun et al. 2006): the cross-track term at the front
# axle, without the yaw-rate damping and the steering-delay compensation that Hoffmann et al.
# (2007) add for speed, so its row says what the basic law does with tyre slip and a lagging
# actuator. The paired intervals against PP (the first controller) say whether a difference
# is more than the runs' spread:

# %%
for label in comparison.labels[1:]:
    d = utpp.paired_difference_ci(
        comparison[label].metrics.rms_lateral, comparison.reference.metrics.rms_lateral
    )
    mm = [1e3 * v for v in (d.mean, d.low, d.high)]
    print(f"{label:8s} - pp, RMS |e|: {mm[0]:+6.1f} [{mm[1]:+6.1f}, {mm[2]:+6.1f}] mm")

# %% [markdown]
# ## The lateral offset along the lane
#
# The mean |e(t)| of each controller with its 95% band, over the rows every run reached:

# %%
fig, ax = plt.subplots(figsize=(8, 3.5))
for label in comparison.labels:
    r = comparison[label]
    ax.fill_between(r.time, 1e3 * r.abs_lateral.low, 1e3 * r.abs_lateral.high, alpha=0.25)
    ax.plot(r.time, 1e3 * r.abs_lateral.mean, label=label)
ax.set_xlabel("t [s]")
ax.set_ylabel("mean |e| [mm]")
ax.set_title("single track (st), BMW 320i, 25 m/s, curves.xodr lane -1")
ax.grid(alpha=0.3)
ax.legend()
plt.show()

# %% [markdown]
# ## The rear axle's side slip
#
# On one run of UTPP, with its trajectory kept: the direction of travel of the rear axle,
# from consecutive rows, against its yaw. In a steady turn of radius R the linear single-track
# model slips by about `-v^2 / (mu C_S g R)` (`tests/test_commonroad_models.py` checks it on a
# circle within 5 %); here the lane's curvature changes along the way, and so does the slip.

# %%
one = apply_overrides(config, {"simulation.runs": 1})
result = utpp.run_config(one)
poses = result.poses[0]
ok = np.isfinite(poses[:, 0])
x, y, yaw = poses[ok, 0], poses[ok, 1], poses[ok, 2]
travel = np.arctan2(np.diff(y), np.diff(x))
slip = np.angle(np.exp(1j * (travel - 0.5 * (yaw[1:] + yaw[:-1]))))
fig, ax = plt.subplots(figsize=(8, 3))
ax.plot(result.time[ok][1:], np.degrees(slip))
ax.set_xlabel("t [s]")
ax.set_ylabel("slip of the rear axle [deg]")
ax.grid(alpha=0.3)
plt.show()
print(f"largest |slip|: {np.degrees(np.max(np.abs(slip))):.2f} deg")

# %% [markdown]
# The dynamic models, their parameters and the actuators are described in the README
# ("Vehicles as they are"); `std`, the drift model with Pacejka tyres and wheel speeds, is for
# the friction limit (`[vehicle.overrides] mu = 0.5` for a wet road) and costs far more per
# step than `st`, since its wheel-spin mode forces short integration sub-steps.
