"""Lanes followed by their links across lane sections, discontinuities found on reading, and
the exact derivatives and breakpoints of :class:`utpp.roads.curve.LaneCurve`."""

from __future__ import annotations

import csv
import io
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.roads.curve import LaneCurve
from utpp.roads.opendrive import (
    JOIN_TOLERANCE,
    KINK_TOLERANCE_DEG,
    LaneChain,
    OpenDriveError,
    OpenDriveWarning,
    Road,
    read_opendrive,
)
from utpp.sim.config import ConfigError, load_config
from utpp.sim.examples import MAPS
from utpp.sim.experiment import build_experiment
from utpp.viz import roads as roadtools

DATA = MAPS / "opendrive"
TWO_PLUS_ONE = DATA / "esmini" / "two_plus_one.xodr"
CURVES = DATA / "esmini" / "curves.xodr"
E6MINI = DATA / "esmini" / "e6mini.xodr"
PARKING = DATA / "esmini" / "parking_demo.xodr"
EX_LINE_SPIRAL_ARC = DATA / "asam" / "Ex_Line-Spiral-Arc.xodr"
TOWN03 = DATA / "carla" / "Town03.xodr"  # CARLA (MIT), copied with its licence
STEP = 0.5


def run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    return code, out, err


def csv_table(text: str) -> tuple[list[str], np.ndarray]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array([[float(cell) for cell in row] for row in rows[1:]])


def largest_step(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.hypot(np.diff(x), np.diff(y)).max())


def read_quietly(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveWarning)
        return read_opendrive(path)


# -- synthetic roads ------------------------------------------------------------------------

LANE = '<lane id="{id}" type="driving">{link}<width sOffset="0" a="{w}" b="0" c="0" d="0"/></lane>'


def lane(lane_id: int, width: float = 3.5, pred: int | None = None, succ: int | None = None):
    parts = [f'<predecessor id="{pred}"/>' if pred is not None else ""]
    parts.append(f'<successor id="{succ}"/>' if succ is not None else "")
    link = f"<link>{''.join(parts)}</link>" if any(parts) else ""
    return LANE.format(id=lane_id, link=link, w=width)


def section(s: float, *right: str) -> str:
    return (
        f'<laneSection s="{s}"><center><lane id="0" type="none"/></center>'
        f"<right>{''.join(right)}</right></laneSection>"
    )


def xodr(second: str = 'x="50" y="0" hdg="0"', lanes: str = "", road_id: str = "7") -> str:
    """One 100 m road of two 50 m lines; ``second`` places the second record."""
    lanes = lanes or section(0, lane(-1))
    return f"""<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="{road_id}" name="synthetic" length="100" junction="-1">
  <planView>
    <geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>
    <geometry s="50" {second} length="50"><line/></geometry>
  </planView>
  <lanes>{lanes}</lanes>
</road></OpenDRIVE>
"""


def write(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# -- centre lines that follow the links -----------------------------------------------------


def test_two_plus_one_lane_minus_1_is_continuous_in_the_csv(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # following the id, the centre line jumps 1.82 m at s = 125 m (lane -1 there is a new lane)
    code, out, err = run(
        capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "-1", "--csv", "--step", STEP
    )
    assert (code, err) == (0, "")
    header, table = csv_table(out)
    columns = dict(zip(header, table.T, strict=True))
    assert largest_step(columns["x"], columns["y"]) <= 1.5 * STEP
    assert columns["s"][0] == 0.0 and columns["s"][-1] == 500.0
    lane = roadtools.sample_lane(read_opendrive(TWO_PLUS_ONE).road("1"), -1, STEP)
    assert largest_step(lane.x, lane.y) <= 1.5 * STEP
    code, out, err = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "-1")
    assert (code, err) == (0, "")
    assert (
        "  lane ids        -1 in laneSection[0], -2 in laneSection[1..3], -1 in laneSection[4] "
        "(by lane links)\n"
    ) in out
    assert "  stations s      0 to 500 m (road length)\n" in out


def test_two_plus_one_csv_has_the_lane_id_of_each_row(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "-1", "--csv")
    assert code == 0
    header, table = csv_table(out)
    assert header == ["s", "x", "y", "heading", "curvature", "lane_id"]
    s, lane_id = table[:, 0], table[:, 5]
    expected = np.where((s >= 125.0) & (s < 375.0), -2, -1)
    np.testing.assert_array_equal(lane_id, expected)
    assert out.splitlines()[1].endswith(",-1")  # an integer, not -1.0
    # the right lane is straight: where the laneOffset moves the centre lane 3.5 m to the
    # left, the new lane -1 widens by as much between it and the centre lane
    np.testing.assert_allclose(table[:, 2], -1.75, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[:, 3], 0.0, rtol=0, atol=1e-12)


def test_a_carla_lane_renumbered_across_sections_is_continuous(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # Town03 road 127: lane -1 continues as -5 from its third lane section (lanes are inserted
    # between it and the centre lane); following the id, the centre line jumps 9.5 m.
    road = read_quietly(TOWN03).road("127")
    chain = road.lane_chain(-1)
    assert chain.lane_ids == (-1, -1, -5, -5, -5, -5)
    assert (chain.s_start, chain.s_end) == (0.0, road.length)
    lane = roadtools.sample_lane(road, -1, STEP)
    assert largest_step(lane.x, lane.y) <= 1.5 * STEP
    code, out, err = run(
        capsys, "roads", TOWN03, "--road", "127", "--lane", "-1", "--csv", "--step", STEP
    )
    assert code == 0
    _, table = csv_table(out)
    assert largest_step(table[:, 1], table[:, 2]) <= 1.5 * STEP
    assert set(table[:, 5]) == {-1.0, -5.0}
    # three planView joints of Town03 are 1.08-1.11 mm apart: one warning line each
    warned = [line for line in err.splitlines() if line.startswith("warning: Town03.xodr: ")]
    assert len(warned) == 3
    assert all(re.search(r"s = [\d.]+ m: planView gap 1\.\d{3} mm between", w) for w in warned)


def test_chains_of_two_plus_one() -> None:
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    assert road.lane_chain(-1).sections == ((0, -1), (1, -2), (2, -2), (3, -2), (4, -1))
    assert road.lane_chain(2).lane_ids == (2, 2, 1, 2, 2)
    # lane -1 of laneSection[1] starts with width 0 (no predecessor) and ends at 375 m
    appearing = road.lane_chain(-1, 150.0)
    assert appearing == LaneChain("1", ((1, -1), (2, -1), (3, -1)), 125.0, 375.0)
    assert road.lane_chain(-1, 125.0) == appearing  # a section starts at 125 m
    assert road.lane_chain(-2, 200.0) == road.lane_chain(-1)
    assert str(appearing) == "lane -1 -> -1 -> -1 of road 1 (laneSection[1..3], s = 125 to 375 m)"
    assert road.lane_chain(0).lane_ids == (0,) * 5
    with pytest.raises(ValueError, match=r"road 1: lane_id -2 is not in laneSection\[0\]"):
        road.lane_chain(-2)
    assert road.discontinuities == ()


def test_a_lane_without_successor_ends_there(capsys: pytest.CaptureFixture[str]) -> None:
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    chain = road.lane_chain(1)  # narrows to 0 in laneSection[1]; no successor
    assert chain.sections == ((0, 1), (1, 1)) and chain.s_end == 175.0
    lane = road.sample_lane(1, STEP)
    assert lane.s[-1] == 175.0 and len(lane) == 351
    curve = LaneCurve(road, 1)
    assert (curve.start, curve.length, curve.closed) == (0.0, 175.0, False)
    np.testing.assert_allclose(curve.point(175.0), road.lane_center(175.0, chain)[:2])
    code, out, err = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "1")
    assert code == 0
    assert "stations s      0 to 175 m (the lane's chain; the road is 500 m)" in out
    assert err == (
        "note: two_plus_one.xodr: road 1: lane 1 ends at s = 175 m of 500 m: laneSection[1] "
        "lane 1 has no successor in laneSection[2]; the samples stop there\n"
    )
    code, out, err = run(capsys, "roads", TWO_PLUS_ONE, "--road", "1", "--lane", "1", "--csv")
    assert code == 0 and float(out.splitlines()[-1].split(",")[0]) == 175.0
    assert err.count("\n") == 1 and "ends at s = 175 m" in err


def test_a_lane_that_begins_later_starts_its_curve_there() -> None:
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    curve = LaneCurve(road, -1, station=150.0)
    assert (curve.start, curve.length) == (125.0, 250.0)
    assert curve.chain == road.lane_chain(-1, 150.0)
    u = np.array([0.0, 10.0, 250.0])
    x, y, heading, _ = road.lane_center(u + 125.0, curve.chain)
    np.testing.assert_array_equal(curve.point(u), np.stack([x, y], -1))
    np.testing.assert_array_equal(curve.heading(u), heading)
    with pytest.raises(ValueError, match=r"s = 100.0 m is outside lane -1 -> -1 -> -1"):
        road.lane_center(100.0, curve.chain)
    sampled = road.sample_lane(curve.chain, 1.0)
    assert sampled.s[0] == 125.0 and sampled.s[-1] == 375.0 and sampled.lane_id == -1


def test_lanes_without_links_continue_only_where_they_join(tmp_path: Path) -> None:
    # neither section links its lanes: lane -1 joins (same width) and continues; lane -2
    # jumps 0.5 m at its outer border and ends there (no link, so no warning either)
    lanes = section(0, lane(-1), lane(-2, 2.0)) + section(60, lane(-1), lane(-2, 2.5))
    road = read_opendrive(write(tmp_path, xodr(lanes=lanes), "nolinks.xodr")).road("7")
    assert road.lane_chain(-1).sections == ((0, -1), (1, -1))
    assert road.lane_chain(-2).sections == ((0, -2),)
    assert road.lane_chain(-2).s_end == 60.0
    assert road.discontinuities == ()


# -- discontinuities ------------------------------------------------------------------------


def test_a_planview_gap_warns_and_strict_refuses_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, xodr('x="51" y="0" hdg="0"'), "gap.xodr")  # 1 m ahead of the end
    line = "gap.xodr: road 7, s = 50.000 m: planView gap 1.000 m between records 0 and 1"
    code, out, err = run(capsys, "roads", path)
    assert code == 0 and out.startswith("road 7 'synthetic'")
    assert err == f"warning: {line}\n"
    code, out, err = run(capsys, "roads", path, "--road", "7", "--lane", "-1", "--csv")
    assert code == 0 and err == f"warning: {line}\n"  # once per command
    code, out, err = run(capsys, "roads", path, "--strict")
    assert (code, out) == (2, "")
    assert err == f"utpp: error: {line}; refused by strict mode\n"
    figure = tmp_path / "road.png"
    code, out, err = run(capsys, "plot-road", path, "--road", "7", "--out", figure, "--strict")
    assert (code, out, err) == (2, "", f"utpp: error: {line}; refused by strict mode\n")
    assert not figure.exists()
    with pytest.warns(OpenDriveWarning, match=line):
        network = read_opendrive(path)
    [found] = network.discontinuities
    assert (found.road_id, found.s, found.kind) == ("7", 50.0, "planView gap")
    assert found.size == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(OpenDriveError, match="refused by strict mode"):
        read_opendrive(path, strict=True)


def test_a_heading_kink_of_one_degree_warns(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    path = write(tmp_path, xodr(f'x="50" y="0" hdg="{math.radians(1.0)!r}"'), "kink.xodr")
    code, _, err = run(capsys, "roads", path)
    assert code == 0
    assert err == (
        "warning: kink.xodr: road 7, s = 50.000 m: planView kink 1.000 deg between records "
        "0 and 1\n"
    )
    # within the tolerances: silent
    small = f'x="50.0009" y="0" hdg="{math.radians(0.9 * KINK_TOLERANCE_DEG)!r}"'
    assert read_opendrive(write(tmp_path, xodr(small), "small.xodr")).discontinuities == ()
    assert JOIN_TOLERANCE == 1e-3


def test_lane_offset_jumps_warn_except_at_a_lane_section_start(tmp_path: Path) -> None:
    offsets = (
        '<laneOffset s="0" a="0" b="0" c="0" d="0"/><laneOffset s="30" a="0.2" b="0" c="0" d="0"/>'
    )
    path = write(tmp_path, xodr(lanes=offsets + section(0, lane(-1))), "offset.xodr")
    [found] = read_quietly(path).discontinuities
    assert str(found) == (
        "road 7, s = 30.000 m: laneOffset jump 0.200 m between laneOffset records 0 and 1"
    )
    # CARLA style: at a section start the offset jumps by the width of a lane inserted next to
    # the centre lane, and the driving lane continues (linked -1 -> -2) without a jump
    offsets = (
        '<laneOffset s="0" a="0" b="0" c="0" d="0"/><laneOffset s="60" a="0.6" b="0" c="0" d="0"/>'
    )
    lanes = section(0, lane(-1, succ=-2)) + section(60, lane(-1, 0.6), lane(-2, pred=-1))
    road = read_opendrive(write(tmp_path, xodr(lanes=offsets + lanes), "carla.xodr")).road("7")
    assert road.discontinuities == ()
    assert road.lane_chain(-1).lane_ids == (-1, -2)
    s = np.array([59.999, 60.0])
    np.testing.assert_allclose(road.lane_lateral_offset(s, road.lane_chain(-1)), -1.75)


def test_a_linked_lane_border_that_jumps_warns(tmp_path: Path) -> None:
    lanes = section(0, lane(-1, succ=-1)) + section(60, lane(-1, 3.0, pred=-1))
    [found] = read_quietly(write(tmp_path, xodr(lanes=lanes), "border.xodr")).discontinuities
    assert str(found) == (
        "road 7, s = 60.000 m: lane border jump 0.500 m from laneSection[0] lane -1 to "
        "laneSection[1] lane -1"
    )


def test_config_accepts_strict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write(tmp_path, xodr('x="51" y="0" hdg="0"', road_id="1"), "gapcfg.xodr")
    body = '[road]\ntype = "opendrive"\nfile = "gapcfg.xodr"\nlane_id = -1\n{}'
    loose = load_config(write(tmp_path, body.format(""), "loose.toml"))
    build_experiment(loose)
    build_experiment(loose)
    _, err = capsys.readouterr()
    assert err == (
        "warning: gapcfg.xodr: road 1, s = 50.000 m: planView gap 1.000 m between records 0 and 1\n"
    )  # once per process, however often the road is built
    strict = load_config(write(tmp_path, body.format("strict = true\n"), "strict.toml"))
    assert strict.road["strict"] is True
    with pytest.raises(ConfigError, match=r"^\[road\] file = .*refused by strict mode$"):
        build_experiment(strict)
    with pytest.raises(ConfigError, match=r"\[road\] strict = 1"):
        load_config(write(tmp_path, body.format("strict = 1\n"), "bad.toml"))
    fine = write(tmp_path, body.format("strict = true\n").replace("gapcfg", "two"), "ok.toml")
    (tmp_path / "two.xodr").write_bytes(TWO_PLUS_ONE.read_bytes())
    assert build_experiment(load_config(fine)).road.length == 500.0


def test_config_names_the_lane_at_s_start(tmp_path: Path) -> None:
    (tmp_path / "two.xodr").write_bytes(TWO_PLUS_ONE.read_bytes())
    config = (
        '[road]\ntype = "opendrive"\nfile = "two.xodr"\nlane_id = -1\ns_start = 150.0\n'
        "[simulation]\nstart_lateral = 0.0\nsteps = 5\n"
    )
    experiment = build_experiment(load_config(write(tmp_path, config, "late.toml")))
    curve = experiment.road.curve
    assert (curve.start, curve.length) == (125.0, 250.0)  # the lane that begins at 125 m
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    expected = road.lane_center(150.0, road.lane_chain(-1, 150.0))
    np.testing.assert_allclose(experiment.start[:2], [expected[0], expected[1]], atol=1e-12)
    assert experiment.road.project(experiment.start[:2]) == pytest.approx(25.0, abs=1e-9)


# -- derivatives and breakpoints ------------------------------------------------------------

CURVES_TO_CHECK = [
    (CURVES, "1", -1, 0.0),
    (CURVES, "1", 3, 0.0),
    (E6MINI, "0", -1, 0.0),  # paramPoly3
    (PARKING, "1", 3, 0.0),  # piecewise-linear widths
    (PARKING, "100", -1, 0.0),  # sharp junction spirals
    (EX_LINE_SPIRAL_ARC, "1", -2, 0.0),
    (TWO_PLUS_ONE, "1", -1, 0.0),  # renumbered, cubic laneOffset and widths
    (TWO_PLUS_ONE, "1", 2, 0.0),
    (TWO_PLUS_ONE, "1", -1, 150.0),  # begins at 125 m
    (TWO_PLUS_ONE, "1", 0, 0.0),  # the centre lane: follows the cubic laneOffset
    (TWO_PLUS_ONE, "1", "reference", 0.0),  # the reference line itself
]


def lane_curve(path: Path, road_id: str, lane_id: int | str, station: float) -> LaneCurve:
    return LaneCurve(read_quietly(path).road(road_id), lane_id, station=station)


def away_from(breakpoints: np.ndarray, length: float, margin: float) -> np.ndarray:
    u = np.linspace(margin, length - margin, 97)
    return u[np.min(np.abs(u[:, None] - breakpoints[None, :]), axis=1) > margin]


@pytest.mark.parametrize(
    ("path", "road_id", "lane_id", "station"),
    CURVES_TO_CHECK,
    ids=lambda v: v.name if isinstance(v, Path) else str(v),
)
def test_derivatives_match_finite_differences_and_the_frame(
    path: Path, road_id: str, lane_id: int | str, station: float
) -> None:
    curve = lane_curve(path, road_id, lane_id, station)
    h = 1e-3
    u = away_from(curve.breakpoints(), curve.length, 10 * h)
    point, d1, d2 = curve.derivatives(u)
    assert point.shape == d1.shape == d2.shape == (u.size, 2)
    np.testing.assert_array_equal(point, curve.point(u))
    # c' against central differences of the point
    fd1 = (curve.point(u + h) - curve.point(u - h)) / (2 * h)
    np.testing.assert_allclose(d1, fd1, rtol=0, atol=1e-6 * np.abs(d1).max())
    # c'' against c'' = v' T + v^2 kappa N from the frame, v' by central differences
    _, heading, kappa, speed = curve.frame(u)
    dv = (curve.speed(u + h) - curve.speed(u - h)) / (2 * h)
    tangent = np.stack([np.cos(heading), np.sin(heading)], -1)
    normal = np.stack([-np.sin(heading), np.cos(heading)], -1)
    fd2 = dv[:, None] * tangent + (speed**2 * kappa)[:, None] * normal
    scale = max(float(np.abs(d2).max()), 1e-3)
    np.testing.assert_allclose(d2, fd2, rtol=0, atol=1e-6 * scale)
    # and the exact relations: heading, speed and curvature of the frame
    np.testing.assert_allclose(np.hypot(d1[:, 0], d1[:, 1]), speed, rtol=1e-14)
    turn = np.arctan2(d1[:, 1], d1[:, 0]) - heading
    np.testing.assert_allclose((turn + math.pi) % (2 * math.pi) - math.pi, 0.0, atol=1e-12)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    np.testing.assert_allclose(cross / speed**3, kappa, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("path", "road_id", "lane_id", "station"),
    CURVES_TO_CHECK,
    ids=lambda v: v.name if isinstance(v, Path) else str(v),
)
def test_breakpoints_cover_every_record_start(
    path: Path, road_id: str, lane_id: int | str, station: float
) -> None:
    curve = lane_curve(path, road_id, lane_id, station)
    road: Road = curve.road  # type: ignore[assignment]
    points = curve.breakpoints()
    assert points[0] == 0.0 and points[-1] == curve.length
    assert np.all(np.diff(points) > 0.0)
    s0, s1 = curve.chain.s_start, curve.chain.s_end
    inside = lambda values: [v - s0 for v in values if s0 <= v <= s1]  # noqa: E731
    expected = set(inside(record.s for record in road.geometries))
    # lane 0 is the centre lane (the reference line shifted by the laneOffset), so its
    # laneOffset records are breakpoints too; only the reference line has none
    if lane_id != "reference":
        expected |= set(inside(record.s for record in road.lane_offsets))
    if lane_id not in (0, "reference"):
        for j, i in curve.chain.sections:
            sec = road.lane_sections[j]
            expected |= set(inside([sec.s]))
            ends = [*(other.s for other in road.lane_sections[j + 1 : j + 2]), math.inf]
            for k in range(
                int(math.copysign(1, i)), i + int(math.copysign(1, i)), int(math.copysign(1, i))
            ):
                starts = (sec.s + w.s_offset for w in sec.lane(k).widths)
                expected |= set(inside(v for v in starts if v < ends[0]))
    assert expected <= set(points.tolist())
    assert set(points.tolist()) <= expected | {0.0, curve.length}


def test_breakpoints_of_two_plus_one() -> None:
    road = read_opendrive(TWO_PLUS_ONE).road("1")
    np.testing.assert_array_equal(
        LaneCurve(road, -1).breakpoints(), [0.0, 125.0, 175.0, 325.0, 375.0, 500.0]
    )
    # lane 0 is the centre lane: it follows the laneOffset records (at 125, 175, 325, 375 m
    # on this road); the reference line (lane 0 before) has only the planView's ends
    np.testing.assert_array_equal(
        LaneCurve(road, 0).breakpoints(), [0.0, 125.0, 175.0, 325.0, 375.0, 500.0]
    )
    np.testing.assert_array_equal(LaneCurve(road, "reference").breakpoints(), [0.0, 500.0])
    np.testing.assert_array_equal(LaneCurve(road, 1).breakpoints(), [0.0, 125.0, 175.0])
    np.testing.assert_array_equal(
        LaneCurve(road, -1, station=150.0).breakpoints(), [0.0, 50.0, 200.0, 250.0]
    )
    parking = LaneCurve(read_opendrive(PARKING).road("1"), 3)  # widths change at 13.35, 18.7
    assert {13.35, 18.7} <= set(parking.breakpoints().tolist())


def test_derivatives_at_a_breakpoint_are_those_of_the_record_starting_there() -> None:
    # lane 1 of two_plus_one narrows from s = 125 m on: t'' jumps from 0 to 0.0042 1/m there
    curve = LaneCurve(read_opendrive(TWO_PLUS_ONE).road("1"), 1)
    at = np.array([125.0])
    _, d1, d2 = curve.derivatives(at)
    _, d1_after, d2_after = curve.derivatives(at + 1e-9)
    np.testing.assert_allclose(d1, d1_after, atol=1e-9)
    np.testing.assert_allclose(d2, d2_after, atol=1e-9)
    np.testing.assert_allclose(d2, [[0.0, 0.0042]], rtol=1e-12)
    _, _, d2_before = curve.derivatives(at - 1e-9)
    np.testing.assert_array_equal(d2_before, [[0.0, 0.0]])


def test_lane_chain_validation() -> None:
    with pytest.raises(ValueError, match="consecutive lane sections"):
        LaneChain("1", ((0, -1), (2, -1)), 0.0, 10.0)
    with pytest.raises(ValueError, match="must not be empty"):
        LaneChain("1", (), 0.0, 10.0)
    with pytest.raises(ValueError, match="s_start <= s_end"):
        LaneChain("1", ((0, -1),), 5.0, 1.0)
    road = read_opendrive(CURVES).road("1")
    with pytest.raises(ValueError, match="does not belong to this road"):
        road.lane_center(1.0, LaneChain("2", ((0, -1),), 0.0, 10.0))


def test_one_sided_limits_survive_the_station_shift() -> None:
    # the lane that begins at 125 m: curve station 50 is road station 175, where laneSection[2]
    # starts; just below it the values of laneSection[1] (t'' = -0.0042 1/m), at it those of
    # laneSection[2] (t'' = 0), however start + u rounds
    curve = LaneCurve(read_opendrive(TWO_PLUS_ONE).road("1"), -1, station=150.0)
    below = np.nextafter(50.0, -np.inf)
    _, _, d2 = curve.derivatives(np.array([below, 50.0]))
    np.testing.assert_allclose(d2[:, 1], [-0.0042, 0.0], rtol=1e-9, atol=1e-15)
    for u in (below, 50.0 - 4 * np.spacing(50.0), 0.0, 250.0):
        s = curve._road_stations(np.array([u]))[0]
        assert (s < 175.0) == (u < 50.0) and 125.0 <= s <= 375.0
