"""Result folders are portable: they keep the road file they ran on, name it relative to
themselves with its SHA-256, and report, animate and re-run wherever they are moved."""

import json
import shutil
import tomllib

import pytest

from utpp.cli import main
from utpp.sim.config import ConfigError, load_config, parse_config
from utpp.sim.examples import write_example
from utpp.sim.inputs import FolderInputs, file_sha256


def _inputs(tmp_path, name="curves_utpp", runs=3, steps=60):
    """An example written to ``tmp_path/inputs``, shortened; returns its experiment file."""
    folder = tmp_path / "inputs"
    path = write_example(name, folder)[0]
    text = path.read_text()
    for key, value in (("runs", runs), ("steps", steps)):
        lines = text.splitlines()
        i = next(i for i, line in enumerate(lines) if line.startswith(f"{key} ="))
        lines[i] = f"{key} = {value}"
        text = "\n".join(lines) + "\n"
    path.write_text(text)
    return path


def _no_machine_path(folder, *paths):
    """No file of ``folder`` holds any of ``paths`` (as text)."""
    needles = {str(p).encode() for p in paths} | {str(p.resolve()).encode() for p in paths}
    for f in folder.rglob("*"):
        if f.is_file():
            data = f.read_bytes()
            assert not any(n in data for n in needles), f"{f} holds a path of the machine"


def _move(folder, tmp_path):
    """Move a result folder elsewhere and delete the inputs it was made from."""
    target = tmp_path / "elsewhere" / folder.name
    target.parent.mkdir()
    shutil.move(folder, target)
    shutil.rmtree(tmp_path / "inputs")
    return target


def test_compare_folder_moved_without_its_inputs_still_reports_and_animates(tmp_path):
    exp = _inputs(tmp_path)
    out = tmp_path / "inputs" / "results"
    assert main(["compare", str(exp), "--controllers", "pp,utpp", "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "road").iterdir()) == ["curves.xodr"]
    for stem in ("pp", "utpp"):
        road = tomllib.loads((out / f"config_{stem}.toml").read_text())["road"]
        assert road["file"] == "road/curves.xodr"
        assert road["sha256"] == file_sha256(exp.parent / "maps/opendrive/esmini/curves.xodr")
    _no_machine_path(out, tmp_path)
    moved = _move(out, tmp_path)
    assert main(["report", str(moved), "--quiet"]) == 0
    assert (moved / "report.html").stat().st_size > 10_000
    gif = tmp_path / "run.gif"
    assert main(["animate", str(moved), "--out", str(gif), "--max-frames", "5", "--quiet"]) == 0
    assert gif.stat().st_size > 0


def test_a_user_controller_file_travels_with_its_result_folders(tmp_path):
    # its [controller] entry names a copy in controller/, relative to the folder's files
    exp = _inputs(tmp_path, "user_controller_pp_feedforward", runs=2, steps=30)
    sim, cmp = tmp_path / "inputs" / "sim", tmp_path / "inputs" / "cmp"
    assert main(["simulate", str(exp), "--out", str(sim), "--quiet"]) == 0
    assert main(["compare", str(exp), "--controllers", "python,pp", "--out", str(cmp)]) == 0
    for config in (sim / "config.toml", cmp / "config_python.toml"):
        entry = tomllib.loads(config.read_text())["controller"]["entry"]
        assert entry == "controller/pp_feedforward.py:PurePursuitFeedForward"
    assert (sim / "controller" / "pp_feedforward.py").read_bytes() == (
        exp.parent / "pp_feedforward.py"
    ).read_bytes()
    _no_machine_path(sim, tmp_path)
    _no_machine_path(cmp, tmp_path)
    moved = _move(cmp, tmp_path)
    assert main(["report", str(moved), "--quiet"]) == 0


def test_simulate_folder_reruns_from_its_new_place_with_the_same_metrics(tmp_path):
    exp = _inputs(tmp_path)
    out = tmp_path / "inputs" / "results"
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["road"]["file"] == "road/curves.xodr"
    _no_machine_path(out, tmp_path)
    moved = _move(out, tmp_path)
    again = tmp_path / "again"
    assert main(["simulate", str(moved / "config.toml"), "--out", str(again), "--quiet"]) == 0
    assert (again / "metrics.csv").read_bytes() == (moved / "metrics.csv").read_bytes()
    assert (again / "config.toml").read_text() == (moved / "config.toml").read_text()
    assert main(["report", str(moved), "--quiet"]) == 0


def test_maneuver_folder_keeps_its_waypoint_file(tmp_path):
    exp = _inputs(tmp_path, "parallel_parking", runs=2, steps=40)
    out = tmp_path / "inputs" / "results"
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 0
    assert (out / "road" / "parallel_parking.csv").read_bytes() == (
        exp.parent / "parallel_parking.csv"
    ).read_bytes()
    _no_machine_path(out, tmp_path)
    moved = _move(out, tmp_path)
    again = tmp_path / "again"
    assert main(["simulate", str(moved / "config.toml"), "--out", str(again), "--quiet"]) == 0
    assert (again / "metrics.csv").read_bytes() == (moved / "metrics.csv").read_bytes()


def test_sweep_and_reproduce_folders_hold_no_path_of_the_machine(tmp_path):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "inputs" / "sweep"
    args = ["sweep", str(exp), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--controllers", "pp,utpp", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(args) == 0
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["config"]["road"]["file"] == "road/curves.xodr"
    assert (out / "road" / "curves.xodr").is_file()
    _no_machine_path(out, tmp_path)
    paper = tmp_path / "paper"
    assert main(["reproduce", "--runs", "2", "--steps", "5", "--out", str(paper), "--quiet"]) == 0
    _no_machine_path(paper, tmp_path)


def test_a_changed_map_is_refused_on_rerun_and_report(tmp_path, capsys):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "results"
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 0
    copy = out / "road" / "curves.xodr"
    copy.write_bytes(copy.read_bytes() + b"<!-- edited -->\n")
    capsys.readouterr()
    assert main(["simulate", str(out / "config.toml"), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "[road] sha256 = " in err and "changed" in err
    assert main(["report", str(out), "--quiet"]) == 2
    assert "[road] sha256" in capsys.readouterr().err


def test_a_changed_map_is_refused_on_resume(tmp_path, capsys):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "sweep"
    args = ["sweep", str(exp), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--controllers", "pp,utpp", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(args) == 0
    assert main([*args, "--resume"]) == 0  # the same map: nothing to run
    assert "(0 run, 2 resumed)" in capsys.readouterr().out
    xodr = exp.parent / "maps/opendrive/esmini/curves.xodr"
    xodr.write_bytes(xodr.read_bytes() + b"<!-- edited -->\n")
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "sha256" in err and "changed" in err


def test_a_missing_road_copy_is_rebuilt_on_resume(tmp_path, capsys):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "sweep"
    args = ["sweep", str(exp), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--controllers", "pp", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(args) == 0
    shutil.rmtree(out / "road")
    assert main([*args, "--resume"]) == 0
    xodr = exp.parent / "maps/opendrive/esmini/curves.xodr"
    assert (out / "road" / "curves.xodr").read_bytes() == xodr.read_bytes()


def test_sha256_key_is_checked(tmp_path):
    exp = _inputs(tmp_path)
    raw = tomllib.loads(exp.read_text())
    raw["road"]["sha256"] = "F" * 64
    with pytest.raises(ConfigError, match=r"\[road\] sha256 = 'F+': must be 64 lowercase hex"):
        parse_config(raw, base_dir=exp.parent)
    raw["road"]["sha256"] = "0" * 64
    with pytest.raises(ConfigError, match=r"\[road\] sha256 = '0+': file = .* has sha256 '"):
        parse_config(raw, base_dir=exp.parent)
    raw["road"]["sha256"] = file_sha256(exp.parent / raw["road"]["file"])
    assert parse_config(raw, base_dir=exp.parent).road["sha256"] == raw["road"]["sha256"]
    raw["road"] = {"type": "circle", "sha256": "0" * 64}
    with pytest.raises(ConfigError, match=r"\[road\] sha256: unknown key"):
        parse_config(raw)


def test_two_road_files_of_one_name_get_two_copies(tmp_path):
    a, b = tmp_path / "a" / "road.csv", tmp_path / "b" / "road.csv"
    for path, y in ((a, 0.0), (b, 1.0)):
        path.parent.mkdir()
        path.write_text(f"x,y\n0,{y}\n10,{y}\n20,{y}\n")
    inputs = FolderInputs()
    names = [
        inputs.portable(load_config(_waypoints(tmp_path, path)))["road"]["file"]
        for path in (a, b, a)
    ]
    assert names[0] == "road/road.csv" and names[2] == names[0]
    assert names[1] == f"road/{file_sha256(b)[:12]}_road.csv"
    stage = tmp_path / "stage"
    stage.mkdir()
    copies = inputs.write(stage)
    assert sorted(p.read_bytes() for p in copies) == sorted([a.read_bytes(), b.read_bytes()])


def _waypoints(tmp_path, csv):
    path = tmp_path / f"{csv.parent.name}.toml"
    path.write_text(f'[road]\ntype = "waypoints"\nfile = "{csv.as_posix()}"\n')
    return path


def test_a_folder_without_its_road_copy_is_refused_naming_it(tmp_path, capsys):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "results"
    assert main(["compare", str(exp), "--controllers", "pp,utpp", "--out", str(out)]) == 0
    shutil.rmtree(out / "road")
    capsys.readouterr()
    assert main(["report", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1
    assert "config_pp.toml: [road] file = 'road/curves.xodr': no such file" in err


def test_a_sweep_written_before_portable_folders_still_resumes(tmp_path, capsys):
    exp = _inputs(tmp_path, runs=2, steps=30)
    out = tmp_path / "sweep"
    args = ["sweep", str(exp), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--controllers", "pp", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(args) == 0
    manifest = json.loads((out / "sweep.json").read_text())
    road = manifest["config"]["road"]
    del road["sha256"]  # as an older utpp wrote it: the absolute path it read
    road["file"] = str((exp.parent / "maps/opendrive/esmini/curves.xodr").resolve())
    (out / "sweep.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    assert "(0 run, 2 resumed)" in capsys.readouterr().out
    road["file"] = "/elsewhere/curves.xodr"
    (out / "sweep.json").write_text(json.dumps(manifest))
    assert main([*args, "--resume"]) == 2
    assert "road.file differs" in capsys.readouterr().err
