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
# # A real control loop: `Tracker` at 100 Hz
#
# `utpp.simulate` runs whole batches of closed loops; a vehicle runs one, a step at a time.
# `utpp.Tracker` is that step: one pose in, one steering angle out, with the road station,
# the previous command (for the rate limit) and the controller's state kept between calls. This
# is what a ROS 2 node or a CARLA client calls every cycle. Here the loop runs at 100 Hz on a
# curved OpenDRIVE lane (esmini's `curves.xodr`, lane -1, 5 m/s, 30 s of driving, 3 seeds of
# the localization noise per case), with a simulated localization that is noisy, slower than
# the loop (20 Hz) and late (300 ms), and the vehicle is a stand-in kinematic bicycle
# (`utpp.exact_arc_update`).

# %%
# %matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.examples import EXAMPLES

# the road and UTPP of the bundled experiment file; the loop's own period and limits
base = utpp.Tracker.from_config(EXAMPLES / "curves_utpp.toml")
road, controller = base.road, base.controller
SPEED, DT, WHEELBASE = 5.0, 0.01, 2.7  # [m/s], [s] (100 Hz), [m]
actuator = utpp.Actuator(max_steer=math.radians(35.0), max_steer_rate=math.radians(30.0))
print(type(controller).__name__, f"{road.length:.0f} m lane")

# %% [markdown]
# ## The localization
#
# A fix every 50 ms (20 Hz) with standard deviations 0.05 m, 0.05 m and 1 deg, delivered
# `DELAY` seconds after the instant it measures. Between fixes the controller holds the last
# one, or, better, dead-reckons it forward over its age with the steering commands it sent
# (the same kinematic model): that is the usual compensation of a known latency. The
# covariance handed to UTPP is the fix's, grown with its age.

# %%
SIGMA = np.array([0.05, 0.05, math.radians(1.0)])
FIX_EVERY, DELAY, SECONDS, SETTLED = (
    5,
    0.30,
    30.0,
    8.0,
)  # SETTLED: metrics from then on [s]  # loop periods per fix, [s], [s]
GROWTH = np.array([0.02, 0.02, math.radians(0.5)]) ** 2  # variance added per second of age


def drive(delay: float, compensate: bool, seed: int = 0) -> dict[str, np.ndarray]:
    """One closed loop; returns the time, the true lateral offset and the commands."""
    rng = np.random.default_rng(seed)
    tracker = utpp.Tracker(road, controller, speed=SPEED, dt=DT, actuator=actuator)
    lag = round(delay / DT)
    pose = np.array(base.start_pose, dtype=float)
    truth, commands, lateral = [pose], [], []
    fix, fix_step = pose.copy(), 0
    for k in range(round(SECONDS / DT)):
        measured_step = k - lag
        if measured_step >= 0 and measured_step % FIX_EVERY == 0:  # a fix arrives now
            fix = truth[measured_step] + SIGMA * rng.standard_normal(3)
            fix_step = measured_step
        estimate = fix.copy()
        if compensate:  # replay the commands sent since the measured instant
            for delta in commands[fix_step:k]:
                estimate = utpp.exact_arc_update(estimate, delta, SPEED, WHEELBASE, DT)
        age = (k - fix_step) * DT
        covariance = np.diag(SIGMA**2 + GROWTH * age)
        delta = tracker.steer(estimate, covariance=covariance)
        commands.append(delta)
        pose = utpp.exact_arc_update(pose, delta, SPEED, WHEELBASE, DT)
        truth.append(pose)
        lateral.append(float(road.lateral_offset(pose[:2])))
    return {
        "t": DT * np.arange(1, len(lateral) + 1),
        "e": np.array(lateral),
        "delta": np.array(commands),
    }


# %%
SEEDS = range(3)
cases = {
    "no delay": [drive(0.0, compensate=False, seed=s) for s in SEEDS],
    f"{1e3 * DELAY:.0f} ms delay": [drive(DELAY, compensate=False, seed=s) for s in SEEDS],
    f"{1e3 * DELAY:.0f} ms, dead-reckoned": [drive(DELAY, compensate=True, seed=s) for s in SEEDS],
}
for label, runs in cases.items():
    settled = [run["e"][run["t"] >= SETTLED] for run in runs]
    rms = [1e3 * np.sqrt(np.mean(e**2)) for e in settled]
    rate = [np.degrees(np.sqrt(np.mean((np.diff(run["delta"]) / DT) ** 2))) for run in runs]
    print(
        f"{label:22s} RMS |e| from {SETTLED:g} s {np.mean(rms):5.1f} mm"
        f" ({', '.join(f'{r:.1f}' for r in rms)}), steering rate {np.mean(rate):4.1f} deg/s"
    )

# %%
fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
for label, (run, *_) in cases.items():
    top.plot(run["t"], 1e3 * run["e"], lw=1, label=label)
    bottom.plot(run["t"], np.degrees(run["delta"]), lw=1, label=label)
top.axvline(SETTLED, color="k", lw=0.5)
top.set_ylabel("true lateral offset [mm]")
bottom.set_ylabel("steering [deg]")
bottom.set_xlabel("t [s]")
top.legend()
top.set_title("UTPP at 100 Hz on curves.xodr, 20 Hz localization (seed 0)")
fig.tight_layout()
plt.show()

# %% [markdown]
# The start offset (0.5 m) decays alike in all three cases; after it, the late fix without
# compensation steers from where the car was 300 ms (1.5 m) ago and its settled offset is
# larger, while replaying the commands sent since the fix wins back part of the difference
# (the rest is the noise the dead reckoning carries forward). Three seeds make a demonstration,
# not a measurement: for a claim, run many and compare them with a paired interval, as in
# [comparing controllers](comparing_controllers.py).
#
# `tracker.last_fallback` tells whether the look-ahead fell back to the nearest road point,
# `tracker.at_end` whether the vehicle is at the end of an open road, and `tracker.reset()`
# starts over. A pose, speed or covariance that is not finite or out of range raises a
# `ParameterError` naming it. The reference: [Tracker](../api/tracker.md).
