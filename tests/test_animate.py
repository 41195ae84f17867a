"""``utpp animate``: frames of the replay as a GIF (Pillow) or MP4 (ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from utpp.cli import main
from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.examples import EXAMPLES
from utpp.viz.animate import animate, frame_steps
from utpp.viz.report import ReportError

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """utpp simulate of the paper's circle, 2 runs of 60 steps (6 s)."""
    tmp = tmp_path_factory.mktemp("animate")
    config = apply_overrides(load_config(CIRCLE), {"simulation.runs": 2, "simulation.steps": 60})
    path = tmp / "circle.toml"
    path.write_text(dump_config(config), encoding="utf-8")
    out = tmp / "sim"
    assert main(["simulate", str(path), "--out", str(out), "--trajectories", "none"]) == 0
    return out


def _frames(path: Path) -> list[np.ndarray]:
    img = Image.open(path)
    frames = []
    for k in range(img.n_frames):
        img.seek(k)
        frames.append(np.asarray(img.convert("RGB")))
    return frames


def test_frame_steps():
    # real time: 20 fps of 0.1 s rows = half a row per frame, 6 s -> 121 frames
    steps = frame_steps(61, 0.1, 20.0, None, 1000)
    np.testing.assert_array_equal(steps, np.arange(121) // 2)
    # 4x: 2 rows per frame
    np.testing.assert_array_equal(frame_steps(61, 0.1, 20.0, 4.0, 1000), np.arange(0, 61, 2))
    # a frame budget: faster than real time, still from the first row to the last
    steps = frame_steps(2311, 0.1, 20.0, None, 200)
    assert steps[0] == 0 and steps[-1] == 2310 and len(steps) <= 201
    assert np.all(np.diff(steps) > 0)
    # slower: rows repeat, none is skipped
    steps = frame_steps(11, 0.1, 20.0, 0.5, 1000)
    assert set(steps) == set(range(11)) and len(steps) == 41
    # a row count that is not a whole number of frames still ends on the last row
    assert frame_steps(62, 0.1, 20.0, 4.0, 1000)[-2:].tolist() == [60, 61]


def test_gif_of_two_runs(folder, tmp_path):
    out = animate(folder, tmp_path / "circle.gif", runs="0,1", fps=10, max_frames=30)
    frames = _frames(out)
    assert len(frames) == len(frame_steps(61, 0.1, 10.0, None, 30)) == 31
    # the vehicle moves: the first and last frames differ, consecutive ones little
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert np.abs(first - last).max(axis=-1).astype(bool).sum() > 500
    # two panels side by side
    assert frames[0].shape[1] > 1.8 * frames[0].shape[0]


def test_follow_camera_and_cli(folder, tmp_path, capsys):
    out = tmp_path / "follow.gif"
    args = ["--follow", "--fps", "20", "--max-frames", "25"]
    code = main(["animate", str(folder), "--out", str(out), *args])
    assert code == 0 and f"wrote {out}" in capsys.readouterr().out
    frames = _frames(out)
    assert len(frames) >= 20


def test_bad_arguments(folder, tmp_path, monkeypatch):
    with pytest.raises(ReportError, match=r"must end in \.gif or \.mp4"):
        animate(folder, tmp_path / "a.avi")
    with pytest.raises(ReportError, match="--fps"):
        animate(folder, tmp_path / "a.gif", fps=0)
    with pytest.raises(ReportError, match="--runs"):
        animate(folder, tmp_path / "a.gif", runs="7")
    import matplotlib.animation as manim

    monkeypatch.setattr(manim.writers, "is_available", lambda name: False)
    with pytest.raises(ReportError, match="needs ffmpeg"):
        animate(folder, tmp_path / "a.mp4")
    assert not list(tmp_path.iterdir())
