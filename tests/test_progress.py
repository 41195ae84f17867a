"""Progress bars (tqdm): shown on a terminal after 2 s, never otherwise or with --quiet."""

from __future__ import annotations

import io
import re

import pytest

from utpp.cli import main
from utpp.sim import progress
from utpp.sim.config import dump_config
from utpp.sim.progress import Progress, expect_runs, runs_done, set_quiet, tracker
from utpp.sim.scenarios import paper_config


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _not_quiet():
    set_quiet(False)
    yield
    set_quiet(False)


def test_the_bar_shows_count_rate_and_time_left():
    tty = Tty()
    bar = Progress("compare", 40, "runs", stream=tty, delay=0.0, interval=0.0)
    bar.update(10)
    text = tty.getvalue()
    assert "compare" in text and "10/40" in text and "25%" in text
    assert "runs/s" in text and "<" in text  # the rate and the elapsed<left times
    bar.close()
    tty = Tty()
    with Progress("study", None, stream=tty, delay=0.0, interval=0.0) as open_ended:
        open_ended.add(7)
    assert "7runs" in tty.getvalue().replace(" ", "")  # no total: the count and the rate


def test_quiet_before_the_delay_and_off_a_terminal():
    tty = Tty()
    bar = Progress("x", 10, stream=tty, delay=3600.0)
    bar.update(5)
    bar.close()
    assert tty.getvalue() == ""  # a short command prints nothing
    bar = Progress("x", 10, stream=tty, delay=3600.0)
    bar.expect(10)  # a grown total draws nothing before the delay either
    bar.update(20)
    bar.close()
    assert tty.getvalue() == ""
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
    assert [f"{k}/4" in text for k in range(1, 5)] == [True] * 4
    assert "cells/s" in text and text.endswith("\n")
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
    assert "\r" in tty.getvalue() and "2/2" in tty.getvalue() and "cells/s" in tty.getvalue()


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


def test_expect_runs_gives_the_innermost_run_tracker_its_total():
    tty = Tty()
    with tracker("study", None, stream=tty, delay=0.0, interval=0.0) as bar:
        expect_runs(30)
        assert bar.total == 30
        runs_done(10, 10)
        assert "10/30" in tty.getvalue()  # a total now: the fraction and the time left
        expect_runs(10)  # more work found on the way
        runs_done(20, 20)
        assert bar.total == 40 and bar.done == 30
        with tracker("cells", 3, "cells", stream=io.StringIO()) as cells:
            expect_runs(5)  # to the run tracker, not to the cells
        assert cells.total == 3 and bar.total == 45
    expect_runs(5)  # no tracker: nothing happens


def test_no_bar_when_stderr_is_a_file_outside_a_notebook():
    # tqdm.auto's class outside a notebook is tqdm.asyncio's, not tqdm.std's: that alone must
    # not count as a notebook, or every redirected command would write bars into its log
    import subprocess
    import sys

    script = (
        "from utpp.sim import progress\n"
        "assert not progress._notebook()\n"
        "bar = progress.Progress('simulate', 3, 'runs')\n"
        "bar.add(3)\n"
        "bar.close()\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""


def test_compile_notice_says_when_it_compiles_and_how_long(monkeypatch, capsys):
    import numba

    monkeypatch.setattr(progress, "COMPILE_NOTICE", True)
    with progress.compile_notice("a test function"):
        assert numba.njit(lambda x: x + 1)(1) == 2  # a new function: numba compiles it
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("utpp: compiling a test function: its first run only")
    assert re.fullmatch(r"utpp: compiled in \d+\.\d s", err[1]) and len(err) == 2
    compiled = numba.njit(lambda x: x + 2)
    compiled(1)
    with progress.compile_notice():
        compiled(1)  # compiled already: nothing to say
    progress.set_quiet(True)
    try:
        with progress.compile_notice():
            numba.njit(lambda x: x + 3)(1)
    finally:
        progress.set_quiet(False)
    assert capsys.readouterr().err == ""
