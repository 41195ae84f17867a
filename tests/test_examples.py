"""``utpp examples``: the bundled experiments, listed and written out with their files."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES, MAPS, example, examples, write_example

NAMES = sorted(p.stem for p in EXAMPLES.glob("*.toml"))
REQUIRED = {
    "paper_circle_utpp",
    "paper_straight_utpp",
    "curves_utpp",
    "commonroad_route_pp",
    "lanelet2_route_pp",
    "opendrive_route_pp",
    "parallel_parking",
}


def test_listing_names_every_bundled_experiment_with_its_first_comment(capsys):
    assert main(["examples"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == NAMES
    assert set(NAMES) >= REQUIRED
    for line, name in zip(lines, NAMES, strict=True):
        first = (EXAMPLES / f"{name}.toml").read_text().splitlines()[0]
        assert first.startswith("# ") and line.endswith(first[2:].strip())
        assert len(first) <= 100  # one line a terminal shows


@pytest.mark.parametrize("name", NAMES)
def test_every_example_written_out_loads_and_simulates(name, tmp_path, monkeypatch):
    out = tmp_path / "exp"
    assert main(["examples", name, "--out", str(out)]) == 0
    written = out / f"{name}.toml"
    raw = tomllib.loads(written.read_text())
    file = raw["road"].get("file")
    if file is not None:  # relative to the written file, inside the folder
        assert not Path(file).is_absolute() and (out / file).is_file()
        if file.startswith("maps/"):
            folder = (out / file).parent
            assert (folder / "LICENSE").is_file()
            assert (folder / "README.md").is_file() or (folder.parent / "README.md").is_file()
    # the same experiment as the bundled one, apart from where its file is
    assert written.read_text().replace(file or "", "") == (
        (EXAMPLES / f"{name}.toml").read_text().replace(_bundled_file(name) or "", "")
    )
    monkeypatch.chdir(tmp_path.parent)  # run from elsewhere: paths are relative to the file
    config = load_config(written)
    bundled = load_config(EXAMPLES / f"{name}.toml")
    assert {k: v for k, v in config.road.items() if k != "file"} == {
        k: v for k, v in bundled.road.items() if k != "file"
    }
    short = apply_overrides(config, {"simulation.runs": 1, "simulation.steps": 30})
    if config.road["type"] == "maneuver":
        from utpp.sim.maneuver import run_maneuver

        moves = run_maneuver(short)
        assert moves.runs == 1
    else:
        from utpp.study.experiments import run_config

        result = run_config(short)
        assert result.runs == 1 and np.isfinite(result.lateral[0, :2]).all()


def _bundled_file(name):
    return tomllib.loads((EXAMPLES / f"{name}.toml").read_text())["road"].get("file")


def test_written_map_files_are_the_bundled_bytes(tmp_path):
    written = write_example("curves_utpp", tmp_path)
    rel = sorted(p.relative_to(tmp_path).as_posix() for p in written)
    assert rel == [
        "curves_utpp.toml",
        "maps/opendrive/README.md",
        "maps/opendrive/esmini/LICENSE",
        "maps/opendrive/esmini/curves.xodr",
    ]
    for p in written[1:]:
        assert p.read_bytes() == (MAPS / p.relative_to(tmp_path / "maps")).read_bytes()


def test_examples_share_a_folder_and_rewriting_the_same_is_allowed(tmp_path, capsys):
    for name in ("curves_utpp", "parallel_parking", "curves_utpp"):
        assert main(["examples", name, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "parallel_parking.csv").is_file()
    assert tomllib.loads((tmp_path / "parallel_parking.toml").read_text())["road"]["file"] == (
        "parallel_parking.csv"
    )


def test_unknown_example_is_refused_listing_the_known(tmp_path, capsys):
    assert main(["examples", "nope", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "'nope'" in err and "curves_utpp" in err
    assert not (tmp_path / "x").exists()


def test_a_different_file_in_the_folder_is_not_overwritten(tmp_path, capsys):
    target = tmp_path / "maps" / "opendrive" / "esmini" / "curves.xodr"
    target.parent.mkdir(parents=True)
    target.write_text("my own map")
    assert main(["examples", "curves_utpp", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "maps/opendrive/esmini/curves.xodr" in err
    assert target.read_text() == "my own map"
    assert not (tmp_path / "curves_utpp.toml").exists()  # nothing written


def test_name_without_out_and_out_without_name_are_refused(tmp_path, capsys):
    assert main(["examples", "curves_utpp"]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["examples", "--out", str(tmp_path)]) == 2
    assert "NAME" in capsys.readouterr().err


def test_paper_straight_is_the_papers_setting():
    from utpp.sim.scenarios import paper_config

    ours = load_config(EXAMPLES / "paper_straight_utpp.toml")
    paper = paper_config("straight", "utpp_with_noise", steps=300, runs=20, seed=0)
    assert ours.to_dict() == paper.to_dict()


def test_example_lookup_accepts_the_file_name():
    assert example("curves_utpp.toml").name == "curves_utpp"
    assert [e.name for e in examples()] == NAMES
