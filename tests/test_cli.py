"""The command line end to end, in temporary folders."""

import csv
import json
import math
import tomllib

import numpy as np
import pytest

from utpp.cli import main
from utpp.sim.config import ConfigError, apply_overrides, load_config, parse_config
from utpp.sim.examples import EXAMPLES

EXAMPLE = EXAMPLES / "paper_circle_utpp.toml"


def write(tmp_path, text):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


def test_simulate_writes_every_output(tmp_path):
    cfg = write(
        tmp_path,
        EXAMPLE.read_text().replace("runs = 20", "runs = 3").replace("steps = 300", "steps = 40"),
    )
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "config.toml",
        "metrics.csv",
        "simulation.png",
        "summary.json",
        "trajectories.csv",
    ]
    with (out / "trajectories.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["run", "step", "t", "x", "y", "yaw", "steer", "lateral"]
    assert len(rows) == 3 * 41
    first = rows[0]
    assert float(first["x"]) == 0.0 and float(first["y"]) == 0.5 and float(first["t"]) == 0.0
    # the paper's circle start: lateral offset R - |p - C| = 5 - 4.5
    assert float(first["lateral"]) == pytest.approx(0.5)
    assert float(rows[41]["t"]) == 0.0 and rows[41]["run"] == "1"
    resolved = tomllib.loads((out / "config.toml").read_text())
    assert resolved["simulation"]["runs"] == 3 and resolved["ut"]["alpha"] == 0.001
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 0 and summary["runs"] == 3 and "version" in summary
    rms = summary["metrics"]["rms_lateral"]
    assert rms["ci95"][0] <= rms["mean"] <= rms["ci95"][1]
    with (out / "metrics.csv").open() as fh:
        metric_rows = list(csv.DictReader(fh))
    assert len(metric_rows) == 3
    lat = np.array([float(r["lateral"]) for r in rows[:41]])
    assert float(metric_rows[0]["rms_lateral"]) == pytest.approx(math.sqrt(np.mean(lat**2)))
    assert (out / "simulation.png").stat().st_size > 10_000


def test_resolved_config_reproduces_the_run(tmp_path):
    cfg = write(tmp_path, "[simulation]\nruns = 2\nsteps = 20\n[road]\ntype = 'line'\n")
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(cfg), "--out", str(a)]) == 0
    assert main(["simulate", str(a / "config.toml"), "--out", str(b)]) == 0
    assert (a / "trajectories.csv").read_text() == (b / "trajectories.csv").read_text()


@pytest.mark.parametrize("fmt,name", [("npz", "trajectories.npz"), ("none", None)])
def test_trajectory_formats(tmp_path, fmt, name):
    cfg = write(tmp_path, "[simulation]\nruns = 2\nsteps = 10\n")
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out), "--trajectories", fmt]) == 0
    files = {p.name for p in out.iterdir()}
    assert "trajectories.csv" not in files
    if name:
        data = np.load(out / name)
        assert data["poses"].shape == (2, 11, 3)


BAD = [
    ("[vehicle]\nspeed = -1.0\n", "[vehicle] speed"),
    ("[vehicle]\nsped = 1.0\n", "[vehicle] sped"),
    ("[road]\ntype = 'spiral'\n", "[road] type"),
    ("[road]\nslope = 1.0\nheading_deg = 3.0\n", "[road]"),
    ("[road]\ntype = 'circle'\nradius = 0.0\n", "[road] radius"),
    ("[controller]\ntype = 'fuzzy'\n", "[controller] type"),
    ("[ut]\nalpha = 0.0\n", "[ut] alpha"),
    ("[uncertainty.vehicle]\nsigma_y = -0.1\n", "[uncertainty.vehicle] sigma_y"),
    ("[uncertainty.sensor]\nsigma_y = 0.1\n", "[uncertainty.sensor]"),
    ("[noise]\nlateral_limit = 0.0\n", "[noise] lateral_limit"),
    ("[noise]\nenabled = 1\n", "[noise] enabled"),
    ("[simulation]\nsteps = 0\n", "[simulation] steps"),
    ("[simulation]\nruns = 2.5\n", "[simulation] runs"),
    ("[simulation]\ndt = 'fast'\n", "[simulation] dt"),
    ("[vehicle]\nmax_steer_deg = 95.0\n", "[vehicle] max_steer_deg"),
    ("[controller]\nlookahead_gain = 0.0\n", "lookahead_gain"),
    ("[road]\ntype = 'circle'\nradius = 0.4\n", "[noise] lateral_limit"),
    ("[road\n", "not valid TOML"),
]


@pytest.mark.parametrize("text,key", BAD)
def test_bad_config_exit_2_names_key_writes_nothing(tmp_path, capsys, text, key):
    cfg = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert key in err and err.startswith("utpp: error:") and "\n" not in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.toml"]


def test_missing_config_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_line_as_point_and_heading():
    cfg = parse_config({"road": {"type": "line", "point_x": 1.0, "heading_deg": 90.0}})
    assert cfg.road == {"type": "line", "point_x": 1.0, "point_y": 0.0, "heading_deg": 90.0}


def test_overrides_are_validated():
    base = load_config(EXAMPLE)
    assert apply_overrides(base, {"ut.alpha": 1.0}).ut["alpha"] == 1.0
    with pytest.raises(ConfigError, match=r"\[ut\] alfa"):
        apply_overrides(base, {"ut.alfa": 1.0})


def test_reproduce_small(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["reproduce", "--out", str(out), "--runs", "3", "--steps", "30"]) == 0
    printed = capsys.readouterr().out
    assert "| straight | UTPP w/ noise |" in printed and "| circle | PP w/o noise |" in printed
    for name in (
        "straight.png",
        "circle.png",
        "metrics.md",
        "metrics.csv",
        "circle_utpp_with_noise.csv",
        "straight_pp_without_noise.toml",
    ):
        assert (out / name).stat().st_size > 0
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    for row in rows:
        lo, mean, hi = (float(row[f"rms_lateral_{k}"]) for k in ("ci_low", "mean", "ci_high"))
        assert lo <= mean <= hi
    # the noise-free case is deterministic: a zero-width interval
    det = [r for r in rows if r["case"] == "PP w/o noise"]
    assert all(r["rms_lateral_ci_low"] == r["rms_lateral_ci_high"] for r in det)


def test_reproduce_rejects_bad_runs(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "p"), "--runs", "1"]) == 2
    assert "--runs" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


def test_no_trajectories_keeps_only_the_figure_runs_and_writes_the_same_metrics(
    tmp_path, monkeypatch
):
    from utpp.study import experiments

    cfg = write(
        tmp_path,
        EXAMPLE.read_text().replace("runs = 20", "runs = 5").replace("steps = 300", "steps = 30"),
    )
    kept = []
    real = experiments.simulate

    def spy(*args, **kwargs):
        result = real(*args, **kwargs)
        kept.append((result.kept_runs, result.runs))
        return result

    monkeypatch.setattr(experiments, "simulate", spy)
    monkeypatch.setattr(experiments, "FIGURE_RUNS", 2)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(cfg), "--out", str(a), "--trajectories", "none"]) == 0
    assert main(["simulate", str(cfg), "--out", str(b), "--trajectories", "npz"]) == 0
    assert kept == [(2, 5), (5, 5)]
    for name in ("metrics.csv", "summary.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


class _ClosedPipe:
    """A standard output whose reader has gone (``utpp roads FILE | head``)."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    def fileno(self) -> int:
        raise ValueError("no file descriptor")


def test_a_closed_pipe_ends_the_command_quietly_with_141(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdout", _ClosedPipe())
    assert main(["examples"]) == 141  # 128 + SIGPIPE, no traceback
    assert capsys.readouterr().err == ""
