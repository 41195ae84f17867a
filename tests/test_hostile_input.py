"""Hostile input at the command line: paths that are not regular files, sizes that would
exhaust the memory, values beyond what a field can hold, output folders that belong to
something else. Each is refused with one line ``utpp: error: ...`` naming the field, the value
and what was expected, exit code 2, and nothing written.

Each test failed on the code before its fix (a traceback, a hang, a wrong message, or a
folder overwritten)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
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


# -- 2. a road too long for the compiled road table ----------------------------------------

LONG_ROAD = """<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="7" name="long" length="1e12" junction="-1">
  <planView><geometry s="0" x="0" y="0" hdg="0" length="1e12"><line/></geometry></planView>
  <lanes><laneSection s="0"><center><lane id="0" type="none"/></center>
    <right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
    </right></laneSection></lanes>
</road></OpenDRIVE>
"""


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_a_road_too_long_for_the_road_table_is_refused_before_allocating(tmp_path, capsys, command):
    (tmp_path / "long.xodr").write_text(LONG_ROAD, encoding="utf-8")
    cfg = experiment(
        tmp_path, f'[road]\ntype = "opendrive"\nfile = "long.xodr"\nroad_id = "7"\n{QUICK}'
    )
    extra = ["--controllers", "pp,utpp"] if command == "compare" else []
    # before: numpy's "Unable to allocate 14.6 TiB" from the waypoints of the road table
    assert main([command, str(cfg), *extra, "--out", str(tmp_path / "out")]) == 2
    prefix = "controller spec 'pp': " if command == "compare" else ""
    assert one_line_error(capsys) == prefix + (
        f"[road] file = '{tmp_path.resolve() / 'long.xodr'}': long.xodr: road 7: attribute "
        "'length' = '1e12': must be in (0, 1e+07] m (at 1e7 m float64 resolves 2e-9 m, the "
        "accuracy the road projection needs)"
    )  # the reader's range, before any table is built
    assert not (tmp_path / "out").exists()


def test_a_curve_road_counts_its_waypoints_before_allocating_them():
    """Within the coordinate range (8,000 km) a road still needs more waypoints than a
    table holds: refused by the count, before the waypoints are allocated."""
    from utpp.roads.curve import CurveRoad, Path
    from utpp.roads.segments import LineSegment

    road = Path((LineSegment(0.0, 0.0, 0.0, 8e6),))
    with pytest.raises(ValueError, match=r"needs 16000001 waypoints 0\.5 m apart, more than "):
        CurveRoad(road)


def test_the_road_table_refuses_too_many_pieces_itself():
    from utpp.roads.curve import Polyline
    from utpp.roads.table import MAX_PIECES, curve_table

    line = Polyline([[0.0, 0.0], [1e7, 0.0], [1e7, 1e7], [0.0, 1e7], [0.0, 2e6]])
    with pytest.raises(ValueError, match=f"needs more than {MAX_PIECES:,} pieces"):
        curve_table(line)


# -- 3. a manoeuvre file with a header and no waypoint --------------------------------------


@pytest.mark.parametrize("header", ["x,y\n", "x,y,direction\n"])
def test_a_maneuver_file_with_only_its_header_is_refused_as_waypoints_are(tmp_path, capsys, header):
    (tmp_path / "m.csv").write_text(header, encoding="utf-8")
    expected = (
        "m.csv: line 1: a header and no waypoint (needs at least 2 distinct waypoints, got none)"
    )
    for kind in ("waypoints", "maneuver"):
        cfg = experiment(tmp_path, f'[road]\ntype = "{kind}"\nfile = "m.csv"\n{QUICK}')
        assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2  # IndexError
        assert (
            one_line_error(capsys) == f"[road] file = '{tmp_path.resolve() / 'm.csv'}': {expected}"
        )
    assert not (tmp_path / "out").exists()


def test_split_at_cusps_of_no_points():
    from utpp.sim.maneuver import ManeuverError, split_at_cusps

    with pytest.raises(ManeuverError, match="needs at least 2 distinct waypoints, got none"):
        split_at_cusps(np.zeros((0, 2)))


# -- 4. seeds beyond 64 bits -----------------------------------------------------------------

BIG = 2**64


def test_a_seed_beyond_64_bits_in_an_experiment_file(tmp_path, capsys):
    for seed in (BIG, 2**63):
        cfg = experiment(tmp_path, f"[simulation]\nruns = 2\nsteps = 5\nseed = {seed}\n")
        assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
        assert one_line_error(capsys) == (
            f"[simulation] seed = {seed}: must be in [0, 2**63 - 1] (a 64-bit seed)"
        )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["compare", "{cfg}", "--controllers", "pp,utpp"],
        ["sweep", "{cfg}", "--controllers", "pp", "--param", "ut.alpha=1"],
        ["reproduce", "--runs", "2", "--steps", "2"],
        ["study", "--runs", "2"],
        ["study", "--regimes", "--quick"],
        ["baselines"],
    ],
    ids=lambda c: " ".join(c[:2]),
)
def test_a_seed_beyond_64_bits_on_the_command_line(tmp_path, capsys, command):
    cfg = experiment(tmp_path, QUICK)
    args = [a.format(cfg=cfg) for a in command]
    for seed in (BIG, -1):
        assert main([*args, "--seed", str(seed), "--out", str(tmp_path / "out")]) == 2
        assert one_line_error(capsys) == (
            f"--seed = {seed}: must be in [0, 2**63 - 1] (a 64-bit seed)"
        )
    assert not (tmp_path / "out").exists()


def test_a_swept_seed_beyond_64_bits_is_refused_before_any_cell(tmp_path, capsys):
    cfg = experiment(tmp_path, QUICK)
    out = tmp_path / "out"
    args = ["sweep", str(cfg), "--controllers", "pp", "--param", f"simulation.seed=1,{BIG}"]
    # before: "stopped after 1 of 2 cells: ParameterError: seed must be < 2**63"
    assert main([*args, "--out", str(out)]) == 2
    assert one_line_error(capsys) == (
        f"--param simulation.seed={BIG}: [simulation] seed = {BIG}: must be in "
        "[0, 2**63 - 1] (a 64-bit seed)"
    )
    assert not out.exists()


# -- 5. --runs of report and animate --------------------------------------------------------


def test_parse_runs_checks_a_range_against_the_folder_before_expanding_it():
    import time

    from utpp.viz.report.page import parse_runs
    from utpp.viz.report.replay import ReportError

    t0 = time.perf_counter()
    for text in ("0-99999999999", "0-300000000", "1," + "9" * 5000):  # MemoryError, 10 GB
        with pytest.raises(ReportError) as info:
            parse_runs(text, 5)
        number = text.split("-")[-1].split(",")[-1]
        assert str(info.value) == (
            f"--runs {text!r}: run {number} is beyond the folder's runs 0..4 (it has 5)"
        )
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(ReportError) as info:
        parse_runs("3-1", 5)
    assert str(info.value) == "--runs '3-1': the range 3-1 is reversed (write 1-3)"
    for bad in ("x", "", "1,,2", "-1", "1-", "1_0", "\u0663", "1-2-3", "0x1"):
        with pytest.raises(ReportError) as info:
            parse_runs(bad, 20)
        assert "is not a run number or a range like 0-4" in str(info.value), bad
    assert parse_runs(" 1 - 3 ,0", 5) == [0, 1, 2, 3]
    assert parse_runs("4", 5) == [4]


# -- 9. one writer rule for output folders ---------------------------------------------------


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture
def quick_cfg(tmp_path) -> Path:
    return experiment(tmp_path, '[controller]\ntype = "pp"\n' + QUICK)


@pytest.mark.parametrize("command", ["simulate", "compare", "sweep", "reproduce", "study"])
def test_an_empty_out_is_refused(tmp_path, capsys, monkeypatch, quick_cfg, command):
    monkeypatch.chdir(tmp_path)
    args = {
        "simulate": ["simulate", str(quick_cfg)],
        "compare": ["compare", str(quick_cfg), "--controllers", "pp,utpp"],
        "sweep": ["sweep", str(quick_cfg), "--controllers", "pp", "--param", "ut.alpha=1"],
        "reproduce": ["reproduce"],
        "study": ["study"],
    }[command]
    with pytest.raises(SystemExit) as info:  # before: wrote into the working folder
        main([*args, "--out", ""])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == (
        f"utpp {command}: error: argument --out: an empty path (write . for the working folder)"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.toml"]


COMMANDS_INTO = {
    "simulate": lambda cfg, out: ["simulate", str(cfg), "--out", str(out)],
    "compare": lambda cfg, out: [
        "compare",
        str(cfg),
        "--controllers",
        "pp,utpp",
        "--out",
        str(out),
    ],
    "sweep": lambda cfg, out: [
        *("sweep", str(cfg), "--controllers", "pp", "--param", "ut.alpha=1", "--workers", "1"),
        *("--out", str(out)),
    ],
    "reproduce": lambda cfg, out: ["reproduce", "--runs", "2", "--steps", "2", "--out", str(out)],
}


@pytest.mark.parametrize(
    ("command", "other"),
    [
        ("simulate", "compare"),
        ("compare", "simulate"),
        ("reproduce", "simulate"),
        ("sweep", "compare"),
    ],
)
def test_a_command_does_not_write_into_another_commands_result_folder(
    tmp_path, capsys, quick_cfg, command, other
):
    out = tmp_path / "out"
    assert main([*COMMANDS_INTO[other](quick_cfg, out), "--quiet"]) == 0
    capsys.readouterr()
    before = _snapshot(out)
    # before: metrics.csv of the other command was overwritten
    assert main([*COMMANDS_INTO[command](quick_cfg, out), "--quiet"]) == 2
    assert one_line_error(capsys) == (
        f"--out {out}: a result folder of utpp {other}, not of utpp {command}; choose another "
        "folder, or pass --force to write into it (files of the same names are replaced)"
    )
    assert _snapshot(out) == before


@pytest.mark.parametrize("command", ["simulate", "compare", "sweep", "reproduce"])
def test_a_folder_that_is_no_result_needs_force(tmp_path, capsys, quick_cfg, command):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.csv").write_text("mine\n")
    (out / "notes.txt").write_text("mine\n")
    assert main([*COMMANDS_INTO[command](quick_cfg, out), "--quiet"]) == 2
    assert one_line_error(capsys) == (
        f"--out {out}: not empty (metrics.csv, notes.txt) and not a result folder of utpp "
        f"{command}; choose a new or empty folder, or pass --force to write into it (files of "
        "the same names are replaced)"
    )
    assert _snapshot(out) == {"metrics.csv": b"mine\n", "notes.txt": b"mine\n"}
    assert main([*COMMANDS_INTO[command](quick_cfg, out), "--quiet", "--force"]) == 0
    assert (out / "notes.txt").read_text() == "mine\n"


@pytest.mark.parametrize("command", ["simulate", "compare", "reproduce"])
def test_a_command_writes_into_an_empty_folder_and_its_own_result_again(
    tmp_path, capsys, quick_cfg, command
):
    out = tmp_path / "out"
    out.mkdir()
    assert main([*COMMANDS_INTO[command](quick_cfg, out), "--quiet"]) == 0
    (out / "report.html").write_text("a report of it\n")  # what utpp report adds
    assert main([*COMMANDS_INTO[command](quick_cfg, out), "--quiet"]) == 0


def test_study_does_not_remove_a_folder_it_did_not_write(tmp_path, capsys):
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "thesis.tex").write_text("years of work\n")
    # before: shutil.rmtree(OUT/study) first
    assert main(["study", "--out", str(tmp_path), "--runs", "2", "--sweep-runs", "2"]) == 2
    assert one_line_error(capsys) == (
        f"--out {tmp_path}: study/: not empty (thesis.tex) and not a result folder of utpp "
        "study; choose a new or empty folder, or pass --force to write into it (files of the "
        "same names are replaced)"
    )
    assert (tmp_path / "study" / "thesis.tex").read_text() == "years of work\n"


# -- 12. the memory check's estimate and advice follow the command --------------------------

HUGE = "[road]\ntype = 'circle'\n[simulation]\nruns = 1000000000000\nsteps = 5\n"


def test_the_memory_advice_follows_the_command_and_its_options(tmp_path, capsys):
    cfg = experiment(tmp_path, HUGE)
    out = str(tmp_path / "out")
    assert main(["simulate", str(cfg), "--out", out]) == 2
    err = one_line_error(capsys)
    assert "(the trajectories of 1000000000000 runs)" in err
    assert err.endswith(
        "use fewer runs ([simulation] runs) or steps ([simulation] steps), or no trajectory "
        "files (--trajectories none)"
    )
    # before: the same advice to a user who gave --trajectories none
    assert main(["simulate", str(cfg), "--out", out, "--trajectories", "none"]) == 2
    err = one_line_error(capsys)
    assert "(metrics, and the trajectories of 50 runs)" in err  # FIGURE_RUNS
    assert err.endswith("use fewer runs ([simulation] runs) or steps ([simulation] steps)")
    assert "--trajectories" not in err
    # before: compare, which has no --trajectories, was told to use it
    assert main(["compare", str(cfg), "--controllers", "pp,utpp", "--out", out]) == 2
    err = one_line_error(capsys)
    assert err.startswith("runs = 1000000000000, steps = 5: the simulation (the trajectories")
    assert err.endswith("use fewer runs (--runs) or steps ([simulation] steps)")
    assert not (tmp_path / "out").exists()


# -- 14. labels and the report's template ---------------------------------------------------


def test_the_report_template_is_filled_in_one_pass():
    from utpp.viz.report.page import render

    title = "pp vs utpp:ut.alpha=1 #@DATA@ /*@SCRIPT@*/ /*@STYLE@*/ @TITLE@ <b>"
    page = render({"title": title, "payload": "x" * 1000})
    # before: the title received the data blob (76 KB for a real folder) and the script
    assert page.count('"payload":"' + "x" * 1000) == 1
    escaped = title.replace("<", "&lt;").replace(">", "&gt;")
    assert page.count(f"<title>{escaped}</title>") == 1
    # in <title>, in <h1> and in the data's title, as text
    assert page.count("@DATA@") == 3 and page.count("/*@SCRIPT@*/") == 3


@pytest.mark.parametrize(
    ("spec", "text"),
    [("utpp:ut.alpha=1 #@DATA@", "1 #@DATA@"), ("pp:controller.lookahead_gain=2#x", "2#x")],
)
def test_a_controller_spec_with_text_after_its_value_is_refused(tmp_path, capsys, spec, text):
    cfg = experiment(tmp_path, QUICK)
    assert (
        main(["compare", str(cfg), "--controllers", f"pp,{spec}", "--out", str(tmp_path / "o")])
        == 2
    )
    key = spec.split(":")[1].split("=")[0]
    assert one_line_error(capsys) == (
        f"controller spec {spec!r}: {key} = {text!r}: not one TOML value (text after it, such as "
        "a # comment, is not allowed in a label)"
    )
    assert not (tmp_path / "o").exists()


def test_toml_scalar_keeps_strings_with_a_hash():
    from utpp.study.compare import toml_scalar

    assert toml_scalar('"a # b"') == "a # b"
    assert toml_scalar("1") == 1 and toml_scalar("sigma_points") == "sigma_points"


# -- smaller: --origin, empty experiment files, unread keys, overrides ----------------------

LANELET2 = MAPS / "lanelet2" / "mapping_example.osm"


def test_origin_takes_negative_coordinates_with_or_without_equals(capsys):
    pytest.importorskip("lanelet2")
    # before: argparse took -60,-170 for an option ("expected one argument", a usage error)
    results = []
    for args in (["--origin", "-60,-170"], ["--origin=-60,-170"], ["--origin", "-0.5,8.4"]):
        code = main(["roads", str(LANELET2), *args])
        results.append((code, *capsys.readouterr()))
    assert results[0] == results[1]  # the map is far from there: lanelet2's errors, read alike
    assert results[2][0] == 0 and results[2][1].startswith("lanelet ")


def test_origin_parses_negative_numbers_before_reading_a_map(tmp_path, capsys):
    # the rewrite of "--origin -60,-170" without lanelet2: the map is missing, the origin read
    missing = tmp_path / "m.osm"
    assert main(["roads", str(missing), "--origin", "-60,-170"]) == 2
    assert one_line_error(capsys) == f"{missing}: no such file"
    assert main(["roads", str(CURVES), "--origin", "-60,-170"]) == 2  # before: ignored
    assert one_line_error(capsys) == "--origin is for Lanelet2 maps (.osm), not curves.xodr"


@pytest.mark.parametrize("text", ["", "# only a comment\n", "\n\n"])
def test_an_empty_experiment_file_is_refused(tmp_path, capsys, text):
    cfg = experiment(tmp_path, text)
    # before: ran the default experiment
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert one_line_error(capsys) == (
        f"{cfg}: no section: an empty experiment file (write at least one table, e.g. "
        "[simulation]; `utpp examples` lists complete ones)"
    )
    assert not (tmp_path / "out").exists()


def test_keys_the_controller_does_not_read_are_warned_about(tmp_path, capsys):
    cfg = experiment(
        tmp_path,
        '[controller]\ntype = "pp"\n[ut]\nmethod = "second_order"\nalpha = 0.001\n' + QUICK,
    )
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr().err
    # alpha = 0.001 is the default: not worth a warning; method is not
    assert err == (
        "utpp: warning: [ut] method = 'second_order': not read by [controller] type = 'pp' "
        "(only by utpp)\n"
    )


def test_overrides_that_are_not_a_mapping_are_refused():
    from utpp.errors import ConfigError
    from utpp.sim.config import apply_overrides, parse_config
    from utpp.sim.tracker import Tracker

    config = parse_config({})
    for bad in ([1, 2], "ut.alpha=1", 3):
        with pytest.raises(ConfigError) as info:
            apply_overrides(config, bad)  # type: ignore[arg-type]
        assert str(info.value) == (
            f"overrides = {bad!r}: must be a mapping of dotted keys to values, e.g. "
            "{'ut.alpha': 1.0}"
        )
    with pytest.raises(ConfigError, match=r"^overrides: key 1: must be a dotted key string"):
        apply_overrides(config, {1: 2})  # type: ignore[dict-item]
    path = MAPS.parent / "examples" / "paper_circle_utpp.toml"
    with pytest.raises(ConfigError, match=r"^overrides = \[1, 2\]: must be a mapping"):
        Tracker.from_config(path, overrides=[1, 2])  # type: ignore[arg-type]


def test_a_sweep_cell_beyond_memory_is_refused_before_the_sweep_starts(tmp_path, capsys):
    cfg = experiment(tmp_path, QUICK)
    out = tmp_path / "out"
    args = [
        "sweep",
        str(cfg),
        "--controllers",
        "pp",
        "--param",
        "simulation.steps=5,10000000000000",
    ]
    # before: "stopped after 1 of 2 cells: TooLargeError: ...", a sweep folder left behind
    assert main([*args, "--workers", "1", "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert err.startswith(
        "--param cell 1 (simulation.steps=10000000000000), controller 'pp': runs = 2, steps = "
        "10000000000000: the simulation (the trajectories of 2 runs) needs about "
    )
    assert err.endswith("use fewer runs (--runs) or steps ([simulation] steps)")
    assert not out.exists()


@pytest.mark.parametrize("name", ["metrics.csv", "summary.json", "config.toml"])
def test_a_one_file_command_does_not_replace_the_data_of_a_result_folder(
    tmp_path, capsys, quick_cfg, name
):
    out = tmp_path / "out"
    assert main(["simulate", str(quick_cfg), "--out", str(out), "--quiet"]) == 0
    before = _snapshot(out)
    # before: report --out DIR/metrics.csv wrote its HTML page over the metrics
    for args in (
        ["report", str(out), "--out", str(out / name)],
        ["schema", "--out", str(out / name)],
    ):
        assert main([*args, *(["--quiet"] if args[0] == "report" else [])]) == 2
        assert one_line_error(capsys) == (
            f"--out {out / name}: a file of a result folder of utpp simulate (its data, read back "
            "by report, animate and sweep --resume); choose another file"
        )
    assert _snapshot(out) == before
    assert main(["report", str(out), "--out", str(out / "report.html"), "--quiet"]) == 0
