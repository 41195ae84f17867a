"""No silent wrong output: damaged sweep cells, bad ``--out``, bad config files, interrupts and
unreachable Dask schedulers each end in a correct result or in one line and a known exit code.
"""

import contextlib
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import utpp.sim.output as output
from utpp.cli import main
from utpp.sim.config import ConfigError, load_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.study.sweep import plan_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = EXAMPLES / "paper_circle_utpp.toml"
CURVES = MAPS / "opendrive" / "esmini" / "curves.xodr"
YAW = "uncertainty.vehicle.sigma_yaw_deg"
SY = "uncertainty.vehicle.sigma_y"
GRID = [f"{YAW}=1,10", f"{SY}=0.05,0.1"]
PYTHON = sys.executable
TIMEOUT = 120  # generous: a subprocess imports numpy, numba, matplotlib


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "exp.toml"
    text = EXAMPLE.read_text().replace("steps = 300", "steps = 20").replace("runs = 20", "runs = 4")
    path.write_text(text)
    return path


def sweep_args(config, out, *extra):
    args = ["sweep", str(config), "--controllers", "pp,utpp", "--runs", "4", "--out", str(out)]
    for p in GRID:
        args += ["--param", p]
    return [*args, "--workers", "1", *extra]


@pytest.fixture(scope="module")
def fresh(small, tmp_path_factory):
    """An uninterrupted 2x2 sweep: the bytes every resumed sweep must reproduce."""
    out = tmp_path_factory.mktemp("fresh") / "sweep"
    assert main(sweep_args(small, out)) == 0
    return out


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def one_line(text):
    assert text.endswith("\n") and text.count("\n") == 1, repr(text)
    return text[:-1]


# --- 1. sweep --resume verifies every cell it reuses ----------------------------------------


def cut_after_newline(data):
    """The last row removed with its line end: a file that ends cleanly, one row short."""
    body = data[:-2]  # drop the final \r\n
    return body[: body.rindex(b"\n") + 1]


def cut_mid_row(data):
    """The last row cut in the middle, without a line end."""
    return data[: data.rindex(b",", 0, len(data) - 5)]


def garbage_row(data):
    return data + b"garbage,1,2,3\r\n"


DAMAGE = {
    "cut-with-newline": cut_after_newline,
    "cut-without-newline": cut_mid_row,
    "garbage-row": garbage_row,
}


def test_cell_checksums_are_recorded(fresh):
    manifest = json.loads((fresh / "sweep.json").read_text())
    records = manifest["cell_checksums"]
    assert sorted(records) == [f"cell_{i:04d}.csv" for i in range(4)]
    for name, record in records.items():
        data = (fresh / "cells" / name).read_bytes()
        assert record["sha256"] == hashlib.sha256(data).hexdigest()
        assert record["rows"] == data.count(b"\r\n") - 1 > 0


@pytest.mark.parametrize("how", sorted(DAMAGE))
def test_resume_recomputes_a_damaged_cell(small, fresh, tmp_path, capsys, how):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out)) == 0
    cell = out / "cells" / "cell_0002.csv"
    cell.write_bytes(DAMAGE[how](cell.read_bytes()))
    assert cell.read_bytes() != (fresh / "cells" / "cell_0002.csv").read_bytes()
    capsys.readouterr()
    assert main(sweep_args(small, out, "--resume")) == 0
    captured = capsys.readouterr()
    assert one_line(captured.err) == (
        f"cell 2 ({YAW}=10.0, {SY}=0.05): damaged (checksum mismatch), recomputed"
    )
    assert "(1 run, 3 resumed)" in captured.out
    assert (out / "sweep.csv").read_bytes() == (fresh / "sweep.csv").read_bytes()
    assert cell.read_bytes() == (fresh / "cells" / "cell_0002.csv").read_bytes()


def test_resume_after_every_kind_of_damage_gives_the_fresh_bytes(small, fresh, tmp_path, capfd):
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out)) == 0
    for index, how in enumerate(sorted(DAMAGE)):
        cell = out / "cells" / f"cell_{index:04d}.csv"
        cell.write_bytes(DAMAGE[how](cell.read_bytes()))
    (out / "sweep.csv").write_bytes(b"stale")
    capfd.readouterr()
    plan = plan_sweep(load_config(small), GRID, "pp,utpp", runs=4)
    lines = []
    result = run_sweep(plan, out, workers=1, resume=True, progress=False, log=lines.append)
    assert result.damaged == (0, 1, 2) and result.ran == (0, 1, 2) and result.resumed == (3,)
    assert [re.sub(r" \(.*?\):", ":", line, count=1) for line in lines] == [
        f"cell {i}: damaged (checksum mismatch), recomputed" for i in range(3)
    ]
    assert capfd.readouterr().err == ""
    assert snapshot(out) == snapshot(fresh) | {
        Path("sweep.json"): (out / "sweep.json").read_bytes()
    }
    assert (out / "sweep.csv").read_bytes() == (fresh / "sweep.csv").read_bytes()


def test_a_cell_without_a_checksum_is_recomputed(small, fresh, tmp_path, capsys):
    """A crash between a cell file and its checksum (or a sweep of an older utpp)."""
    out = tmp_path / "sweep"
    assert main(sweep_args(small, out)) == 0
    manifest = json.loads((out / "sweep.json").read_text())
    del manifest["cell_checksums"]["cell_0001.csv"]
    (out / "sweep.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert main(sweep_args(small, out, "--resume")) == 0
    err = one_line(capsys.readouterr().err)
    assert err.startswith("cell 1 (") and "no checksum recorded in sweep.json" in err
    assert (out / "sweep.csv").read_bytes() == (fresh / "sweep.csv").read_bytes()
    manifest = json.loads((out / "sweep.json").read_text())
    assert "cell_0001.csv" in manifest["cell_checksums"]


def test_a_cell_file_is_replaced_atomically(small, tmp_path, monkeypatch):
    """A failing write leaves neither a cell file nor a temporary file behind."""
    out = tmp_path / "sweep"
    plan = plan_sweep(load_config(small), [f"{SY}=0.05"], "pp", runs=4)
    real = os.replace

    def failing(src, dst):
        if Path(dst).name.startswith("cell_"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(output.OutputError, match=r"cannot write cells/cell_0000\.csv: no space"):
        run_sweep(plan, out, workers=1, progress=False, figures=False)
    assert sorted(p.name for p in (out / "cells").iterdir()) == []
    assert sorted(p.name for p in out.iterdir()) == ["cells", "sweep.json"]


def test_resume_removes_stale_temporary_cells(small, fresh, tmp_path):
    out = tmp_path / "sweep"
    shutil.copytree(fresh, out)
    dead = dead_pid()
    stale = out / "cells" / f".cell_0003.{output._HOST}-{dead}-0a1b2c3d.tmp.csv"
    stale.write_bytes(b"cell,half")
    plan = plan_sweep(load_config(small), GRID, "pp,utpp", runs=4)
    result = run_sweep(plan, out, workers=1, resume=True, progress=False, figures=False)
    assert result.ran == () and not stale.exists()


# --- 2. an --out that cannot be written: one line, exit 2, for every writing command --------


def commands(config, out):
    return {
        "simulate": ["simulate", str(config), "--out", out],
        "compare": ["compare", str(config), "--controllers", "pp,utpp", "--out", out],
        "sweep": [
            *("sweep", str(config), "--param", f"{SY}=0.05,0.1", "--controllers", "pp"),
            *("--runs", "2", "--out", out),
        ],
        "study": ["study", "--runs", "2", "--sweep-runs", "2", "--out", out],
        "baselines": ["baselines", "--runs", "2", "--curve-runs", "2", "--out", out],
        "reproduce": ["reproduce", "--runs", "2", "--steps", "5", "--out", out],
        "plot-road": ["plot-road", str(CURVES), "--road", "1", "--out", out],
    }


COMMANDS = ["simulate", "compare", "sweep", "study", "baselines", "reproduce", "plot-road"]
LONG = "x" * 300


def bad_out(kind, command, tmp_path):
    """A bad --out of the given kind, and the start of the reason expected for it."""
    (tmp_path / "afile").write_text("not a folder")
    (tmp_path / "afolder").mkdir()
    suffix = ".png" if command == "plot-road" else ""
    if kind == "existing":
        if command == "plot-road":  # a figure file may be replaced, a folder may not
            return tmp_path / "afolder", "is a folder, not a file"
        return tmp_path / "afile", "exists and is not a folder"
    if kind == "under-a-file":
        return tmp_path / "afile" / f"sub{suffix}", f"{tmp_path / 'afile'} is a file, not a folder"
    if kind == "name-too-long":
        return tmp_path / f"{LONG}{suffix}", "name too long (30"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["existing", "under-a-file", "name-too-long"])
@pytest.mark.parametrize("command", COMMANDS)
def test_unwritable_out_is_one_line_and_exit_2(small, tmp_path, capsys, command, kind):
    out, reason = bad_out(kind, command, tmp_path)
    before = snapshot(tmp_path)
    started = time.perf_counter()
    assert main(commands(small, str(out))[command]) == 2
    assert time.perf_counter() - started < 10  # checked before any work
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"utpp: error: --out {out}: {reason}"), err
    assert snapshot(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "afolder"]
    assert list((tmp_path / "afolder").iterdir()) == []


@pytest.mark.parametrize("command", COMMANDS)
def test_a_folder_without_write_permission(small, tmp_path, capsys, monkeypatch, command):
    """Root ignores permission bits, so the check is driven through os.access."""
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != locked and real(p, mode))
    out = locked / ("fig.png" if command == "plot-road" else "out")
    assert main(commands(small, str(out))[command]) == 2
    err = one_line(capsys.readouterr().err)
    assert err == f"utpp: error: --out {out}: permission denied (cannot write in {locked})"
    assert list(locked.iterdir()) == []


def test_existing_folder_in_a_read_only_parent_is_staged_inside(small, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != tmp_path and real(p, mode))
    args = ["simulate", str(small), "--out", str(out), "--trajectories", "none"]
    assert main([*args, "--force"]) == 0  # notes.txt: not a result folder, written with --force
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    names = sorted(p.name for p in out.iterdir())
    assert names == ["config.toml", "metrics.csv", "notes.txt", "simulation.png", "summary.json"]


@pytest.mark.parametrize(
    ("where", "error", "reason"),
    [
        ("mkdtemp", PermissionError(errno.EACCES, "Permission denied"), "permission denied"),
        ("replace", PermissionError(errno.EACCES, "Permission denied"), "permission denied"),
        ("replace", OSError(errno.ENAMETOOLONG, "File name too long"), "path too long"),
        ("write", OSError(errno.ENOSPC, "No space left on device"), "no space left on device"),
    ],
    ids=["stage-permission", "commit-permission", "commit-too-long", "write-no-space"],
)
def test_file_system_errors_while_writing(
    small, tmp_path, capsys, monkeypatch, where, error, reason
):
    """The errors the preflight cannot see, raised where the files are really written."""
    import utpp.study.experiments

    def fail(*args, **kwargs):
        raise error

    if where == "mkdtemp":
        monkeypatch.setattr(output.tempfile, "mkdtemp", fail)
    elif where == "write":
        monkeypatch.setattr(utpp.study.experiments, "write_table", fail)
    else:
        real = os.replace

        def replace(src, dst):
            if f"/{output.STAGE_PREFIX}" in str(src):
                raise error
            return real(src, dst)

        monkeypatch.setattr(os, "replace", replace)
    out = tmp_path / "out"
    assert main(["simulate", str(small), "--out", str(out), "--trajectories", "none"]) == 2
    assert one_line(capsys.readouterr().err).startswith(f"utpp: error: --out {out}: {reason}")
    assert list(tmp_path.iterdir()) == []  # no stage, and no half-filled out either


def test_missing_parents_are_created_and_removed_again_on_failure(small, tmp_path, monkeypatch):
    import utpp.study.experiments

    out = tmp_path / "a" / "b" / "out"
    assert main(["simulate", str(small), "--out", str(out), "--trajectories", "none"]) == 0
    assert (out / "metrics.csv").is_file()
    monkeypatch.setattr(utpp.study.experiments, "write_table", lambda *a: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["simulate", str(small), "--out", str(tmp_path / "c" / "d" / "out")])
    assert not (tmp_path / "c").exists()


# --- 3. config files that are not UTF-8 or not TOML -------------------------------------------


@pytest.mark.parametrize("command", ["simulate", "compare", "sweep"])
def test_config_not_utf8(tmp_path, capsys, command):
    cfg = tmp_path / "latin1.toml"
    data = "[simulation]\nruns = 2\n# café\n".encode("latin-1")
    cfg.write_bytes(data)
    out = tmp_path / "out"
    assert main(commands(cfg, str(out))[command]) == 2
    at = data.index(b"\xe9")
    assert one_line(capsys.readouterr().err) == (
        f"utpp: error: {cfg}: not UTF-8 text: byte 0xe9 at offset {at} (line 3, column 6)"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latin1.toml"]


@pytest.mark.parametrize(
    ("data", "where"),
    [
        (b"[simulation]\nruns = = 2\n", "line 2, column 8"),
        (b"\x00\x01\x02binary", "line 1, column 1"),
        (b"[simulation]\nruns = 2\n[simulation]\n", "line 3"),
    ],
    ids=["syntax", "binary", "duplicate-table"],
)
def test_config_not_toml(tmp_path, capsys, data, where):
    cfg = tmp_path / "exp.toml"
    cfg.write_bytes(data)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"utpp: error: {cfg}: not valid TOML (") and where in err
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(cfg)


def test_config_that_is_a_folder(tmp_path, capsys):
    assert main(["simulate", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert one_line(capsys.readouterr().err).startswith(f"utpp: error: {tmp_path}: cannot read")


# --- 4. interrupts ----------------------------------------------------------------------------

# Runs ``utpp.cli.main`` with the long computation replaced by an endless loop of short chunks
# of real work, as the simulation runs in compiled chunks: a signal is seen between chunks.
DRIVER = """
import os, signal, sys, threading, time

def _orphaned(parent=os.getppid()):
    # pytest killed (a timeout's SIGKILL runs no finalizer): end this process group, the
    # sweep's workers included, instead of running on at full CPU
    while os.getppid() == parent:
        time.sleep(0.2)
    os.killpg(0, signal.SIGKILL)

threading.Thread(target=_orphaned, daemon=True).start()

import utpp.cli, utpp.study.compare, utpp.study.experiments, utpp.study.sweep

real_run_config, real_compare, real_run_cell = (
    utpp.study.experiments.run_config, utpp.study.compare.compare, utpp.study.sweep.run_cell
)

def run_config(config, **kwargs):
    while True:
        real_run_config(config, **kwargs)

def compare(config, *args, **kwargs):
    while True:
        real_compare(config, *args, **kwargs)

def run_cell(task):
    if task.index == 0:
        return real_run_cell(task)
    while True:
        real_run_cell(task)

utpp.study.experiments.run_config, utpp.study.compare.compare = run_config, compare
utpp.study.sweep.run_cell = run_cell
sys.exit(utpp.cli.main(sys.argv[1:]))
"""


def _launch(tmp_path, args):
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.Popen(
        [PYTHON, str(driver), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,  # its own process group: killpg is a terminal's Ctrl-C
    )


def _end_group(proc):
    """SIGKILL the process group of ``proc`` (its workers too) if it still runs; reap it."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.communicate(timeout=TIMEOUT)


@pytest.fixture
def start():
    """``start(tmp_path, args)``: the driver in its own process group; every group started is
    killed when the test ends, however it ends (a failed assertion, an error, Ctrl-C). If
    pytest itself is killed, the driver ends its group (DRIVER's watchdog)."""
    started = []

    def launch(tmp_path, args):
        proc = _launch(tmp_path, args)
        started.append(proc)
        return proc

    yield launch
    for proc in started:
        _end_group(proc)


def wait_for(proc, predicate):
    deadline = time.monotonic() + TIMEOUT
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"exited early with {proc.returncode}: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            raise AssertionError("timed out waiting for the command to start")
        time.sleep(0.05)


def stages(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(output.STAGE_PREFIX))


def interrupt(proc):
    """SIGINT to the process group; (exit code, stdout, stderr, seconds to exit)."""
    time.sleep(0.5)  # well inside the computation
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return proc.returncode, out, err, time.monotonic() - sent


@pytest.fixture(scope="module")
def long_write(tmp_path_factory):
    """400 runs of 300 steps: a simulate whose files (trajectories.csv, 15 MB) take longer to
    write than the interrupt waits, however fast the machine and warm the compile cache."""
    path = tmp_path_factory.mktemp("cfg") / "exp.toml"
    path.write_text(EXAMPLE.read_text().replace("runs = 20", "runs = 400"))
    return path


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_sigint_leaves_the_output_folder_as_it_was(small, long_write, tmp_path, command, start):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.csv").write_text("an older result\n")
    (out / "notes.txt").write_text("mine\n")
    before = snapshot(out)
    # not a result folder of the command: written into with --force
    if command == "simulate":  # the stage appears when the runs are done: a long write
        args = [*commands(long_write, str(out))["simulate"], "--trajectories", "csv"]
    else:
        args = commands(small, str(out))[command]
    proc = start(tmp_path, [*args, "--force"])
    wait_for(proc, lambda: stages(tmp_path))
    code, stdout, stderr, seconds = interrupt(proc)
    assert (code, stdout, stderr) == (130, "", "utpp: interrupted\n")
    assert seconds < 10  # a chunk of this small config takes milliseconds
    assert snapshot(out) == before
    assert stages(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["driver.py", "out"]


def test_sigint_during_a_sweep_keeps_the_finished_cells(small, tmp_path, capsys, start):
    out = tmp_path / "sweep"
    args = sweep_args(small, out)
    proc = start(tmp_path, args)
    wait_for(proc, lambda: (out / "cells" / "cell_0000.csv").exists())
    code, stdout, stderr, seconds = interrupt(proc)
    assert code == 130 and stdout == "" and seconds < 10
    assert one_line(stderr) == (
        f"utpp: interrupted after 1 of 4 cells; the finished cells are kept in {out}, "
        "rerun with --resume to finish"
    )
    assert sorted(p.name for p in out.iterdir()) == ["cells", "sweep.json"]
    assert [p.name for p in (out / "cells").iterdir()] == ["cell_0000.csv"]
    assert main([*args, "--resume"]) == 0
    assert "(3 run, 1 resumed)" in capsys.readouterr().out
    assert not [p for p in out.rglob(".*")]


def test_a_driver_whose_parent_is_killed_ends_its_process_group(small, tmp_path):
    """As when pytest is killed by a timeout: the endless sweep must not run on."""
    out = tmp_path / "sweep"
    pid_file = tmp_path / "driver.pid"
    parent = (
        "import subprocess, sys, time\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import pathlib, test_reliability as t\n"
        f"proc = t._launch(pathlib.Path({str(tmp_path)!r}), {sweep_args(small, out)!r})\n"
        f"pathlib.Path({str(pid_file)!r}).write_text(str(proc.pid))\n"
        "time.sleep(600)\n"
    )
    middle = subprocess.Popen([PYTHON, "-c", parent], start_new_session=True)
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (out / "cells" / "cell_0000.csv").exists():  # the endless cells run
            assert time.monotonic() < deadline and middle.poll() is None
            time.sleep(0.1)
        driver = int(pid_file.read_text())
        middle.kill()  # SIGKILL: no finalizer of the parent runs
        middle.wait(timeout=TIMEOUT)
        deadline = time.monotonic() + 10
        while _group_alive(driver):
            assert time.monotonic() < deadline, "the driver's group still runs"
            time.sleep(0.1)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(middle.pid, signal.SIGKILL)
        with contextlib.suppress(OSError, ValueError):
            os.killpg(int(pid_file.read_text()), signal.SIGKILL)


def _group_alive(pgid):
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    # a zombie of the group (the driver, reaped by init soon) still counts: look at its state
    stat = Path(f"/proc/{pgid}/stat")
    try:
        return stat.read_text().split(") ", 1)[1][0] != "Z"
    except (OSError, IndexError):
        return False


def test_sigkill_leaves_a_stage_that_the_next_run_removes(small, tmp_path, start):
    out = tmp_path / "out"
    proc = start(tmp_path, ["simulate", str(small), "--out", str(out)])
    wait_for(proc, lambda: stages(tmp_path))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=TIMEOUT)
    left = stages(tmp_path)
    assert len(left) == 1 and left[0].startswith(f"{output.STAGE_PREFIX}out.")
    assert not out.exists()
    assert main(["simulate", str(small), "--out", str(out), "--trajectories", "none"]) == 0
    assert stages(tmp_path) == []
    assert (out / "summary.json").is_file()


def dead_pid():
    proc = subprocess.Popen([PYTHON, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_remove_stale_spares_live_and_foreign_stages(tmp_path):
    host, dead, me = output._HOST, dead_pid(), os.getpid()
    other_host = "0" * 6 if host != "0" * 6 else "1" * 6
    names = {
        "dead": f".sim_out.{host}-{dead}-abcd_123",
        "live": f".sim_out.{host}-{me}-abcd_123",
        "foreign": f".sim_out.{other_host}-{dead}-abcd_123",
        "unrelated": ".sim_out.not-a-stage",
    }
    for name in names.values():
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.csv").write_text("x")
    temp = tmp_path / f".metrics.{host}-{dead}-0a1b2c3d.tmp.csv"
    temp.write_text("half")
    removed = output.remove_stale(tmp_path)
    assert sorted(p.name for p in removed) == sorted([names["dead"], temp.name])
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([names["live"], names["foreign"], names["unrelated"]])


def test_sigint_during_the_moves_is_delivered_after_them(tmp_path, monkeypatch):
    out = tmp_path / "out"
    real = os.replace
    calls = []

    def replace(src, dst):
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the Python handler has run by now
        calls.append(Path(dst).name)
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt), output.atomic_output(out) as stage:
        for name in ("a.csv", "b.csv", "c.csv"):
            (stage / name).write_text(name)
    assert calls == ["a.csv", "b.csv", "c.csv"]
    assert sorted(p.name for p in out.iterdir()) == ["a.csv", "b.csv", "c.csv"]
    assert stages(tmp_path) == []


# --- 5. --dask with an address that is not a scheduler ---------------------------------------


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_utpp(args):
    started = time.monotonic()
    proc = subprocess.run(
        [PYTHON, "-m", "utpp.cli", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    return proc, time.monotonic() - started


def test_dask_address_where_nothing_listens(small, tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    out = tmp_path / "out"
    proc, seconds = run_utpp(sweep_args(small, out, "--dask", address))
    assert proc.returncode == 2
    assert one_line(proc.stderr).startswith(f"utpp: error: --dask {address}: no scheduler there")
    assert seconds < 60 and not out.exists()


def test_dask_address_of_a_server_that_is_not_a_scheduler(small, tmp_path):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    server.settimeout(30)
    port = server.getsockname()[1]

    def answer():  # a few connections at most, then stop
        for _ in range(8):
            try:
                conn, _ = server.accept()
            except OSError:
                return
            with conn:
                conn.sendall(b"HTTP/1.0 200 OK\r\n\r\nnot dask\n")

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    out = tmp_path / "out"
    try:
        proc, seconds = run_utpp(sweep_args(small, out, "--dask", f"tcp://127.0.0.1:{port}"))
    finally:
        server.close()
    assert proc.returncode == 2
    err = one_line(proc.stderr)
    assert err.startswith(f"utpp: error: --dask tcp://127.0.0.1:{port}: not a Dask scheduler")
    assert seconds < 60 and not out.exists()


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:port", "nosuch://127.0.0.1:1", "tcp://"])
def test_dask_address_that_is_not_an_address(small, tmp_path, capsys, address):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    assert main(sweep_args(small, out, "--dask", address)) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"utpp: error: --dask {address}: not a scheduler address")
    assert not out.exists()


def test_an_interrupt_lost_on_the_way_is_raised_before_the_commit(tmp_path):
    # C code that swallows the KeyboardInterrupt of a SIGINT (the CSV writer's interrupted
    # write does): the count the command line's handler keeps still stops the commit
    from utpp.sim import interrupts

    target = tmp_path / "out"
    with interrupts.counting():
        with pytest.raises(KeyboardInterrupt), output.atomic_output(target) as stage:
            (stage / "metrics.csv").write_text("run\n0\n")
            with contextlib.suppress(KeyboardInterrupt):  # the lost exception
                interrupts.count_interrupt(signal.SIGINT, None)
        with pytest.raises(KeyboardInterrupt), output.atomic_file(tmp_path / "page.html") as tmp:
            tmp.write_text("<html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with output.atomic_output(target) as stage:  # outside the command line: no count
        (stage / "metrics.csv").write_text("run\n0\n")
    assert (target / "metrics.csv").exists()
