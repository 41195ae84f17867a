"""Progress lines: shown on a terminal after 2 s, never otherwise or with --quiet."""

from __future__ import annotations

import io

import pytest

from utpp.cli import main
from utpp.sim import progress
from utpp.sim.config import dump_config
from utpp.sim.progress import Progress, format_line, runs_done, set_quiet, tracker
from utpp.sim.scenarios import paper_config


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _not_quiet():
    set_quiet(False)
    yield
    set_quiet(False)


def test_format_line():
    line = format_line("compare", 10, 40, "runs", 5.0, width=8)
    assert line == "compare  [##------] 10/40 runs  2 runs/s  15 s left"
    assert format_line("", 40, 40, "cells", 80.0, width=4) == (
        "[####] 40/40 cells  0.5 cells/s  done in 1 min 20 s"
    )
    assert format_line("study", 7, None, "runs", 2.0) == "study  7 runs  3.5 runs/s  2 s"


def test_quiet_before_the_delay_and_off_a_terminal():
    tty = Tty()
    bar = Progress("x", 10, stream=tty, delay=3600.0)
    bar.update(5)
    bar.close()
    assert tty.getvalue() == ""  # a short command prints nothing
    plain = io.StringIO()
    bar = Progress("x", 10, stream=plain, delay=0.0, interval=0.0)
    bar.update(5)
    bar.close()
    assert plain.getvalue() == ""  # not a terminal


def test_draws_on_a_terminal_and_obeys_quiet():
    tty = Tty()
    bar = Progress("x", 4, "cells", stream=tty, delay=0.0, interval=0.0)
    for k in range(1, 5):
        bar.update(k)
    bar.close()
    text = tty.getvalue()
    assert text.count("\r") == 4 and "4/4 cells" in text and text.endswith("\n")
    set_quiet(True)
    tty = Tty()
    bar = Progress("x", 4, stream=tty, delay=0.0, interval=0.0, show=True)
    bar.update(2)
    bar.close()
    assert tty.getvalue() == ""


def test_tracker_counts_the_simulated_runs():
    from utpp.study.experiments import run_config

    config = paper_config("circle", "utpp_with_noise", steps=20, runs=37, seed=1)
    with tracker("t", 37, stream=io.StringIO()) as bar:
        run_config(config)
        assert bar.done == 37
        with tracker("cells", 3, "cells", stream=io.StringIO()) as cells:
            runs_done(5, 5)  # runs go to the innermost run tracker, not to cells
        assert cells.done == 0 and bar.done == 42
    assert progress._ACTIVE == []
    runs_done(3, 3)  # no tracker: nothing happens


def test_cli_quiet(tmp_path, monkeypatch):
    config = paper_config("circle", "utpp_with_noise", steps=20, runs=4, seed=1)
    path = tmp_path / "c.toml"
    path.write_text(dump_config(config), encoding="utf-8")
    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    args = ["sweep", str(path), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--controllers", "pp", "--runs", "2", "--workers", "1", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "s")]) == 0
    assert "\r" not in tty.getvalue()  # the sweep's bar (drawn at once on a terminal) is off
    assert main([*args[:-1], "--out", str(tmp_path / "s2")]) == 0
    assert "\r" in tty.getvalue() and "2/2 cells" in tty.getvalue()


def test_track_ends_itself_at_its_total_and_at_the_next_command():
    bar = progress.track("simulate", 10)
    runs_done(6, 10)
    assert bar in progress._ACTIVE and bar.done == 6
    runs_done(4, 10)
    assert bar not in progress._ACTIVE and bar.done == 10
    stale = progress.track("simulate", 10)  # a command that failed before its runs were done
    with tracker("outer", None, stream=io.StringIO()) as outer:
        progress.begin(quiet=False)
        assert stale not in progress._ACTIVE and outer in progress._ACTIVE
    assert progress._ACTIVE == []
