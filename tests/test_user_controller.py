"""A user's own controller (``[controller] type = "python"``) in the paused compiled loop.

The bar: a pure-pursuit clone written against the documented observation gives, in
``compare`` against the built-in ``pp`` on the paper's circle with its noise, the same
per-run metrics to 1e-9 relative (its speed is measured by ``bench/user_controller.py``).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import textwrap

import numpy as np
import pytest

from utpp.cli import main
from utpp.controllers.python import ControllerFailed
from utpp.errors import ConfigError
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.experiment import build_experiment
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate
from utpp.study.compare import compare

CLONE = """
import numpy as np


class PurePursuitClone:
    def __init__(self, config):
        self.gain = float(config["lookahead_gain"])
        self.scale = float(config.get("my_scale", 1.0))  # a key of its own

    def reset(self, runs, road, config):
        self.road = road
        self.wheelbase = float(config["vehicle"]["wheelbase"])
        self.runs = runs

    def steer(self, obs):
        assert obs.pose.shape == (self.runs, 3) and obs.covariance.shape == (self.runs, 3, 3)
        d = self.gain * obs.speed
        target = self.road.lookahead(obs.pose, d, obs.station)
        x, y = target.point[..., 0], target.point[..., 1]
        r2 = np.where(target.fallback, x * x + y * y, d * d)
        return self.scale * np.arctan(2.0 * self.wheelbase * y / r2)
"""

BAD = """
import numpy as np


class Bad:
    def __init__(self, config):
        self.how = config["how"]

    def reset(self, runs, road, config):
        self.runs = runs

    def steer(self, obs):
        out = np.zeros(self.runs)
        if obs.period == 3:
            if self.how == "raise":
                raise RuntimeError("boom")
            if self.how == "shape":
                return np.zeros(self.runs + 1)
            out[[1, 2]] = np.nan
        return out
"""


@pytest.fixture
def clone(tmp_path):
    path = tmp_path / "clone.py"
    path.write_text(CLONE)
    return path


def _fields(metrics):
    return {
        f.name: np.asarray(getattr(metrics, f.name), dtype=np.float64)
        for f in dataclasses.fields(metrics)
        if np.ndim(getattr(metrics, f.name)) == 1
    }


def test_a_pure_pursuit_clone_gives_the_built_in_metrics(clone):
    config = paper_config("circle", "utpp_with_noise")
    spec = f"python:controller.entry={clone}:PurePursuitClone"
    result = compare(config, f"pp,{spec}", runs=40)
    a, b = (_fields(r.metrics) for r in result.results)
    assert a.keys() == b.keys() and "rms_lateral" in a
    for name in a:
        np.testing.assert_array_equal(np.isfinite(a[name]), np.isfinite(b[name]), err_msg=name)
        ok = np.isfinite(a[name])
        np.testing.assert_allclose(b[name][ok], a[name][ok], rtol=1e-9, atol=0, err_msg=name)
    assert np.all(a["rms_lateral"] > 0)  # the noise moved every run


def test_runs_do_not_depend_on_the_batch(clone):
    config = apply_overrides(
        paper_config("circle", "utpp_with_noise"),
        {"controller.type": "python", "controller.entry": f"{clone}:PurePursuitClone"},
    )
    kw = build_experiment(config).simulate_kwargs()
    whole = simulate(**{**kw, "runs": 6, "steps": 60})
    part = simulate(**{**kw, "runs": 3, "first_run": 3, "steps": 60})
    assert whole.poses[3:].tobytes() == part.poses.tobytes()
    assert whole.steer[3:].tobytes() == part.steer.tobytes()


def test_an_experiment_file_names_the_file_relative_to_itself_with_keys_of_its_own(
    tmp_path, clone, monkeypatch
):
    exp = tmp_path / "sub" / "exp.toml"
    exp.parent.mkdir()
    exp.write_text(
        textwrap.dedent(
            """
            [road]
            type = "circle"
            center_x = 0.0
            center_y = 5.0
            radius = 5.0
            [controller]
            type = "python"
            entry = "../clone.py:PurePursuitClone"
            my_scale = 0.5
            [simulation]
            steps = 20
            runs = 2
            """
        )
    )
    monkeypatch.chdir(exp.parent)
    config = load_config(exp)
    assert config.controller["entry"] == f"{clone.resolve()}:PurePursuitClone"
    assert config.controller["my_scale"] == 0.5
    half = simulate(**build_experiment(config).simulate_kwargs())
    full = simulate(**build_experiment(apply_overrides(config, {"controller.my_scale": 1.0}))
                    .simulate_kwargs())  # fmt: skip
    assert half.steer[0, 0] == pytest.approx(0.5 * full.steer[0, 0], rel=1e-12)


def test_the_command_line_compares_it_with_the_built_ins(tmp_path, clone, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exp = tmp_path / "exp.toml"
    exp.write_text('[road]\ntype = "circle"\ncenter_y = 5.0\nradius = 5.0\n[simulation]\n'
                   "steps = 30\nruns = 3\n")  # fmt: skip
    out = tmp_path / "cmp"
    specs = "pp,python:controller.entry=clone.py:PurePursuitClone"
    assert main(["compare", str(exp), "--controllers", specs, "--out", str(out)]) == 0
    table = (out / "metrics.csv").read_text().splitlines()
    assert table[0].split(",")[0:2] == ["controller", "run"] or "controller" in table[0]
    assert sum("python:" in line for line in table[1:]) == 3
    page = tmp_path / "report.html"
    assert main(["report", str(out), "--out", str(page)]) == 0  # replays it, too
    assert "python:controller.entry" in page.read_text()


@pytest.mark.parametrize(
    ("how", "words"),
    [
        ("raise", ["Bad", "period 3", "RuntimeError: boom", "runs 0, 1, 2, 3"]),
        ("shape", ["Bad", "period 3", "shape (5,)", "expected (4,)"]),
        ("nan", ["Bad", "period 3", "nan", "runs 1, 2"]),
    ],
)
def test_bad_user_code_stops_with_the_controller_the_period_and_the_runs(
    tmp_path, monkeypatch, capsys, how, words
):
    (tmp_path / "bad.py").write_text(BAD)
    monkeypatch.chdir(tmp_path)
    exp = tmp_path / "exp.toml"
    exp.write_text('[road]\ntype = "circle"\ncenter_y = 5.0\nradius = 5.0\n[simulation]\n'
                   "steps = 10\nruns = 4\n")  # fmt: skip
    out = tmp_path / "cmp"
    specs = f"pp,python:controller.entry=bad.py:Bad;controller.how={how}"
    assert main(["compare", str(exp), "--controllers", specs, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for word in words:
        assert word in err
    assert not out.exists()  # nothing written half
    with pytest.raises(ControllerFailed, match="period 3"):
        config = apply_overrides(
            load_config(exp),
            {"controller.type": "python", "controller.entry": "bad.py:Bad", "controller.how": how},
        )
        simulate(**build_experiment(config).simulate_kwargs())


def test_a_package_module_entry_and_the_errors_of_a_bad_entry(tmp_path, monkeypatch, clone):
    pkg = tmp_path / "mypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "ctl.py").write_text(CLONE)
    monkeypatch.syspath_prepend(str(tmp_path))
    base = paper_config("circle", "utpp_with_noise", steps=10, runs=2)
    config = apply_overrides(
        base, {"controller.type": "python", "controller.entry": "mypkg.ctl:PurePursuitClone"}
    )
    assert config.controller["entry"] == "mypkg.ctl:PurePursuitClone"
    assert math.isfinite(float(simulate(**build_experiment(config).simulate_kwargs()).steer[0, 0]))
    for entry, words in (
        ("missing.py:X", "no such file"),
        ("nosuchpkg.mod:X", "cannot be imported"),
        (f"{clone}:Nope", "has no class 'Nope'"),
        ("no-colon", "must be 'FILE.py:Class'"),
    ):
        with pytest.raises(ConfigError, match=words):
            build_experiment(
                apply_overrides(base, {"controller.type": "python", "controller.entry": entry})
            )
    with pytest.raises(ConfigError, match="entry: required"):
        build_experiment(apply_overrides(base, {"controller.type": "python"}))


@pytest.mark.parametrize(
    "backend",
    [["--workers", "2"], ["--dask", "local", "--workers", "2"]],
    ids=["processes", "dask"],
)
def test_a_sweep_on_worker_processes_imports_the_file(tmp_path, monkeypatch, backend):
    assert main(["examples", "user_controller_pp_feedforward", "--out", str(tmp_path)]) == 0
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "sw"
    argv = ["sweep", "user_controller_pp_feedforward.toml", "--param",
            "controller.feedforward_gain=0.0,0.4", "--controllers", "python,pp", "--runs", "2",
            *backend, "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    with open(out / "sweep.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    # both cells of both controllers, each with its own steering: the gain reached the workers
    means = [r for r in rows if r["kind"] == "mean" and r["metric"] == "rms_steer"]
    assert {(r["controller"], r["controller.feedforward_gain"]) for r in means} == {
        (c, g) for c in ("python", "pp") for g in ("0.0", "0.4")
    }
    user = {r["controller.feedforward_gain"]: float(r["mean"]) for r in means
            if r["controller"] == "python"}  # fmt: skip
    assert user["0.0"] != user["0.4"]


def test_the_tracker_and_the_environment_refuse_a_python_controller(clone, tmp_path):
    from utpp.envs.core import EnvBatch, EnvOptions
    from utpp.sim.config import dump_config
    from utpp.sim.tracker import Tracker

    config = apply_overrides(
        paper_config("circle", "utpp_with_noise"),
        {"controller.type": "python", "controller.entry": f"{clone}:PurePursuitClone"},
    )
    path = tmp_path / "exp.toml"
    path.write_text(dump_config(config))
    with pytest.raises(ValueError, match="steers from Python"):
        Tracker.from_config(path)
    for kind in ("python", "mpc"):
        with pytest.raises(ConfigError, match="reference steering must be a compiled"):
            EnvBatch(apply_overrides(config, {"controller.type": kind}), EnvOptions(), 1)
