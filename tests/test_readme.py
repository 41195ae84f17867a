"""The README's examples run as a user runs them: in an empty folder, after `utpp examples`."""

import re
import shlex
from pathlib import Path

from utpp.cli import main
from utpp.sim.examples import MAPS

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(kind):
    return re.findall(rf"```{kind}\n(.*?)```", README.read_text(), re.S)


def _commands():
    """Every `utpp ...` command of the README's shell blocks, split into words (comments,
    continuation lines and `&&` chains undone)."""
    out = []
    for block in _blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in " ".join(shlex.split(line, comments=True)).split(" && "):
                words = part.split()
                if words and words[0] == "utpp":
                    out.append(words[1:])
    return out


def _write_examples():
    """Run the README's `utpp examples NAME --out DIR` commands in the working directory."""
    ran = [c for c in _commands() if c[:1] == ["examples"] and "--out" in c]
    for args in ran:
        assert main(args) == 0, args
    return ran


def test_readme_python_example_runs(capsys):
    block = next(b for b in _blocks("python") if "result = simulate(" in b)  # the API example
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("(200, 301, 3)")
    assert 0.05 < float(out[1].split()[-1]) < 0.5


def test_readme_tracker_loop_runs(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # an empty folder, as after `pip install`
    _write_examples()
    loop = next(b for b in _blocks("python") if "Tracker.from_config" in b)
    capsys.readouterr()
    exec(compile(loop, "README.md", "exec"), {})
    station, small = capsys.readouterr().out.split()
    assert 450.0 < float(station) < 510.0 and small == "True"


def test_readme_commands_name_files_that_utpp_examples_writes(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    names = {c[1] for c in _write_examples()}
    assert {"curves_utpp", "paper_circle_utpp", "parallel_parking", "opendrive_route_pp"} <= names
    files = [
        w.replace("$MAPS", str(MAPS))
        for c in _commands()
        for w in c
        if re.fullmatch(r"(exp/|\$MAPS/)\S+\.(toml|xodr|xml|osm|csv)", w)
    ]
    assert len(files) >= 15
    missing = [f for f in files if not Path(f).is_file()]
    assert not missing
    assert not [c for c in _commands() if any(w.startswith(("examples/", "data/")) for w in c)]


def test_readme_road_commands_run_on_the_written_maps(monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    _write_examples()
    roads = [c for c in _commands() if c[0] == "roads" and "curves.xodr" in c[1]]
    assert len(roads) == 2
    for args in roads:
        assert main([w.replace("$MAPS", str(MAPS)) for w in args]) == 0
    assert "1," in capsys.readouterr().out
