"""``utpp sweep``: backends agree to the byte, resume, validation, outputs."""

import csv
import io
import json
import os

import pytest

import utpp.study.sweep as sweep_module
from utpp.cli import main
from utpp.sim.config import ConfigError, load_config
from utpp.sim.examples import EXAMPLES
from utpp.study.sweep import SweepInterrupted, parse_params, plan_sweep, run_sweep

EXAMPLE = EXAMPLES / "paper_circle_utpp.toml"
YAW = "uncertainty.vehicle.sigma_yaw_deg"
SY = "uncertainty.vehicle.sigma_y"
GRID = [f"{YAW}=1,10", f"{SY}=0.05,0.1"]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "exp.toml"
    path.write_text(EXAMPLE.read_text().replace("steps = 300", "steps = 20"))
    return path


def sweep_args(config, out, params=GRID, *extra):
    args = ["sweep", str(config), "--controllers", "pp,utpp", "--runs", "4", "--out", str(out)]
    for p in params:
        args += ["--param", p]
    return [*args, *extra]


@pytest.fixture(scope="module")
def reference(small, tmp_path_factory):
    """A 2x2 sweep run in-process: the bytes every other run must reproduce."""
    out = tmp_path_factory.mktemp("ref") / "sweep"
    assert main(sweep_args(small, out, GRID, "--workers", "1")) == 0
    return out


def test_outputs_of_a_two_parameter_sweep(reference):
    names = sorted(p.name for p in reference.iterdir())
    assert names == [
        "cells",
        f"heatmap_{YAW}_{SY}.png",
        f"metric_vs_{SY}.png",
        f"metric_vs_{YAW}.png",
        "sweep.csv",
        "sweep.json",
    ]
    assert sorted(p.name for p in (reference / "cells").iterdir()) == [
        f"cell_{i:04d}.csv" for i in range(4)
    ]
    with (reference / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert header[:3] == ["cell", YAW, SY]
    assert {"kind", "controller", "metric", "unit", "n", "mean", "low", "high"} <= set(header)
    assert [int(r["cell"]) for r in rows] == sorted(int(r["cell"]) for r in rows)
    # last parameter fastest
    cells = {int(r["cell"]): (r[YAW], r[SY]) for r in rows}
    assert cells == {0: ("1.0", "0.05"), 1: ("1.0", "0.1"), 2: ("10.0", "0.05"), 3: ("10.0", "0.1")}
    assert {r["kind"] for r in rows} == {"mean", "proportion", "difference"}
    diff = [r for r in rows if r["kind"] == "difference"]
    assert {(r["controller"], r["reference"]) for r in diff} == {("utpp", "pp")}
    for r in rows:
        assert float(r["low"]) <= float(r["mean"]) <= float(r["high"])
        assert int(r["n"]) == 4
    manifest = json.loads((reference / "sweep.json").read_text())
    assert manifest["params"] == [
        {"key": YAW, "values": [1, 10]},
        {"key": SY, "values": [0.05, 0.1]},
    ]
    assert manifest["controllers"] == ["pp", "utpp"]
    assert manifest["runs"] == 4
    assert manifest["cells"] == 4
    assert manifest["config"]["simulation"]["steps"] == 20


def test_cells_equal_compare_with_common_seed(small, reference):
    """Each cell is compare() of the overridden config with the base seed (CRN)."""
    from utpp.sim.config import apply_overrides
    from utpp.study.compare import compare, summary_table

    cfg = apply_overrides(load_config(small), {YAW: 10, SY: 0.05})
    table = summary_table(compare(cfg, "pp,utpp", runs=4))
    with (reference / "cells" / "cell_0002.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["mean"]) for r in rows] == [float(x) for x in table["mean"]]


@pytest.mark.parametrize(
    "backend",
    [["--workers", "2"], ["--dask", "local", "--workers", "2"]],
    ids=["processes", "dask"],
)
def test_backends_give_byte_identical_tables(small, reference, tmp_path, backend):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out, GRID, *backend)) == 0
    assert (out / "sweep.csv").read_bytes() == (reference / "sweep.csv").read_bytes()
    for i in range(4):
        name = f"cells/cell_{i:04d}.csv"
        assert (out / name).read_bytes() == (reference / name).read_bytes()


def test_resume_runs_only_the_missing_cell(small, reference, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out, GRID, "--workers", "1")) == 0
    (out / "cells" / "cell_0002.csv").unlink()
    (out / "sweep.csv").unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "cells").iterdir()}
    capsys.readouterr()
    assert main(sweep_args(small, out, GRID, "--workers", "1", "--resume")) == 0
    assert "(1 run, 3 resumed)" in capsys.readouterr().out
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cells").iterdir()}
    assert set(after) == {f"cell_{i:04d}.csv" for i in range(4)}
    assert all(after[name] == kept[name] for name in kept)
    assert (out / "sweep.csv").read_bytes() == (reference / "sweep.csv").read_bytes()


def test_interrupted_sweep_keeps_finished_cells(small, reference, tmp_path, monkeypatch):
    plan = plan_sweep(load_config(small), GRID, "pp,utpp", runs=4)
    real = sweep_module.run_cell
    calls = []

    def flaky(task):
        calls.append(task.index)
        if task.index == 2:
            raise KeyboardInterrupt
        return real(task)

    out = tmp_path / "sweep"
    monkeypatch.setattr(sweep_module, "run_cell", flaky)
    with pytest.raises(SweepInterrupted) as info:
        run_sweep(plan, out, workers=1, progress=False)
    assert info.value.keyboard and info.value.done == 2 and info.value.total == 4
    assert sorted(p.name for p in (out / "cells").iterdir()) == ["cell_0000.csv", "cell_0001.csv"]
    assert not (out / "sweep.csv").exists()
    monkeypatch.setattr(sweep_module, "run_cell", real)
    result = run_sweep(plan, out, workers=1, resume=True, progress=False, figures=False)
    assert result.ran == (2, 3) and result.resumed == (0, 1)
    assert (out / "sweep.csv").read_bytes() == (reference / "sweep.csv").read_bytes()


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda a: [*a[:-1], f"{SY}=0.05,0.2"], "params"),
        (lambda a: [x if x != "pp,utpp" else "utpp,pp" for x in a], "controllers"),
        (lambda a: [x if x != "4" else "5" for x in a], "runs"),
        (lambda a: [*a, "--seed", "7"], "simulation.seed"),
    ],
    ids=["params", "controllers", "runs", "config"],
)
def test_resume_refuses_a_different_command(small, reference, tmp_path, capsys, change, needle):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out, GRID, "--workers", "1")) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    args = [*change(sweep_args(small, out, GRID)), "--workers", "1", "--resume"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("utpp: error: --resume") and needle in err
    assert err.count("\n") == 1
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_new_sweep_into_an_existing_sweep_refuses(reference, small, capsys):
    before = (reference / "sweep.json").read_bytes()
    assert main(sweep_args(small, reference, GRID, "--workers", "1")) == 2
    assert "--resume" in capsys.readouterr().err
    assert (reference / "sweep.json").read_bytes() == before


def test_resume_without_manifest_refuses(small, tmp_path, capsys):
    out = tmp_path / "nothing"
    assert main(sweep_args(small, out, GRID, "--resume")) == 2
    assert "not found" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("param", "needle"),
    [
        ("uncertainty.vehicle.nope=1,2", "nope"),
        ("nosuch.section.key=1", "nosuch.section.key"),
        (SY, SY),
        (f"{SY}=", SY),
        (f"{SY}=0.1,,0.2", SY),
        (f"{SY}=0.1,-0.1", SY),
        (f"{SY}=0.1,0.1", SY),
        (f"{YAW}=abc", YAW),
        ("controller.type=pp,utpp", "controller.type"),
        ("noise.lateral_limit=0.5,6", "noise.lateral_limit"),
    ],
    ids=[
        "unknown-key",
        "unknown-section",
        "no-equals",
        "empty",
        "empty-item",
        "negative",
        "duplicate",
        "not-a-number",
        "reserved",
        "cross-field",
    ],
)
def test_bad_param_exits_2_naming_the_key(small, tmp_path, capsys, param, needle):
    out = tmp_path / "out"
    assert main(sweep_args(small, out, [param])) == 2
    err = capsys.readouterr().err
    assert err.startswith("utpp: error: ") and needle in err
    assert err.count("\n") == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_negative_value_names_key_and_value(small):
    with pytest.raises(ConfigError, match=r"sigma_y=-0\.1.*must be in \[0, "):
        plan_sweep(load_config(small), [f"{SY}=0.1,-0.1"], "pp,utpp", runs=4)


def test_spec_overriding_a_swept_key_is_refused(small):
    with pytest.raises(ConfigError, match=r"ut\.alpha.*also overridden"):
        plan_sweep(load_config(small), ["ut.alpha=0.1,1"], "pp,utpp:ut.alpha=1", runs=4)


def test_bad_workers_and_dask_address(small, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(sweep_args(small, out, GRID, "--workers", "0")) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(sweep_args(small, out, GRID, "--dask", "somewhere")) == 2
    assert "--dask" in capsys.readouterr().err
    assert not out.exists()


def test_parse_params_values_are_toml_scalars():
    (p,) = parse_params(["noise.enabled=true,false"])
    assert p.values == (True, False)
    (p,) = parse_params(["vehicle.model=paper,exact"])
    assert p.values == ("paper", "exact")
    (p,) = parse_params([f"{SY}=1,0.5"])
    assert p.values == (1, 0.5)


def test_one_parameter_has_no_heatmap_and_no_progress_text(small, tmp_path, capfd):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out, [f"{SY}=0.05,0.1,0.2"], "--workers", "1")) == 0
    captured = capfd.readouterr()
    assert captured.err == ""
    assert "\r" not in captured.out
    names = sorted(p.name for p in out.iterdir())
    assert names == ["cells", f"metric_vs_{SY}.png", "sweep.csv", "sweep.json"]
    assert not list(out.glob("heatmap_*"))


def test_progress_bar_on_a_terminal(small, tmp_path, monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    monkeypatch.setattr("sys.stderr", stream)
    plan = plan_sweep(load_config(small), [f"{SY}=0.05,0.1"], "pp", runs=4)
    run_sweep(plan, tmp_path / "sweep", workers=1, figures=False)
    text = stream.getvalue()
    assert "\r" in text and "2/2 [" in text and "cells/s" in text and text.endswith("\n")


def test_no_temporary_files_left(reference):
    leftovers = [p for p in reference.rglob("*") if p.name.startswith(".")]
    assert leftovers == []
    assert all(os.path.getsize(p) > 0 for p in reference.rglob("*") if p.is_file())
