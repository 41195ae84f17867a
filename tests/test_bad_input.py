"""Bad input is refused where it is read, with one line naming the field, the value and what
was expected: values that used to pass validation and crash or give NaN later, starts at the
end of an open road, degenerate waypoint files, wrong OpenDRIVE geometry; and lane 0 is the
OpenDRIVE centre lane (shifted by the laneOffset), the reference line being named explicitly.

Each family's first tests failed on the code before these checks (a traceback from inside
numpy or numba, a NaN, a silently cut road, or lane 0 on the unshifted reference line)."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.roads.curve import Polyline
from utpp.roads.opendrive import OpenDriveError, OpenDriveWarning, read_opendrive
from utpp.sim.config import ConfigError, dump_config, parse_config
from utpp.sim.examples import MAPS
from utpp.sim.experiment import build_experiment, build_road
from utpp.sim.simulate import result_metrics
from utpp.study.experiments import run_config, summarize

DATA = MAPS / "opendrive"
CURVES = DATA / "esmini" / "curves.xodr"  # one open road, 1154.4 m, no laneOffset
TWO_PLUS_ONE = DATA / "esmini" / "two_plus_one.xodr"  # straight along x, cubic laneOffset
QUICK = {"steps": 5, "runs": 2}


def run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    return code, out, err


def refused(raw: dict, *, build: bool = False) -> str:
    """The one-line ConfigError message of an experiment (parsed, and built if ``build``)."""
    with pytest.raises(ConfigError) as info:
        config = parse_config(raw)
        if build:
            build_experiment(config)
    message = str(info.value)
    assert "\n" not in message
    return message


# -- 1. values that passed validation and crashed or gave NaN later -------------------------

RANGE_CASES = [
    # the UT weights 1/(2 alpha^2 (3 + kappa)): ZeroDivisionError / OverflowError before
    ({"ut": {"alpha": 1e-300}}, "[ut] alpha = 1e-300: must be in [0.0001, 10000] (the UT"),
    ({"ut": {"alpha": 1e200}}, "[ut] alpha = 1e+200: must be in [0.0001, 10000] (the UT"),
    (
        {"ut": {"alpha": 1e-4, "kappa": -2.9}},
        "[ut] kappa = -2.9: with alpha = 0.0001, alpha^2 (3 + kappa) = 1e-09 must be in "
        "[3e-08, 3e+08]",
    ),
    # NaN in the statistics before ("x (shape (2,)) contains 2 NaN or inf value(s)")
    ({"simulation": {"dt": 1e300}}, "[simulation] dt = 1e+300: must be in [1e-06, 10] s ("),
    ({"simulation": {"dt": 1e-300}}, "[simulation] dt = 1e-300: must be in [1e-06, 10] s ("),
    ({"vehicle": {"speed": 1e300}}, "[vehicle] speed = 1e+300: must be in (0, 1000] m/s ("),
    (
        {"vehicle": {"wheelbase": 1e300}},
        "[vehicle] wheelbase = 1e+300: must be in [0.001, 1000] m (",
    ),
    (
        {"vehicle": {"wheelbase": 5e-324}},  # NaN with Stanley before
        "[vehicle] wheelbase = 5e-324: must be in [0.001, 1000] m (",
    ),
    (
        {"vehicle": {"max_steer_deg": 5e-324}},  # "PurePursuit.max_steer must be > 0" before
        "[vehicle] max_steer_deg = 5e-324: must be in [1e-06, 90) deg (",
    ),
    (
        {"simulation": {"start_x": 1e300}},
        "[simulation] start_x = 1e+300: must be in [-1e+07, 1e+07] m (a continent",
    ),
    ({"simulation": {"start_y": -1e300}}, "[simulation] start_y = -1e+300: must be in [-1e+07"),
    (
        {"road": {"type": "circle", "radius": 1e300}},
        "[road] radius = 1e+300: must be in (0, 1e+07] m",
    ),
    (
        {"road": {"type": "circle", "center_x": 1e300}},
        "[road] center_x = 1e+300: must be in [-1e+07",
    ),
    ({"road": {"point_x": 1e300}}, "[road] point_x = 1e+300: must be in [-1e+07"),
    ({"road": {"intercept": -1e300}}, "[road] intercept = -1e+300: must be in [-1e+07"),
    (
        {"uncertainty": {"vehicle": {"sigma_x": 1e200}}},
        "[uncertainty.vehicle] sigma_x = 1e+200: must be in [0, 1e+07] m (",
    ),
    (
        {"uncertainty": {"road": {"sigma_yaw_deg": 1e200}}},
        "[uncertainty.road] sigma_yaw_deg = 1e+200: must be in [0, 360] deg (",
    ),
    (
        {"noise": {"process_sigma_y": 1e200}},
        "[noise] process_sigma_y = 1e+200: must be in [0, 1e+07]",
    ),
    (
        {"uncertainty": {"vehicle": {"covariance": [[1e200, 0, 0], [0, 1, 0], [0, 0, 1]]}}},
        "variance [0][0] = 1e+200 must be <= 1e+14 m^2",
    ),
]


@pytest.mark.parametrize(("raw", "expected"), RANGE_CASES, ids=lambda v: str(v)[:60])
def test_out_of_range_values_are_refused_where_they_are_read(raw: dict, expected: str) -> None:
    assert expected in refused(raw)


def test_the_cli_refuses_a_tiny_alpha_in_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "exp.toml"
    config.write_text("[ut]\nalpha = 1e-300\n")
    code, out, err = run(capsys, "simulate", config, "--out", tmp_path / "out")
    assert (code, out) == (2, "")
    assert err.startswith("utpp: error: [ut] alpha = 1e-300: must be in [0.0001, 10000] (")
    assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.toml"]


AT_THE_BOUNDS = [
    {"ut": {"alpha": 1e-4}},
    {"ut": {"alpha": 1e4}},
    {"simulation": {"dt": 1e-6}},
    {"simulation": {"dt": 10.0}},
    {"vehicle": {"speed": 1e3}},
    {"vehicle": {"wheelbase": 1e-3}, "controller": {"type": "stanley"}},
    {"vehicle": {"wheelbase": 1e3}},
    {"simulation": {"start_x": 1e7, "start_y": -1e7}},
    {"road": {"type": "circle", "center_x": -1e7, "center_y": 0.0, "radius": 1e7}},
    {
        "uncertainty": {"vehicle": {"sigma_x": 1e7, "sigma_y": 1e7, "sigma_yaw_deg": 360.0}},
        "noise": {"model": "measurement"},
        "estimator": {"type": "ukf"},
    },
]


@pytest.mark.parametrize("raw", AT_THE_BOUNDS, ids=lambda v: str(v)[:60])
def test_values_at_the_bounds_run_with_finite_statistics(raw: dict) -> None:
    config = parse_config({**raw, "simulation": {**raw.get("simulation", {}), **QUICK}})
    summary = summarize(result_metrics(run_config(config)))
    for name, entry in summary.items():
        assert all(math.isfinite(entry[k]) for k in ("mean", "min", "max")), name


# -- 2. a start at or beyond the end of an open road -----------------------------------------


def opendrive(lane_id: int | str = -1, **road: object) -> dict:
    return {"road": {"type": "opendrive", "file": str(CURVES), "lane_id": lane_id, **road}}


def test_s_start_at_the_end_of_the_road_is_refused() -> None:
    # before: "ValueError: lateral has shape (1, 1); expected (runs, n) with ... n >= 2"
    length = read_opendrive(CURVES).roads[0].length
    assert refused(opendrive(s_start=length), build=True) == (
        f"[road] s_start = {length!r}: at or beyond the end of the road (length 1154.4 m)"
    )
    assert "at or beyond the end of the road" in refused(opendrive(s_start=1e6), build=True)


def test_s_start_within_one_step_of_the_end_is_refused_and_one_step_runs() -> None:
    length = read_opendrive(CURVES).roads[0].length
    raw = opendrive(s_start=length - 0.05)  # speed * dt = 1 m/s * 0.1 s = 0.1 m
    assert refused(raw, build=True) == (
        f"[road] s_start = {length - 0.05!r}: less than one step (speed * dt = 0.1 m) before "
        "the end of the road at s = 1154.4 m"
    )
    raw = opendrive(s_start=length - 0.1)
    raw["simulation"] = dict(QUICK)
    result = run_config(parse_config(raw))
    assert np.all(result.rows >= 2)


def test_a_start_in_a_lane_that_ends_before_the_road_is_refused() -> None:
    # lane -1 named at 374.99 m is the lane of laneSection[1..3], which ends at 375 m
    raw = {"road": {"type": "opendrive", "file": str(TWO_PLUS_ONE), "s_start": 374.99}}
    assert refused(raw, build=True) == (
        "[road] s_start = 374.99: less than one step (speed * dt = 0.1 m) before the end of "
        "the lane: lane -1 -> -1 -> -1 of road 1 (laneSection[1..3], s = 125 to 375 m) ends "
        "at s = 375 m, before the road's end at 500 m"
    )


def test_a_start_pose_that_projects_past_the_end_is_refused() -> None:
    road = build_road(opendrive(s_start=0.0)["road"])
    end = road.curve.point(road.length)
    heading = float(road.curve.heading(road.length))
    x, y = (float(v) for v in end + 10.0 * np.array([math.cos(heading), math.sin(heading)]))
    raw = {**opendrive(), "simulation": {"start_x": x, "start_y": y, "start_yaw_deg": 0.0}}
    message = refused(raw, build=True)
    assert re.fullmatch(
        rf"\[simulation\] start_x = {re.escape(repr(x))}, start_y = {re.escape(repr(y))}: the "
        r"start projects onto the road at s = 1164\.4 m, at or beyond the end of the road "
        r"\(length 1154\.4 m\)",
        message,
    ), message
    # a start beside a short path whose nearest point is past its end (before: a 1-row run)
    path = {
        "type": "path",
        "segments": [
            {"type": "line", "length": 50.0},
            {"type": "arc", "length": 30.0, "curvature": 0.05},
            {"type": "spiral", "length": 20.0, "curv_start": 0.05, "curv_end": 0.0},
        ],
    }
    message = refused({"road": path, "simulation": {"start_lateral": 100.0}}, build=True)
    assert message.startswith("[simulation] start_lateral = 100.0: the start projects onto")
    assert message.endswith("at or beyond the end of the road (length 100 m)")


def test_a_closed_loop_may_start_anywhere_on_it(tmp_path: Path) -> None:
    t = np.linspace(0.0, 2.0 * math.pi, 60, endpoint=False)
    rows = "\n".join(f"{10 * math.cos(a):.12f},{10 * math.sin(a):.12f}" for a in t)
    (tmp_path / "loop.csv").write_text("x,y\n" + rows + "\n")
    table = {"type": "waypoints", "file": str(tmp_path / "loop.csv"), "closed": True}
    length = build_road({**table, "s_start": 0.0}).length
    build_experiment(parse_config({"road": {**table, "s_start": length - 0.01}}))
    assert "beyond the end of the loop" in refused(
        {"road": {**table, "s_start": length + 1.0}}, build=True
    )


# -- 3. degenerate waypoint roads -------------------------------------------------------------


def waypoints(tmp_path: Path, name: str, text: str, closed: bool = False) -> str:
    """The one-line message of building a waypoint road from ``text``."""
    (tmp_path / name).write_text(text)
    table = {"type": "waypoints", "file": str(tmp_path / name), "closed": closed, "s_start": 0.0}
    with pytest.raises(ConfigError) as info:
        build_road(table)
    message = str(info.value)
    assert "\n" not in message
    prefix = f"[road] file = {str(tmp_path / name)!r}: {name}: "
    assert message.startswith(prefix), message
    return message[len(prefix) :]


@pytest.mark.parametrize("closed", [False, True])
def test_a_header_without_waypoints_or_with_one(tmp_path: Path, closed: bool) -> None:
    # before: "IndexError: boolean index did not match indexed array along axis 0"
    assert waypoints(tmp_path, "empty.csv", "x,y\n", closed) == (
        "line 1: a header and no waypoint (needs at least 2 distinct waypoints, got none)"
    )
    assert waypoints(tmp_path, "one.csv", "x,y\n1,2\n", closed) == (
        "line 2: needs at least 2 distinct waypoints, got 1"
    )


def test_a_closed_loop_of_two_waypoints(tmp_path: Path) -> None:
    assert waypoints(tmp_path, "two.csv", "x,y\n0,0\n10,0\n", closed=True) == (
        "line 3: a closed loop needs at least 3 distinct waypoints, got 2 (a loop of two "
        "doubles back on itself)"
    )


@pytest.mark.parametrize("closed", [False, True])
def test_a_path_that_doubles_back_is_a_cusp(tmp_path: Path, closed: bool) -> None:
    # open, before: "ValueError: lateral has shape (1, 1)"; closed: ran silently
    back = "x,y\n0,0\n10,0\n20,0\n10,0\n0,0\n"
    assert waypoints(tmp_path, "back.csv", back, closed) == (
        "line 4: (20, 0) is a cusp: the path turns by 180.000 deg there, more than 179 deg "
        "(the road doubles back on itself)"
    )
    nearly = "x,y\n0,0\n10,0\n20,0.01\n0,0.02\n-10,0\n"
    assert waypoints(tmp_path, "nearly.csv", nearly, closed).startswith(
        "line 4: (20, 0.01) is a cusp: the path turns by 179.914 deg there"
    )


def test_the_line_of_a_cusp_counts_blank_lines_and_dropped_duplicates(tmp_path: Path) -> None:
    text = "x,y\n\n0,0\n\n10,0\n10,0\n0,0\n"  # (10, 0) on lines 5 and 6 (a duplicate)
    assert waypoints(tmp_path, "blank.csv", text).startswith("line 5: (10, 0) is a cusp")


def test_a_hairpin_below_the_cusp_limit_is_a_road(tmp_path: Path) -> None:
    turn = math.radians(170.0)
    x, y = 10 + 10 * math.cos(math.pi - turn), 10 * math.sin(math.pi - turn)
    (tmp_path / "hairpin.csv").write_text(f"x,y\n0,0\n10,0\n{x!r},{y!r}\n")
    table = {"type": "waypoints", "file": str(tmp_path / "hairpin.csv"), "closed": False}
    assert build_road({**table, "s_start": 0.0}).length == pytest.approx(20.0)


def test_a_waypoint_beyond_a_continent(tmp_path: Path) -> None:
    assert waypoints(tmp_path, "far.csv", "x,y\n0,0\n1e300,0\n") == (
        "line 3: x = 1e+300, y = 0.0 must be in [-1e+07, 1e+07] m (a continent; at 1e7 m "
        "float64 resolves 2e-9 m, the accuracy the road projection needs)"
    )


def test_polyline_names_the_waypoint_at_fault() -> None:
    with pytest.raises(ValueError, match=r"^Polyline.points: waypoint 2: \(20, 0\) is a cusp") as e:
        Polyline(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [10.0, 0.0]]))
    assert e.value.index == 2  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="got none"):
        Polyline(np.zeros((0, 2)))


# -- 4. OpenDRIVE geometry that is wrong ------------------------------------------------------


def xodr(
    tmp_path: Path,
    name: str,
    *,
    length: str = "100",
    widths: str = '<width sOffset="0" a="3.5" b="0" c="0" d="0"/>',
    record: float = 50.0,
) -> Path:
    """One road 7 of two straight records of ``record`` m, lane -1 with ``widths``."""
    text = f"""<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="7" name="synthetic" length="{length}" junction="-1">
  <planView>
    <geometry s="0" x="0" y="0" hdg="0" length="{record}"><line/></geometry>
    <geometry s="{record}" x="{record}" y="0" hdg="0" length="{record}"><line/></geometry>
  </planView>
  <lanes><laneSection s="0"><center><lane id="0" type="none"/></center>
    <right><lane id="-1" type="driving">{widths}</lane></right></laneSection></lanes>
</road></OpenDRIVE>
"""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_width_that_dips_below_zero_inside_its_record_is_refused(tmp_path: Path) -> None:
    # 0.9 - 0.1 ds + 0.0025 ds^2: 0.9 m at both ends of its record, -0.1 m at ds = 20 m
    widths = '<width sOffset="0" a="0.9" b="-0.1" c="0.0025" d="0"/>'
    path = xodr(tmp_path, "dip.xodr", widths=widths)
    with pytest.raises(OpenDriveError) as info:
        read_opendrive(path)
    assert str(info.value) == (
        "dip.xodr: road 7: laneSection[0] lane -1: width[0] (sOffset = 0.0, a = 0.9, b = -0.1, "
        "c = 0.0025, d = 0.0) is -0.1 m at s = 20 m (ds = 20 m): a lane width must be >= 0 on "
        "the stations its record covers, s = 0 to 100 m (a negative width puts the lane's "
        "outer border on the other side of its inner one)"
    )


def test_the_minimum_of_a_cubic_width_is_found_analytically(tmp_path: Path) -> None:
    a, b, c, d = (
        0.8,
        -0.14,
        0.007,
        -1e-4,
    )  # -1e-4 (ds - 10)(ds - 20)(ds - 40): 0.8 m at 0, 0.2 m at 30
    ds = np.linspace(0.0, 30.0, 3_000_001)
    width = a + ds * (b + ds * (c + ds * d))
    lowest = float(width.min())
    assert lowest < -1e-3 and width[0] > 0 and width[-1] > 0
    widths = (
        f'<width sOffset="0" a="{a!r}" b="{b!r}" c="{c!r}" d="{d!r}"/>'
        '<width sOffset="30" a="3.5" b="0" c="0" d="0"/>'
    )
    with pytest.raises(OpenDriveError) as info:
        read_opendrive(xodr(tmp_path, "cubic.xodr", widths=widths))
    found = re.search(r"is (\S+) m at s = (\S+) m \(ds", str(info.value))
    assert found, str(info.value)
    assert float(found[1]) == pytest.approx(lowest, abs=1e-6)
    assert float(found[2]) == pytest.approx(float(ds[np.argmin(width)]), abs=1e-3)
    assert "s = 0 to 30 m" in str(info.value)


def test_a_later_width_record_that_ends_negative_and_a_tiny_dip(tmp_path: Path) -> None:
    widths = (
        '<width sOffset="0" a="3.5" b="0" c="0" d="0"/>'
        '<width sOffset="30" a="3.5" b="-0.1" c="0" d="0"/>'  # -3.5 m at s = 100 m
    )
    with pytest.raises(OpenDriveError, match=r"width\[1\] .* is -3\.5 m at s = 100 m"):
        read_opendrive(xodr(tmp_path, "later.xodr", widths=widths))
    # within JOIN_TOLERANCE (-0.5 mm): read as it is; a taper to exactly 0 also reads
    widths = '<width sOffset="0" a="-0.0005" b="0" c="0" d="0"/>'
    read_opendrive(xodr(tmp_path, "tiny.xodr", widths=widths))
    widths = '<width sOffset="0" a="3.5" b="-0.035" c="0" d="0"/>'
    read_opendrive(xodr(tmp_path, "taper.xodr", widths=widths))


@pytest.mark.parametrize(
    ("length", "expected"),
    [
        ("90", "attribute 'length' = 90.0 m falls short of the end of the planView at s = 100.0 m"),
        ("110", "attribute 'length' = 110.0 m exceeds the end of the planView at s = 100.0 m"),
    ],
)
def test_a_road_length_that_disagrees_with_the_planview_is_refused(
    tmp_path: Path, length: str, expected: str
) -> None:
    # before: length 90 silently cut the road at 90 m
    with pytest.raises(OpenDriveError) as info:
        read_opendrive(xodr(tmp_path, "length.xodr", length=length))
    assert str(info.value) == (
        f"length.xodr: road 7: {expected} (geometry[1] s + length) by 10 m; must agree within "
        "1.000 mm (max(1 mm, 1e-6 of the length))"
    )


def test_a_small_length_mismatch_warns_once_and_uses_the_geometry(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = xodr(tmp_path, "near.xodr", length="100.0005")
    line = (
        "near.xodr: road 7, s = 100.000 m: length mismatch 0.500 mm between attribute 'length' "
        "= 100.0005 m and the end of the planView (used as the length)"
    )
    with pytest.warns(OpenDriveWarning, match=re.escape(line)):
        road = read_opendrive(path).road("7")
    assert road.length == 100.0 and road.declared_length == 100.0005
    code, out, err = run(capsys, "roads", path)
    assert code == 0 and "length 100.000 m" in out and err == f"warning: {line}\n"
    code, out, err = run(capsys, "roads", path, "--strict")
    assert (code, out, err) == (2, "", f"utpp: error: {line}; refused by strict mode\n")
    # rounding (up to 1 um) is silent and keeps the attribute
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        road = read_opendrive(xodr(tmp_path, "round.xodr", length="100.0000001")).road("7")
    assert road.length == 100.0000001 and road.declared_length is None


def test_the_length_tolerance_grows_with_long_roads(tmp_path: Path) -> None:
    # 20 km: the tolerance is 1e-6 of the length, 2 cm, so a 1 cm mismatch only warns
    path = xodr(tmp_path, "long.xodr", length="20000.01", record=10000.0)
    with pytest.warns(OpenDriveWarning, match="length mismatch 10.000 mm"):
        assert read_opendrive(path).road("7").length == 20000.0
    with pytest.raises(OpenDriveError, match=r"by 0\.03 m; must agree within 0\.020 m \(max"):
        read_opendrive(xodr(tmp_path, "longer.xodr", length="20000.03", record=10000.0))


# -- 5. lane 0 is the centre lane; the reference line is named explicitly --------------------


def test_lane_0_is_shifted_by_the_lane_offset() -> None:
    # before: lane 0 gave t = 0 (the reference line) on every road
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    s = np.array([0.0, 150.0, 200.0, 400.0])
    offset = road.lane_offset(s)
    assert offset[2] == 3.5
    np.testing.assert_array_equal(road.lane_lateral_offset(s, 0), offset)
    np.testing.assert_array_equal(road.lane_lateral_offset(s, road.lane_chain(0)), offset)
    _, y, _, _ = road.lane_center(s, 0)
    np.testing.assert_allclose(y, offset, atol=1e-12)  # the reference line runs along x
    assert road.lane_chain(0).lane_ids == (0,) * 5


def test_the_reference_line_is_named_reference() -> None:
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    s = np.array([0.0, 200.0, 500.0])
    np.testing.assert_array_equal(road.lane_lateral_offset(s, "reference"), 0.0)
    chain = road.lane_chain("reference", 200.0)
    assert chain.reference and (chain.s_start, chain.s_end) == (0.0, 500.0)
    assert str(chain) == "reference line of road 1 (s = 0 to 500 m)"
    np.testing.assert_array_equal(road.lane_center(s, chain)[1], 0.0)
    with pytest.raises(ValueError, match="lane_id 'ref' must be an integer lane id or 'reference'"):
        road.lane_chain("ref")


def test_the_centre_lane_ends_where_the_lane_offset_jumps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # CARLA style: the offset jumps 0.6 m at a section start (a lane inserted next to the
    # centre lane); lane 0 has no <link>, so, like an unlinked lane, it ends there
    path = tmp_path / "jump.xodr"
    path.write_text(
        xodr(tmp_path, "base.xodr")
        .read_text()
        .replace(
            "<lanes>",
            '<lanes><laneOffset s="0" a="0" b="0" c="0" d="0"/>'
            '<laneOffset s="60" a="0.6" b="0" c="0" d="0"/>',
        )
        .replace(
            "</laneSection></lanes>",
            '</laneSection><laneSection s="60"><center><lane id="0" type="none"/></center>'
            '<right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/>'
            "</lane></right></laneSection></lanes>",
        )
    )
    road = read_opendrive(path).road("7")
    assert road.lane_chain(0).s_end == 60.0
    assert road.lane_chain(0, 70.0).s_start == 60.0
    assert road.lane_chain("reference").s_end == 100.0
    code, _, err = run(capsys, "roads", path, "--road", "7", "--lane", "0")
    assert code == 0
    assert err == (
        "note: jump.xodr: road 7: lane 0 ends at s = 60 m of 100 m: the lane offset jumps there "
        "(the centre lane has no links); the samples stop there\n"
    )


def test_config_lane_0_and_reference(tmp_path: Path) -> None:
    road = {"type": "opendrive", "file": str(TWO_PLUS_ONE), "s_start": 200.0}
    start = {"start_lateral": 0.0, **QUICK}
    centre = build_experiment(parse_config({"road": {**road, "lane_id": 0}, "simulation": start}))
    np.testing.assert_allclose(centre.start[:2], [200.0, 3.5], atol=1e-9)
    raw = {"road": {**road, "lane_id": "reference"}, "simulation": start}
    config = parse_config(raw)
    np.testing.assert_allclose(build_experiment(config).start[:2], [200.0, 0.0], atol=1e-9)
    assert 'lane_id = "reference"' in dump_config(config)
    assert refused({"road": {**road, "lane_id": "centre"}}) == (
        "[road] lane_id = 'centre': must be an integer or 'reference'"
    )


def test_roads_cli_lane_0_and_reference_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "0")
    assert code == 0 and out.startswith("road 1 '' (two_plus_one.xodr), lane 0 (centre lane): ")
    assert "lateral t       0 to 3.5 m from the reference line" in out
    code, out, _ = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--reference-line")
    assert code == 0 and out.startswith("road 1 '' (two_plus_one.xodr), reference line: ")
    assert "lateral t       0 to 0 m from the reference line" in out
    code, out, _ = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--reference-line", "--csv")
    table = np.array([[float(v) for v in row.split(",")] for row in out.splitlines()[1:]])
    assert code == 0 and np.all(table[:, 2] == 0.0) and table[-1, 0] == 500.0
    code, out, err = run(
        capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--reference-line", "--lane", "-1"
    )
    assert (code, out) == (2, "")
    assert err == (
        "utpp: error: --reference-line and --lane -1: give one of them (lane 0 is the centre "
        "lane, the reference line shifted by the laneOffset)\n"
    )


def test_plot_road_draws_the_reference_line_dashed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import utpp.viz.plotting

    figures = []
    save = utpp.viz.plotting.save_figure
    monkeypatch.setattr(
        utpp.viz.plotting, "save_figure", lambda fig, p: (figures.append(fig), save(fig, p))
    )
    out = tmp_path / "road.png"
    args = ("plot-road", TWO_PLUS_ONE, "--road", "1", "--lane", "-1", "--out", out)
    code, _, _ = run(capsys, *args, "--reference-line")
    assert code == 0 and out.exists()
    plan = figures[-1].axes[0]
    styles = {line.get_label(): line.get_linestyle() for line in plan.get_lines()}
    assert styles["reference line"] == "--" and styles["lane 0 (centre lane)"] == "-"
    assert [t.get_text() for t in plan.get_legend().get_texts()][:3] == [
        "reference line",
        "lane 0 (centre lane)",
        "lane -1 (driving)",
    ]
    code, _, _ = run(capsys, *args)
    labels = [line.get_label() for line in figures[-1].axes[0].get_lines()]
    assert code == 0 and "reference line" not in labels and "lane 0 (centre lane)" in labels


def test_a_batch_beyond_memory_is_refused_before_allocating(tmp_path, capsys):
    from utpp.controllers import PurePursuit
    from utpp.roads import Circle
    from utpp.sim.simulate import TooLargeError, simulate
    from utpp.vehicles.kinematic import Vehicle

    with pytest.raises(TooLargeError, match=r"runs = 1000000000, steps = 300: .* GiB"):
        simulate(
            Circle(0.0, 5.0, 5.0), PurePursuit(), Vehicle(), start=[0, 0.5, 0], dt=0.1,
            steps=300, runs=10**9,
        )  # fmt: skip
    config = tmp_path / "big.toml"
    config.write_text("[road]\ntype = 'circle'\n[simulation]\nruns = 1000000000\n")
    assert main(["simulate", str(config), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GiB are available" in err[0]
    assert not (tmp_path / "out").exists()
