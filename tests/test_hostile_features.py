"""Hostile input on the user controllers (``type = "python"``), the field's trackers
(``"lqr"``, ``"mpc"``) and ``utpp replay``: each case is refused with one line ``utpp: error:
...`` naming the field, the value and what was expected, exit code 2, and nothing written.

Each test failed on the code before its fix (a traceback, a silent cast, a wrong advice, an
exit code 1 with advice that cannot help). ``tools/hostile_features.py`` holds the scripted
record of every case tried.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main

CIRCLE = textwrap.dedent(
    """\
    [road]
    type = "circle"
    center_y = 5.0
    radius = 5.0
    [vehicle]
    wheelbase = 1.0
    speed = 1.0
    """
)
QUICK = "[simulation]\nruns = 2\nsteps = 4\n"
CONTROLLER = textwrap.dedent(
    """\
    import sys
    import numpy as np

    class C:
        def __init__(self, config):
            self.config = config
            if config.get("exit_in") == "init":
                sys.exit(0)

        def reset(self, runs, road, config):
            if self.config.get("exit_in") == "reset":
                sys.exit(3)

        def steer(self, obs):
            if self.config.get("exit_in") == "steer":
                sys.exit(4)
            n = obs.pose.shape[0]
            return {body}
    """
)


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    """The message of the one line ``utpp: error: ...`` on stderr."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("utpp: error: "), repr(err)
    return err[len("utpp: error: ") : -1]


def user_experiment(
    tmp_path: Path, body: str = "np.zeros(n)", extra: str = "", sim: str = QUICK
) -> Path:
    (tmp_path / "c.py").write_text(CONTROLLER.format(body=body))
    path = tmp_path / "exp.toml"
    path.write_text(
        CIRCLE + f'[controller]\ntype = "python"\nentry = "c.py:C"\n{extra}\n' + sim,
        encoding="utf-8",
    )
    return path


# -- a user's controller ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "what"),
    [
        ("np.zeros(n) + 0.1j", "ndarray of dtype complex128"),  # before: imaginary part dropped
        ("np.ones(n, dtype=bool)", "ndarray of dtype bool"),  # before: True steered 1 rad
        ("['0.1'] * n", "list of dtype <U3"),  # before: the strings parsed as angles
        ("None", "NoneType"),  # before: "shape ()", from a NaN array numpy made of None
        ("(0.0 for _ in range(n))", "generator"),
        ("0.0", "float"),
    ],
)
def test_a_steering_that_is_not_one_real_angle_per_run_is_refused(tmp_path, capsys, body, what):
    exp = user_experiment(tmp_path, body)
    out = tmp_path / "out"
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert f"period 0 (t = 0 s): steer returned {what}, expected (2,) real angles [rad]" in err
    assert not out.exists()


@pytest.mark.parametrize("where", ["init", "reset", "steer"])
def test_sys_exit_in_the_users_code_is_its_failure_not_the_programs_exit(tmp_path, capsys, where):
    # before: SystemExit passed through, utpp ended with the user's code and no message
    exp = user_experiment(tmp_path, extra=f'exit_in = "{where}"')
    out = tmp_path / "out"
    assert main(["compare", str(exp), "--controllers", "pp,python", "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert {"init": "__init__", "reset": "reset", "steer": "steer"}[
        where
    ] + " raised SystemExit" in err
    assert not out.exists()


def test_sys_exit_when_the_users_file_is_imported_is_an_import_error(tmp_path, capsys):
    exp = user_experiment(tmp_path)
    (tmp_path / "c.py").write_text("raise SystemExit(1)\n")
    assert main(["simulate", str(exp), "--out", str(tmp_path / "out")]) == 2
    assert "cannot be imported here (SystemExit: 1)" in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("trajectories", ["csv", "none"])
def test_the_memory_advice_of_a_user_controller_counts_every_run(
    tmp_path, capsys, monkeypatch, trajectories
):
    import utpp.sim.simulate as simulate_module

    monkeypatch.setattr(simulate_module, "available_memory", lambda: 2**30)
    exp = user_experiment(tmp_path, sim="[simulation]\nruns = 20000\nsteps = 300\n")
    out = tmp_path / "out"
    args = ["simulate", str(exp), "--out", str(out), "--trajectories", trajectories, "--quiet"]
    assert main(args) == 2
    err = one_line_error(capsys)
    # before: "--trajectories none" was advised, which does not help (the paused loop keeps
    # every run's rows), and with it the estimate counted 50 runs' trajectories
    assert err.startswith(
        "runs = 20000, steps = 300: the simulation (the trajectories of all 20000 runs, which "
        "a Python controller's loop keeps) needs about "
    )
    assert err.endswith("use fewer runs ([simulation] runs) or steps ([simulation] steps)")
    assert not out.exists()


def _sweep(exp: Path, out: Path, values: str) -> list[str]:
    return ["sweep", str(exp), "--param", f"controller.bad={values}", "--controllers", "python",
            "--runs", "2", "--workers", "1", "--out", str(out), "--quiet"]  # fmt: skip


def test_a_sweep_whose_user_controller_fails_is_an_input_error_and_writes_nothing(tmp_path, capsys):
    exp = user_experiment(tmp_path, "np.full(n, np.nan if self.config['bad'] >= 1 else 0.0)")
    out = tmp_path / "sw"
    # before: exit 1, "rerun with --resume to finish" (which fails the same way), and a
    # sweep.json with an empty cells/ folder left in --out
    assert main(_sweep(exp, out, "1,2")) == 2
    err = one_line_error(capsys)
    assert err.startswith("a cell failed after 0 of 2 cells: controller C (")
    assert "period 0 (t = 0 s): steer returned np.float64(nan) (not finite)" in err
    assert err.endswith("; nothing was written")
    assert not out.exists()
    out.mkdir()  # an empty folder stays empty
    assert main(_sweep(exp, out, "1,2")) == 2
    capsys.readouterr()
    assert list(out.iterdir()) == []


def test_a_sweep_whose_second_cell_fails_keeps_the_first_for_resume(tmp_path, capsys):
    exp = user_experiment(tmp_path, "np.full(n, np.nan if self.config['bad'] else 0.0)")
    out = tmp_path / "sw"
    assert main(_sweep(exp, out, "false,true")) == 2
    err = one_line_error(capsys)
    assert err.startswith("a cell failed after 1 of 2 cells: ")
    assert err.endswith(
        f"the 1 finished cells are kept in {out}: fix the cause, then rerun with --resume"
    )
    assert len(list((out / "cells").iterdir())) == 1


# -- the trackers' keys -------------------------------------------------------------------


def tracker_experiment(tmp_path: Path, kind: str, keys: str) -> Path:
    path = tmp_path / "exp.toml"
    path.write_text(CIRCLE + f'[controller]\ntype = "{kind}"\n{keys}\n' + QUICK, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("kind", "key", "value", "message"),
    [
        # before: a ValueError traceback from scipy's Riccati solve
        ("lqr", "q_lateral", "1e300", "q_lateral = 1e+300: must be in [0, 1e+12]"),
        ("lqr", "r_steer", "1e300", "r_steer = 1e+300: must be in (0, 1e+12]"),
        # before: "steer raised RuntimeError: OSQP: ..." at period 0, the key not named
        ("mpc", "mpc_q_heading", "1e300", "mpc_q_heading = 1e+300: must be in [0, 1e+12]"),
        ("mpc", "mpc_r_rate", "1e300", "mpc_r_rate = 1e+300: must be in (0, 1e+12]"),
        # before: "reset raised MemoryError: Unable to allocate 7.28 TiB"
        ("mpc", "mpc_horizon", "1000000", "mpc_horizon = 1000000: must be in [1, 500] periods"),
        # before: "reset raised ValueError: Maximum allowed dimension exceeded"
        ("mpc", "mpc_horizon", "18446744073709551616", "mpc_horizon = 18446744073709551616"),
    ],
)
def test_tracker_weights_and_horizons_beyond_the_solvers_are_refused_by_name(
    tmp_path, capsys, kind, key, value, message
):
    exp = tracker_experiment(tmp_path, kind, f"{key} = {value}")
    out = tmp_path / "out"
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 2
    assert one_line_error(capsys).startswith(f"[controller] {message}")
    assert not out.exists()


def test_lqr_weights_without_a_riccati_solution_name_the_weights(tmp_path, capsys):
    exp = tracker_experiment(tmp_path, "lqr", "r_steer = 1e12")  # R / Q = 1e12
    out = tmp_path / "out"
    # before: ValueError: LQR at speed 1.0 m/s, ...: a traceback
    assert main(["simulate", str(exp), "--out", str(out), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert err.startswith(
        "[controller] q_lateral = 1.0, q_lateral_rate = 1.0, q_heading = 1.0, q_heading_rate = "
        "1.0, r_steer = 1000000000000.0: LQR at speed 1.0 m/s, dt 0.1 s: the Riccati equation "
        "has no stabilizing solution"
    )
    assert err.endswith("; weights closer to each other are solved")
    assert not out.exists()


# -- utpp replay --------------------------------------------------------------------------


@pytest.fixture
def replay_args(tmp_path):
    from test_replay import EXPERIMENT

    exp = tmp_path / "line.toml"
    exp.write_text(EXPERIMENT.format(road_sigma=0.0))
    return exp, ("--pose-topic", "/amcl_pose", "--path-topic", "/plan", "--controllers", "pp,utpp")


def _refused(capsys, tmp_path, bag, exp, common) -> str:
    out = tmp_path / "out"
    assert main(["replay", str(bag), str(exp), *common, "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
    return one_line_error(capsys)


@pytest.mark.parametrize(
    ("variance", "index", "message"),
    [
        # before: ZeroDivisionError deep in the compiled step (the Tracker refuses these)
        (1e300, 0, "covariance [0][0] = 1e+300, expected a variance <= 1e+14 m^2"),
        # before: accepted, UTPP averaged sigma points spread over many turns
        (1e6, 2, "covariance [5][5] = 1e+06, expected a variance <= 39.4784 rad^2"),
    ],
)
def test_a_covariance_beyond_the_trackers_range_is_refused(
    capsys, tmp_path, replay_args, variance, index, message
):
    from test_replay import drive_arrays, write

    exp, common = replay_args
    cov = drive_arrays(0.0)[2].copy()
    cov[3] = np.diag([1e-4, 1e-4, 1e-5])
    cov[3, index, index] = variance
    bag = write(tmp_path / "cov.bag", "ros1", cov=cov)
    err = _refused(capsys, tmp_path, bag, exp, common)
    assert err.startswith("/amcl_pose message 3 (stamp ")
    assert message in err


def test_a_named_pipe_as_the_bag_is_refused_without_reading_it(capsys, tmp_path, replay_args):
    import os

    exp, common = replay_args
    fifo = tmp_path / "f.bag"
    os.mkfifo(fifo)  # before: reading it waited for a writer forever
    assert _refused(capsys, tmp_path, fifo, exp, common) == (
        f"{fifo}: a named pipe (FIFO), not a regular file, expected a ROS 2 bag folder or a "
        "ROS 1 .bag file"
    )


def test_a_folder_without_metadata_says_so(capsys, tmp_path, replay_args):
    exp, common = replay_args
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "bag_0.db3").write_bytes(b"")
    # before: "not a readable bag (damaged or truncated?): Expected metadata file 'bag' ..."
    assert _refused(capsys, tmp_path, folder, exp, common) == (
        f"{folder}: a folder without metadata.yaml, expected a ROS 2 bag folder (metadata.yaml "
        "and its .db3 or .mcap files) or a ROS 1 .bag file"
    )


def test_a_path_of_more_points_than_a_road_table_holds_names_the_path_message(
    capsys, tmp_path, replay_args, monkeypatch
):
    from test_replay import T0, write
    from utpp.roads.table import MAX_PIECES
    from utpp.sim import bag as bags

    assert bags.MAX_PATH_POINTS == MAX_PIECES + 1  # one piece per stretch
    monkeypatch.setattr(bags, "MAX_PATH_POINTS", 100)  # 600,000 points take 30 s to write
    exp, common = replay_args
    x = np.linspace(1.0, 101.0, 101)
    plan = np.column_stack((x, np.full_like(x, 2.0)))
    bag = write(tmp_path / "dense.bag", "ros1", override={"path": plan})
    # before (at 600,000 points): 16 s of reading, then "polyline of 600,000 waypoints (100 m):
    # its road table needs more than 524,288 pieces ...", no word of the topic or the message
    assert _refused(capsys, tmp_path, bag, exp, common) == (
        f"/plan message 0 (stamp {bags.stamp_text(T0)} s): 101 points, expected at most 100 (one "
        "road-table piece per stretch between two points); thin the path out"
    )


def test_a_position_out_of_range_is_shown_as_plain_numbers(capsys, tmp_path, replay_args):
    from test_replay import drive_arrays
    from utpp.sim import bag as bags

    exp, common = replay_args
    stamps, poses, cov, plan = drive_arrays(0.0)
    poses = poses.copy()
    poses[5, 0] = np.nan
    bag = tmp_path / "nan.bag"
    store = bags.ros_typestore(ros1=True)
    bags.write_bag(bag, "ros1", bags.drive_messages(store, stamps, poses, cov, path=plan))
    err = _refused(capsys, tmp_path, bag, exp, common)
    # before: "position (x, y) = (np.float64(nan), np.float64(2.1...))"
    assert "position (x, y) = (nan, " in err and "np.float64" not in err


@pytest.fixture
def ros2_bag(tmp_path):
    from test_replay import write

    return write(tmp_path / "drive_sqlite3", "sqlite3")


@pytest.mark.parametrize(
    ("target", "reason"),
    [
        # before: the copy and the replay folder written into one folder, exit 0
        ("out", "is --out {out}; choose another path"),
        # before: the copy written into the bag it copies
        ("drive_sqlite3/copy", "is inside the bag {bag} it copies"),
        # before: named "--out drive_sqlite3: exists; ..."
        ("drive_sqlite3", "exists; a bag is written new (choose another path)"),
    ],
)
def test_write_bag_refuses_the_output_folder_and_the_input_and_names_its_own_option(
    capsys, tmp_path, replay_args, ros2_bag, monkeypatch, target, reason
):
    exp, common = replay_args
    monkeypatch.chdir(tmp_path)
    args = ["replay", "drive_sqlite3", str(exp), *common, "--out", "out", "--quiet"]
    assert main([*args, "--write-bag", target]) == 2
    message = reason.format(out="out", bag="drive_sqlite3")
    assert one_line_error(capsys) == f"--write-bag {target}: {message}"
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in ros2_bag.iterdir()) == ["drive_sqlite3.db3", "metadata.yaml"]


def test_replay_steers_with_the_field_trackers_and_refuses_python_controllers(
    capsys, tmp_path, replay_args, ros2_bag
):
    import csv
    import math

    exp, common = replay_args
    base = ["replay", str(ros2_bag), str(exp), *common[:4], "--quiet"]
    out = tmp_path / "out"
    # before: AttributeError: 'LqrSteering' object has no attribute 'lookahead_distance'
    assert main([*base, "--controllers", "lqr,rear-wheel,stanley", "--out", str(out)]) == 0
    with (out / "steering.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["controller"] for r in rows} == {"lqr", "rear-wheel", "stanley"}
    assert all(math.isfinite(float(r["steer"])) for r in rows)
    assert any(float(r["steer"]) != 0.0 for r in rows if r["controller"] == "lqr")
    # before: "Tracker: [controller] type = 'mpc' steers from Python (call its class yourself)"
    assert main([*base, "--controllers", "pp,mpc", "--out", str(tmp_path / "o2")]) == 2
    assert one_line_error(capsys).startswith(
        "controller spec 'mpc': type = 'mpc' steers from Python in the closed loop only"
    )
    assert not (tmp_path / "o2").exists()
