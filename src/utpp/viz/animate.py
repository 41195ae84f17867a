"""``utpp animate DIR --out FILE.gif|.mp4``: an animated replay of a result folder.

The replay of ``utpp report`` (:mod:`utpp.viz.report.replay`) as a matplotlib animation: one
panel per run, every controller's run side by side in it: the road (lane edges where known),
the path driven so far, the vehicle footprint with its front wheel at the steering angle, the
look-ahead point and, for UTPP, the 7 sigma points' look-ahead targets. A GIF is written
through Pillow, an MP4 through ffmpeg (when it is installed).

Frames: ``fps`` frames per second of animation, ``speed`` seconds of simulation per second of
animation; by default real time, or faster so that there are at most ``max_frames`` frames.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from utpp.sim.metrics import LANE_HALF_WIDTH
from utpp.sim.output import atomic_file
from utpp.sim.progress import Progress
from utpp.viz.report.page import COLORS, folder_replays
from utpp.viz.report.replay import ControllerReplay, ReportError, road_outline

if TYPE_CHECKING:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon

__all__ = ["animate", "frame_steps"]

FORMATS = (".gif", ".mp4")


def frame_steps(
    rows: int, dt: float, fps: float, speed: float | None, max_frames: int
) -> np.ndarray:
    """The simulation row shown in each frame: ``floor(k speed / (fps dt))`` for frames
    ``k = 0, 1, ...`` up to the last row (always included).

    Parameters
    ----------
    rows : int
        Rows of the longest run (steps + 1).
    dt : float
        Period [s].
    fps : float
        Frames per second of animation.
    speed : float, optional
        Simulated seconds per animation second; default ``max(1, duration fps /
        max_frames)`` (real time, or faster to stay within ``max_frames``).
    max_frames : int
        Frame budget of the default speed.
    """
    duration = (rows - 1) * dt
    if speed is None:
        speed = max(1.0, duration * fps / max_frames)
    per_frame = speed / (fps * dt)  # rows per frame
    count = math.floor((rows - 1) / per_frame) + 1
    steps = np.minimum(np.floor(np.arange(count) * per_frame + 1e-9).astype(np.int64), rows - 1)
    if steps[-1] != rows - 1:
        steps = np.append(steps, rows - 1)
    return steps


def _footprint(x: float, y: float, yaw: float, wheelbase: float) -> np.ndarray:
    """Corners [m] of the drawn footprint: 0.25 L overhangs, width 0.7 L (illustrative)."""
    u = np.array([-0.25, 1.25, 1.25, -0.25]) * wheelbase
    v = np.array([-0.35, -0.35, 0.35, 0.35]) * wheelbase
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack([x + c * u - s * v, y + s * u + c * v])


def animate(
    folder: str | Path,
    out: str | Path,
    *,
    runs: str | None = None,
    fps: float = 20.0,
    follow: bool = False,
    speed: float | None = None,
    max_frames: int = 200,
    window: float | None = None,
    dpi: int = 80,
) -> Path:
    """Write an animated replay of a ``simulate`` or ``compare`` folder.

    Parameters
    ----------
    folder : path
        The result folder.
    out : path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg).
    runs : str, optional
        Runs to show, one panel each (``"0,1"``; default run 0).
    fps : float
        Frames per second, in (0, 100].
    follow : bool
        Camera following the first controller's vehicle (a window of ``window`` metres)
        instead of the whole road.
    speed : float, optional
        Simulated seconds per second of animation (default: see :func:`frame_steps`).
    max_frames : int
        Frame budget of the default speed, >= 2.
    window : float, optional
        Width [m] of the followed view (default 30 wheelbases).
    dpi : int
        Resolution of the frames (dots per inch of a 6.4 x 4.8 inch panel).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ReportError
        Bad arguments, a sweep folder, an MP4 without ffmpeg, or a folder that does not
        reproduce.
    """
    import matplotlib.animation as manim
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ReportError(f"--out {out}: the file must end in .gif or .mp4, got {suffix!r}")
    if not (isinstance(fps, int | float) and math.isfinite(fps) and 0.0 < fps <= 100.0):
        raise ReportError(f"--fps {fps!r}: must be a number in (0, 100]")
    if speed is not None and not (math.isfinite(speed) and speed > 0.0):
        raise ReportError(f"--speed {speed!r}: must be a number > 0")
    if max_frames < 2:
        raise ReportError(f"max_frames = {max_frames!r}: must be >= 2")
    if suffix == ".mp4" and not manim.writers.is_available("ffmpeg"):
        raise ReportError(
            f"--out {out}: writing .mp4 needs ffmpeg, which is not on PATH; install it "
            "(e.g. apt-get install ffmpeg) or write a .gif"
        )
    replays, keep = folder_replays(folder, "0" if runs is None else runs)
    dt = float(replays[0].result.dt)
    rows = max(int(rp.result.row_counts[i]) for rp in replays for i in keep)
    steps = frame_steps(rows, dt, fps, speed, max_frames)

    panels = len(keep)
    fig = Figure(figsize=(6.4 * min(panels, 3), 4.8 * math.ceil(panels / 3)), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(math.ceil(panels / 3), min(panels, 3), squeeze=False).ravel()
    paths = np.concatenate([rp.result.poses[..., :2].reshape(-1, 2) for rp in replays])
    outline = road_outline(replays[0].road, band=LANE_HALF_WIDTH, near=paths)
    width = window if window is not None else 30.0 * replays[0].wheelbase
    artists = []
    for ax, i in zip(axes, keep, strict=False):
        ax.set_aspect("equal")
        center = outline.center
        if outline.closed:
            center = np.vstack([center, center[:1]])
        ax.plot(center[:, 0], center[:, 1], "--", color="0.35", lw=1.0, label="road")
        if outline.left is not None and outline.right is not None:
            for edge in (outline.left, outline.right):
                ax.plot(edge[:, 0], edge[:, 1], color="0.6", lw=1.0)
        per_run = []
        for c, rp in enumerate(replays):
            color = COLORS[c % len(COLORS)]
            n = int(rp.result.row_counts[i])
            xy = rp.result.poses[i, :n, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=color, lw=1.0, alpha=0.25)
            (trail,) = ax.plot([], [], color=color, lw=1.8, label=rp.label)
            (body,) = ax.fill([], [], color=color, alpha=0.3, ec=color)
            (wheel,) = ax.plot([], [], color=color, lw=3.0)
            (look,) = ax.plot([], [], "o", mfc="none", mec=color, ms=7)
            (sig,) = ax.plot([], [], ".", color=color, ms=4)
            per_run.append((rp, i, n, trail, body, wheel, look, sig))
        if not follow:
            lo = np.nanmin(np.vstack([center, paths]), axis=0)
            hi = np.nanmax(np.vstack([center, paths]), axis=0)
            pad = 0.05 * float(np.max(hi - lo)) + replays[0].wheelbase
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        run_no = replays[0].result.first_run + i
        title = ax.set_title(f"run {run_no}")
        artists.append((ax, per_run, title, run_no))
    axes[0].legend(loc="upper right", fontsize=8)
    for ax in axes[panels:]:
        ax.set_visible(False)
    fig.tight_layout()

    bar = Progress("animate", len(steps), "frames")

    def draw(frame: int) -> None:
        j_all = int(steps[frame])
        for ax, per_run, title, run_no in artists:
            title.set_text(f"run {run_no}, t = {j_all * dt:.1f} s")
            for rp, i, n, trail, body, wheel, look, sig in per_run:
                _draw_vehicle(rp, i, min(j_all, n - 1), trail, body, wheel, look, sig)
            if follow:
                rp, i, n = per_run[0][:3]
                j = min(j_all, n - 1)
                x, y = rp.result.poses[i, j, :2]
                ax.set_xlim(x - width / 2, x + width / 2)
                ax.set_ylim(y - 0.375 * width, y + 0.375 * width)
        bar.update(frame + 1)

    animation = manim.FuncAnimation(fig, draw, frames=len(steps), blit=False, repeat=False)
    rate: Any = fps  # matplotlib's stubs say int; both writers take a float rate
    writer = manim.PillowWriter(fps=rate) if suffix == ".gif" else manim.FFMpegWriter(fps=rate)
    with atomic_file(out) as tmp:
        animation.save(str(tmp), writer=writer, dpi=dpi)
    bar.close()
    return out


def _draw_vehicle(
    rp: ControllerReplay,
    i: int,
    j: int,
    trail: Line2D,
    body: Polygon,
    wheel: Line2D,
    look: Line2D,
    sig: Line2D,
) -> None:
    """Set one controller's artists to row ``j`` of run ``i``."""
    pose = rp.result.poses[i]
    trail.set_data(pose[: j + 1, 0], pose[: j + 1, 1])
    x, y, yaw = pose[j]
    body.set_xy(_footprint(x, y, yaw, rp.wheelbase))
    a = yaw + rp.result.steer[i, j]
    fx, fy, w = (
        x + rp.wheelbase * math.cos(yaw),
        y + rp.wheelbase * math.sin(yaw),
        0.2 * rp.wheelbase,
    )
    wheel.set_data(
        [fx - w * math.cos(a), fx + w * math.cos(a)], [fy - w * math.sin(a), fy + w * math.sin(a)]
    )
    target = rp.targets[i, j]
    look.set_data(target[:1, 0], target[:1, 1])
    if rp.kind == "utpp":
        sig.set_data(target[:, 0], target[:, 1])
