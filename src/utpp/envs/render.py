"""``rgb_array`` frames of an environment: road, vehicle, look-ahead point, sigma points.

Drawn with matplotlib's Agg canvas (no window, whatever the backend), in the colours of
:mod:`utpp.viz.plotting`. The look-ahead point is the one of the pose the controller sees (at
its look-ahead distance); for UTPP the look-ahead targets of the 7 sigma points of that pose
are drawn too (with the paper's alpha = 1e-3 they lie within millimetres of each other).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from utpp.envs import batch as kb
from utpp.envs.core import EnvBatch
from utpp.kernels import control as kc
from utpp.kernels import loop as kl
from utpp.kernels.codes import NO_LOOKAHEAD
from utpp.viz.plotting import ROAD_COLOR
from utpp.viz.report.replay import lookahead_targets

__all__ = ["render_frame"]

WINDOW = 6.0
"""Half side [m] of the square drawn around the vehicle, at least (grows with the
look-ahead distance)."""


def targets(core: EnvBatch, i: int) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Look-ahead point ``(2,)`` of environment ``i``'s observed pose, and those of its
    sigma points ``(7, 2)`` (UTPP only, else None), global frame [m], as the steering law
    computes them (:func:`utpp.viz.report.replay.lookahead_targets`). Empty for Stanley."""

    e = core.experiment
    if int(core.data.ctrl[kc.C_TYPE]) in NO_LOOKAHEAD:
        return np.empty(0), None
    s = core.sv[i]
    view = np.array([s[kl.S_CX], s[kl.S_CY], s[kl.S_CYAW]])
    # as the loop: PP (type 0) sees no covariance without a filter
    has_factor = bool(
        core.data.ctrl[kc.C_TYPE] != kc.ControlLaw.PP or core.data.noise[kl.N_UKF] != 0.0
    )
    _, points, _ = lookahead_targets(
        core.data.table, e.controller, view[None, :], np.array([s[kl.S_CS]]),
        e.vehicle.speed, core.factor[i][None], has_factor,
    )  # fmt: skip
    if int(core.data.ctrl[kc.C_TYPE]) != kc.ControlLaw.UTPP:
        return points[0, 0], None
    return points[0, 0], points[0]


def render_frame(core: EnvBatch, i: int, trail: NDArray[np.float64] | None) -> NDArray[np.uint8]:
    """One frame ``(480, 480, 3)`` uint8 of environment ``i``; ``trail`` ``(k, 6)`` holds the
    true and observed poses so far (drawn as paths)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    e = core.experiment
    pose = core.pose[i]
    s = core.sv[i]
    point, sigma = targets(core, i)
    half = WINDOW
    if point.size:
        half = max(WINDOW, 1.5 * math.hypot(point[0] - pose[0], point[1] - pose[1]))
    bounds = (pose[0] - half, pose[0] + half, pose[1] - half, pose[1] + half)
    fig = Figure(figsize=(4.8, 4.8), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    outline = e.road.outline(bounds)
    ax.plot(outline[:, 0], outline[:, 1], color=ROAD_COLOR, lw=2.5, alpha=0.6, label="road")
    if trail is not None and len(trail) > 1:
        ax.plot(trail[:, 0], trail[:, 1], color="tab:blue", lw=1.0, label="path")
        ax.plot(trail[:, 3], trail[:, 4], color="0.5", lw=0.6, ls=":", label="observed")
    length = e.vehicle.wheelbase
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    ax.plot([pose[0], pose[0] + length * c], [pose[1], pose[1] + length * sn], color="k", lw=3)
    ax.plot(pose[0], pose[1], "ko", ms=4, label="vehicle (rear axle)")
    ax.plot(s[kl.S_CX], s[kl.S_CY], "x", color="0.3", ms=6, label="observed pose")
    if point.size:
        ax.plot(point[0], point[1], "*", color="tab:red", ms=10, label="look-ahead point")
    if sigma is not None:
        ax.plot(sigma[:, 0], sigma[:, 1], ".", color="m", ms=5, label="sigma-point targets")
    ax.set_xlim(bounds[0], bounds[1])
    ax.set_ylim(bounds[2], bounds[3])
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=6)
    ax.set_title(
        f"step {int(core.extra[i, kb.X_STEP])}, t = {core.extra[i, kb.X_STEP] * e.dt:.1f} s, "
        f"e = {core.lateral[i]:+.3f} m, delta = {math.degrees(s[kl.S_APPLIED]):+.1f} deg",
        fontsize=8,
    )
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
