"""``utpp roads`` and ``utpp plot-road`` on the OpenDRIVE files in data/opendrive."""

from __future__ import annotations

import csv
import io
import math
import re
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.roads.opendrive import read_opendrive
from utpp.sim.examples import MAPS
from utpp.viz import road_figure
from utpp.viz import roads as roadtools
from utpp.viz.plotting import road_lanes_figure

DATA = MAPS / "opendrive"
XODR_FILES = sorted(DATA.rglob("*.xodr"))
CURVES = DATA / "esmini" / "curves.xodr"
VELODROME = DATA / "esmini" / "velodrome.xodr"
PARKING = DATA / "esmini" / "parking_demo.xodr"
EX_LINE_SPIRAL_ARC = DATA / "asam" / "Ex_Line-Spiral-Arc.xodr"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

# one road whose second lane section adds lane -2 (lane -2 is not on the whole road)
TWO_SECTIONS = """<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="s2" name="two sections" length="100" junction="-1">
  <planView>
    <geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>
    <geometry s="50" x="50" y="0" hdg="0" length="50"><arc curvature="0.01"/></geometry>
  </planView>
  <lanes>
    <laneSection s="0">
      <center><lane id="0" type="none"/></center>
      <right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
      </right>
    </laneSection>
    <laneSection s="60">
      <center><lane id="0" type="none"/></center>
      <right><lane id="-1" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
        <lane id="-2" type="sidewalk"><width sOffset="0" a="2" b="0" c="0" d="0"/></lane>
      </right>
    </laneSection>
  </lanes>
</road></OpenDRIVE>
"""


def run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    return code, out, err


def xml_roads(path: Path) -> list[ET.Element]:
    """The <road> elements of a file, read independently of utpp (the files are trusted)."""
    return [element for element in ET.parse(path).getroot() if element.tag == "road"]


def xml_record_counts(road: ET.Element) -> Counter[str]:
    geometries = road.find("planView").findall("geometry")  # type: ignore[union-attr]
    return Counter(child.tag for geometry in geometries for child in geometry)


def parse_csv(text: str) -> tuple[list[str], np.ndarray]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array([[float(cell) for cell in row] for row in rows[1:]])


# -- listing --------------------------------------------------------------------------------


def test_listing_of_curves(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "roads", CURVES)
    assert (code, err) == (0, "")
    [line] = out.splitlines()
    [road] = xml_roads(CURVES)
    counts = xml_record_counts(road)
    assert (counts["line"], counts["spiral"], counts["arc"]) == (2, 7, 4)
    assert sum(counts.values()) == 13
    length = float(road.get("length"))  # type: ignore[arg-type]
    assert length == pytest.approx(1154.4, abs=0.01)
    assert line.startswith(f"road {road.get('id')} 'unknown': length {length:.3f} m;")
    assert "records: line 2, arc 4, spiral 7, poly3 0, paramPoly3 0;" in line
    assert "lanes: 3 border, 2 border, 1 driving, 0 driving, -1 driving, -2 border, -3 border;" in (
        line
    )
    assert line.endswith("; junction -1")


@pytest.mark.parametrize("path", XODR_FILES, ids=lambda p: p.name)
def test_listing_has_one_line_per_road_matching_the_xml(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run(capsys, "roads", path)
    assert code == 0
    lines = out.splitlines()
    roads = xml_roads(path)
    assert len(lines) == len(roads)
    for line, road in zip(lines, roads, strict=True):
        match = re.fullmatch(
            r"road (\S+) '(.*)': length ([\d.]+) m; records: (.*); lanes: (.*); junction (\S+)",
            line,
        )
        assert match, line
        road_id, name, length, records, _, junction = match.groups()
        assert (road_id, name) == (road.get("id"), road.get("name", ""))
        assert float(length) == pytest.approx(float(road.get("length")), abs=5e-4)  # type: ignore[arg-type]
        assert junction == road.get("junction")
        listed = dict(item.split(" ") for item in records.split(", "))
        assert list(listed) == list(roadtools.RECORD_KINDS)
        expected = xml_record_counts(road)
        assert {kind: int(n) for kind, n in listed.items() if int(n)} == dict(expected)


def test_listing_shows_each_lane_section_when_they_differ(tmp_path: Path) -> None:
    path = tmp_path / "two.xodr"
    path.write_text(TWO_SECTIONS)
    line = roadtools.road_listing(read_opendrive(path))
    assert line.count("\n") == 1
    assert "lanes: s=0: 0 none, -1 driving | s=60: 0 none, -1 driving, -2 sidewalk;" in line


# -- one lane -------------------------------------------------------------------------------


def test_csv_of_a_lane_parses_back_and_matches_lane_center(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run(capsys, "roads", CURVES, "--road", "1", "--lane", "-1", "--csv")
    assert (code, err) == (0, "")
    header, table = parse_csv(out)
    # lane_id: the lane's id in each row's lane section (lanes are followed by their links)
    assert header == ["s", "x", "y", "heading", "curvature", "lane_id"]
    s, x, y, heading, curvature, lane_ids = table.T
    assert np.all(lane_ids == -1)  # one lane section
    length = float(xml_roads(CURVES)[0].get("length"))  # type: ignore[arg-type]
    assert s[0] == 0.0 and s[-1] == length
    np.testing.assert_allclose(np.diff(s[:-1]), 0.5, rtol=0, atol=1e-9)
    assert 0.0 < s[-1] - s[-2] <= 0.5
    assert np.isfinite(heading).all() and np.isfinite(curvature).all()
    road = read_opendrive(CURVES).road("1")
    cx, cy, _, _ = road.lane_center(s, -1)
    np.testing.assert_allclose(x, cx, rtol=0, atol=1e-9)
    np.testing.assert_allclose(y, cy, rtol=0, atol=1e-9)
    # 17 significant digits: the sampled values come back exactly
    lane = road.sample_lane(-1, 0.5)
    sampled = (lane.s, lane.x, lane.y, lane.heading, lane.curvature, lane.lane_ids)
    for column, values in zip(table.T, sampled, strict=True):
        np.testing.assert_array_equal(column, values)


def test_reference_line_csv_reproduces_the_published_points(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(capsys, "roads", EX_LINE_SPIRAL_ARC, "--road", "1", "--csv")  # lane 0
    assert code == 0
    _, table = parse_csv(out)
    lines = EX_LINE_SPIRAL_ARC.with_suffix(".reference.csv").read_text().splitlines()
    published = [
        row
        for row in csv.DictReader(line for line in lines if not line.startswith("#"))
        if float(row["t"]) == 0.0
    ]
    assert sorted(float(row["s"]) for row in published) == [0.0, 230.0]
    for row in published:
        [index] = np.flatnonzero(table[:, 0] == float(row["s"]))
        x, y = table[index, 1:3]
        assert abs(x - float(row["x"])) < 1e-9 and abs(y - float(row["y"])) < 1e-9, row


def test_lane_description(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "roads", CURVES, "--road", "1", "--lane", "-1")
    assert code == 0
    lane = read_opendrive(CURVES).road("1").sample_lane(-1, 0.5)
    assert out.startswith("road 1 'unknown' (curves.xodr), lane -1 (driving): 2310 samples")
    assert f"curvature       {lane.curvature.min():.6g} to {lane.curvature.max():.6g} 1/m" in out
    assert "lateral t       -1.535 to -1.535 m" in out
    assert len(out.splitlines()) < 12
    code, out, _ = run(capsys, "roads", CURVES, "--road", "1")
    # the default lane 0 is now the centre lane (the reference line shifted by the
    # laneOffset, none on this road); the reference line itself is --reference-line
    assert code == 0 and "lane 0 (centre lane)" in out
    code, out, _ = run(capsys, "roads", CURVES, "--road", "1", "--reference-line")
    assert code == 0 and "road 1 'unknown' (curves.xodr), reference line: " in out


def test_lanes_are_named_at_the_road_start(tmp_path: Path) -> None:
    # A lane id names the lane at s = 0 (and the lane is then followed by its links), so a
    # lane that only exists further on is refused; before lane links, a lane had to exist in
    # every lane section instead. Lane -1 has no <link> in either section: it continues as
    # lane -1 because both its borders join (the CARLA convention, see utpp.roads.opendrive).
    path = tmp_path / "two.xodr"
    path.write_text(TWO_SECTIONS)
    road = read_opendrive(path).road("s2")
    assert roadtools.lane_ids_on_road(road) == (0, -1)
    assert road_figure.default_plot_lanes(road) == [0, -1]
    with pytest.raises(roadtools.RoadToolError) as excinfo:
        roadtools.sample_lane(road, -2, 0.5)
    assert str(excinfo.value) == (
        "road s2: no lane -2 at s = 0 (laneSection[0]); lane ids at s = 0: 0, -1 "
        "(laneSection[0] at s = 0 m: 0, -1; laneSection[1] at s = 60 m: 0, -1, -2)"
    )
    assert len(roadtools.sample_lane(road, -1, 0.5)) == 201


def test_default_plot_lanes() -> None:
    assert road_figure.default_plot_lanes(read_opendrive(VELODROME).road("1")) == [0, -1, -2, -3]
    assert road_figure.default_plot_lanes(read_opendrive(PARKING).road("1")) == [0, 2, 1, -1]


# -- errors ---------------------------------------------------------------------------------

ERRORS = {
    "missing_file": (["roads", "{tmp}/nowhere.xodr"], ["nowhere.xodr: no such file"]),
    "not_xml": (["roads", "{bad}"], ["bad.xodr: not well-formed XML"]),
    "unknown_road": (["roads", CURVES, "--road", "7"], ["no road '7'", "road ids: 1"]),
    "unknown_lane": (
        ["roads", CURVES, "--road", "1", "--lane", "9", "--csv"],
        ["curves.xodr: road 1: no lane 9", "lane ids: 3, 2, 1, 0, -1, -2, -3"],
    ),
    "lane_not_integer": (["roads", CURVES, "--road", "1", "--lane", "x"], ["--lane x"]),
    "step_zero": (["roads", CURVES, "--road", "1", "--csv", "--step", "0"], ["--step 0", "> 0"]),
    "step_negative": (["roads", CURVES, "--road", "1", "--step", "-0.5"], ["--step -0.5"]),
    "step_nan": (["roads", CURVES, "--road", "1", "--step", "nan"], ["--step nan"]),
    "step_text": (["roads", CURVES, "--road", "1", "--step", "abc"], ["--step abc"]),
    "csv_without_road": (["roads", CURVES, "--csv"], ["--csv needs --road", "road ids: 1"]),
    "plot_missing_file": (
        ["plot-road", "{tmp}/nowhere.xodr", "--road", "1", "--out", "{out}"],
        ["nowhere.xodr: no such file"],
    ),
    "plot_not_xml": (
        ["plot-road", "{bad}", "--road", "1", "--out", "{out}"],
        ["bad.xodr: not well-formed XML"],
    ),
    "plot_unknown_road": (
        ["plot-road", CURVES, "--road", "x", "--out", "{out}"],
        ["no road 'x'", "road ids: 1"],
    ),
    "plot_unknown_lane": (
        ["plot-road", CURVES, "--road", "1", "--lane", "-1", "-4", "--out", "{out}"],
        ["road 1: no lane -4", "lane ids: 3, 2, 1, 0, -1, -2, -3"],
    ),
    "plot_step_zero": (
        ["plot-road", CURVES, "--road", "1", "--step", "0", "--out", "{out}"],
        ["--step 0"],
    ),
    "plot_step_negative": (
        ["plot-road", CURVES, "--road", "1", "--step", "-1", "--out", "{out}"],
        ["--step -1"],
    ),
    "plot_unknown_format": (
        ["plot-road", CURVES, "--road", "1", "--out", "{tmp}/fig/road.xyz"],
        ["road.xyz", "cannot write '.xyz' figures", ".png, "],
    ),
    "plot_no_extension": (
        ["plot-road", CURVES, "--road", "1", "--out", "{tmp}/fig/road"],
        ["needs a figure file extension"],
    ),
}


@pytest.mark.parametrize("case", ERRORS)
def test_errors_exit_2_with_one_line_and_write_nothing(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.xodr"
    bad.write_text("this is <not xml")
    template, expected = ERRORS[case]
    names = {"tmp": tmp_path, "bad": bad, "out": tmp_path / "fig" / "road.png"}
    args = [str(arg).format(**names) for arg in template]
    code, out, err = run(capsys, *args)
    assert code == 2
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith("utpp: error: "), err
    for part in expected:
        assert part in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["bad.xodr"]  # no figure, folder or temp


# -- figures --------------------------------------------------------------------------------


def test_plot_road_writes_png_for_curves_and_velodrome(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "curves.png"
    code, text, _ = run(capsys, "plot-road", CURVES, "--road", "1", "--lane", "-1", "--out", out)
    assert code == 0 and text == f"wrote {out}\n"
    nested = tmp_path / "figs" / "velodrome.png"
    code, _, _ = run(capsys, "plot-road", VELODROME, "--road", "1", "--out", nested, "--step", 2)
    assert code == 0
    for path in (out, nested):
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 20_000
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["curves.png", "figs", "velodrome.png"]


def test_figure_is_replaced_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import utpp.viz.plotting

    road = read_opendrive(CURVES).road("1")
    out = tmp_path / "road.png"
    out.write_bytes(b"old figure")

    def failing_save(fig, path: str) -> None:
        Path(path).write_bytes(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(utpp.viz.plotting, "save_figure", failing_save)
    with pytest.raises(roadtools.RoadToolError, match="cannot write: No space left on device"):
        road_figure.write_road_figure(road, [-1], out, step=5.0)
    assert out.read_bytes() == b"old figure"
    assert [p.name for p in tmp_path.iterdir()] == ["road.png"]
    monkeypatch.undo()
    road_figure.write_road_figure(road, [-1], out, step=5.0)
    assert out.read_bytes().startswith(PNG_MAGIC)
    assert [p.name for p in tmp_path.iterdir()] == ["road.png"]


def test_road_lanes_figure_panels() -> None:
    road = read_opendrive(VELODROME).road("1")
    lanes = [road.sample_lane(lane_id, 10.0) for lane_id in (0, -1)]
    fig = road_lanes_figure(lanes, ["ref", "lane -1"], title="velodrome")
    plan, curv = fig.axes
    assert plan.get_aspect() == 1.0
    assert [line.get_label() for line in curv.get_lines()[:2]] == ["ref", "lane -1"]
    np.testing.assert_array_equal(curv.get_lines()[1].get_ydata(), lanes[1].curvature)
    assert len(plan.collections) == 2  # one set of direction arrows per line
    assert math.isclose(float(plan.get_lines()[0].get_xdata()[0]), lanes[0].x[0])
