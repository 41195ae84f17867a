"""Hostile input at the command line: paths that are not regular files, sizes that would
exhaust the memory, values beyond what a field can hold, output folders that belong to
something else. Each is refused with one line ``utpp: error: ...`` naming the field, the value
and what was expected, exit code 2, and nothing written.

Each test failed on the code before its fix (a traceback, a hang, a wrong message, or a
folder overwritten)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from utpp.cli import main
from utpp.sim.examples import MAPS

CURVES = MAPS / "opendrive" / "esmini" / "curves.xodr"
QUICK = "[simulation]\nruns = 2\nsteps = 5\n"


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    """The message of the one line ``utpp: error: ...`` on stderr."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("utpp: error: "), repr(err)
    return err[len("utpp: error: ") : -1]


def experiment(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# -- 1. paths that are not regular files ---------------------------------------------------


def _fifo(tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("suffix", [".xml", ".osm", ".xodr"])
def test_roads_of_a_folder_says_it_is_a_folder(tmp_path, capsys, suffix):
    folder = tmp_path / f"d{suffix}"
    folder.mkdir()
    args = ["roads", str(folder)] + (["--origin", "1,2"] if suffix == ".osm" else [])
    assert main(args) == 2
    assert one_line_error(capsys) == f"{folder}: a folder, not a regular file"


@pytest.mark.parametrize("suffix", [".xml", ".xodr"])
def test_roads_of_a_fifo_or_a_device_is_refused_without_reading_it(tmp_path, capsys, suffix):
    fifo = _fifo(tmp_path, f"f{suffix}")  # reading it would wait for a writer forever
    assert main(["roads", str(fifo)]) == 2
    assert one_line_error(capsys) == f"{fifo}: a named pipe (FIFO), not a regular file"
    zero = tmp_path / f"zero{suffix}"
    zero.symlink_to("/dev/zero")  # reading it would never end
    assert main(["roads", str(zero)]) == 2
    assert one_line_error(capsys) == f"{zero}: a character device, not a regular file"


def test_roads_of_a_missing_file_and_a_dangling_link(tmp_path, capsys):
    missing = tmp_path / "missing.xml"
    assert main(["roads", str(missing)]) == 2
    assert one_line_error(capsys) == f"{missing}: no such file"
    link = tmp_path / "link.xodr"
    link.symlink_to(tmp_path / "gone.xodr")
    assert main(["roads", str(link)]) == 2
    assert one_line_error(capsys) == (
        f"{link}: a symbolic link to a missing file ({tmp_path / 'gone.xodr'})"
    )


def test_plot_road_of_a_folder(tmp_path, capsys):
    folder = tmp_path / "d.xodr"
    folder.mkdir()
    assert main(["plot-road", str(folder), "--road", "1", "--out", str(tmp_path / "r.png")]) == 2
    assert one_line_error(capsys) == f"{folder}: a folder, not a regular file"


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_a_road_file_that_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, capsys, kind):
    if kind == "folder":
        (tmp_path / "m.xodr").mkdir()
        what = "a folder"
    elif kind == "fifo":
        _fifo(tmp_path, "m.xodr")
        what = "a named pipe (FIFO)"
    else:
        (tmp_path / "m.xodr").symlink_to("/dev/zero")
        what = "a character device"
    cfg = experiment(tmp_path, f'[road]\ntype = "opendrive"\nfile = "m.xodr"\n{QUICK}')
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert one_line_error(capsys) == (
        f"[road] file = 'm.xodr': {what}, not a regular file ({(tmp_path / 'm.xodr').resolve()})"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_an_experiment_file_that_is_not_a_regular_file_is_not_read(tmp_path, capsys, kind):
    if kind == "fifo":
        cfg, what = _fifo(tmp_path, "exp.toml"), "a named pipe (FIFO)"
    else:
        cfg, what = tmp_path / "exp.toml", "a character device"
        cfg.symlink_to("/dev/zero")  # read_bytes() would fill the memory
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert one_line_error(capsys) == f"{cfg}: cannot read ({what}, not a regular file)"
