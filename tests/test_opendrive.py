"""Tests of utpp.roads.opendrive on the real road files of data/opendrive/ and broken copies."""

from __future__ import annotations

import csv
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from utpp.roads.opendrive import (
    OpenDriveError,
    OpenDriveNetwork,
    Road,
    follow_successors,
    read_opendrive,
)
from utpp.roads.segments import ArcSegment
from utpp.sim.examples import MAPS

DATA = MAPS / "opendrive"
# the small reference files; the CARLA town is exercised in tests/test_opendrive_links.py
XODR_FILES = sorted(p for p in DATA.rglob("*.xodr") if p.parent.name != "carla")
CURVES = DATA / "esmini" / "curves.xodr"
E6MINI = DATA / "esmini" / "e6mini.xodr"
PARKING = DATA / "esmini" / "parking_demo.xodr"
CIRCLE = DATA / "esmini" / "circle_300m.xodr"
EX_LINE_SPIRAL_ARC = DATA / "asam" / "Ex_Line-Spiral-Arc.xodr"

# Two laneOffset records injected into e6mini.xodr, which itself has none.
LANE_OFFSETS = (
    '<laneOffset s="0" a="0.5" b="0.01" c="-2e-5" d="1e-8"/>'
    '<laneOffset s="700" a="1.2" b="-0.004" c="1e-5" d="-3e-9"/>'
)


def read(path: Path) -> OpenDriveNetwork:
    return read_opendrive(path)


@pytest.fixture(scope="module")
def e6mini_with_lane_offset(tmp_path_factory: pytest.TempPathFactory) -> Road:
    text = E6MINI.read_text(encoding="utf-8").replace("<lanes>", "<lanes>" + LANE_OFFSETS, 1)
    path = tmp_path_factory.mktemp("xodr") / "e6mini_lane_offset.xodr"
    path.write_text(text, encoding="utf-8")
    return read(path).road("0")


# -- the published reference points ---------------------------------------------------------


def test_reference_points_of_ex_line_spiral_arc() -> None:
    road = read(EX_LINE_SPIRAL_ARC).road("1")
    lines = (DATA / "asam" / "Ex_Line-Spiral-Arc.reference.csv").read_text().splitlines()
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    assert len(rows) == 8
    for row in rows:
        s, t, x, y = (float(row[key]) for key in ("s", "t", "x", "y"))
        heading = road.reference_heading(s)
        normal = np.array([-np.sin(heading), np.cos(heading)])
        point = road.reference_point(s) + t * normal
        error = np.abs(point - [x, y]).max()
        assert error < 1e-9, f"s={s}, t={t}: ({point}) is {error:.3e} m from ({x}, {y})"


# -- every file -------------------------------------------------------------------------------


def test_all_data_files_are_found() -> None:
    names = {path.name for path in XODR_FILES}
    assert len(XODR_FILES) == 8  # two_plus_one.xodr added for lanes renumbered across sections
    assert {"curves.xodr", "e6mini.xodr", "parking_demo.xodr", "two_plus_one.xodr"} <= names


@pytest.mark.parametrize("path", XODR_FILES, ids=lambda path: path.name)
def test_every_file_parses_and_its_geometry_records_join(path: Path) -> None:
    network = read(path)
    assert network.roads
    gaps = []
    for road in network.roads:
        assert road.geometries[-1].end_s == pytest.approx(road.length, abs=1e-9)
        for i in range(len(road.geometries) - 1):
            current, following = road.geometries[i].segment, road.geometries[i + 1].segment
            distance = float(np.hypot(*(current.end_point - following.start_point)))
            turn = float(following.heading(0.0)) - current.end_heading
            turn = (turn + math.pi) % (2 * math.pi) - math.pi
            gaps.append((road.id, i, distance, turn))
    report = "; ".join(
        f"road {r} geometry[{i}]->[{i + 1}]: {d:.2e} m, {h:.2e} rad" for r, i, d, h in gaps
    )
    assert all(d < 2e-3 and abs(h) < 1e-6 for _, _, d, h in gaps), report


@pytest.mark.parametrize("path", XODR_FILES, ids=lambda path: path.name)
def test_every_lane_of_every_file_evaluates(path: Path) -> None:
    # each lane of the first section followed by its links, over the stations it covers (a
    # lane id need not exist in every section: two_plus_one.xodr renumbers and ends lanes)
    for road in read(path).roads:
        for lane_id in road.lane_sections[0].lane_ids:
            chain = road.lane_chain(lane_id)
            s = np.linspace(chain.s_start, chain.s_end, 50)
            x, y, heading, curvature = road.lane_center(s, chain)
            assert np.all(np.isfinite(np.stack([x, y, heading, curvature])))


def test_summary_of_curves() -> None:
    road = read(CURVES).road("1")
    summary = road.summary()
    assert summary.id == "1"
    assert summary.name == "unknown"
    assert summary.length == pytest.approx(1154.3994752564138)
    assert dict(summary.geometry_counts) == {"line": 2, "spiral": 7, "arc": 4}
    assert dict(summary.lanes) == {
        3: "border", 2: "border", 1: "driving", 0: "driving",
        -1: "driving", -2: "border", -3: "border",
    }  # fmt: skip
    assert "13 geometry records (2 line, 7 spiral, 4 arc)" in str(summary)


def test_road_records_of_parking_demo() -> None:
    network = read(PARKING)
    assert network.road_ids == ("1", "2", "3", "4", "100", "101", "102")
    road = network.road("1")
    assert road.successor is not None
    assert (road.successor.element_type, road.successor.element_id) == ("road", "2")
    assert road.successor.contact_point == "start"
    assert network.road("2").successor.element_type == "junction"  # type: ignore[union-attr]
    assert network.road("100").junction == "100"
    assert road.lane_sections[0].lane_ids == (3, 2, 1, 0, -1, -2, -3, -4, -5, -6, -7)
    widths = road.lane_sections[0].lane(3).widths  # type: ignore[union-attr]
    assert len(widths) == 13
    assert (widths[1].s_offset, widths[1].a, widths[1].b) == (13.35, 6.0, -1.0)


def test_parking_demo_spiral_with_equal_curvatures_is_an_arc() -> None:
    record = read(PARKING).road("100").geometries[1]
    segment = record.segment
    assert record.kind == "spiral"
    assert segment.curv_start == segment.curv_end == -0.18425292330779514  # type: ignore[attr-defined]
    arc = ArcSegment(segment.x0, segment.y0, segment.heading0, segment.length, segment.curv_start)  # type: ignore[attr-defined]
    s = np.linspace(0.0, segment.length, 9)
    np.testing.assert_allclose(segment.point(s), arc.point(s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(segment.curvature(s), -0.18425292330779514, rtol=1e-15)


def test_param_poly3_records_of_e6mini() -> None:
    road = read(E6MINI).road("0")
    kinds = [record.kind for record in road.geometries]
    assert kinds == ["paramPoly3"] * 16 + ["line"]
    assert {record.segment.p_range for record in road.geometries[:16]} == {"arcLength"}  # type: ignore[attr-defined]
    assert road.lane_offsets == ()


# -- reference line and lanes ---------------------------------------------------------------


def test_reference_line_dispatches_to_the_record_containing_s() -> None:
    road = read(CURVES).road("1")
    # s = 75 lies on the spiral 50..100 (curvature 0 -> 0.007): kappa = 0.007 * 25 / 50
    assert float(road.reference_curvature(75.0)) == pytest.approx(0.0035, abs=1e-15)
    # a record boundary belongs to the record starting there: the arc at s = 100
    assert float(road.reference_curvature(100.0)) == pytest.approx(0.007, abs=1e-15)
    assert float(road.reference_curvature(road.length)) == 0.0
    np.testing.assert_allclose(road.reference_point(0.0), [0.0, 0.0], atol=0)
    np.testing.assert_allclose(road.reference_point(50.0), [50.0, 0.0], atol=1e-12)
    assert road.reference_point(np.zeros((3, 4))).shape == (3, 4, 2)
    assert road.reference_speed(10.0) == 1.0


def test_lane_lateral_offsets_sum_the_widths() -> None:
    road = read(CURVES).road("1")  # widths 1: 3.07, 2: 5, 3: 6 on both sides
    s = np.array([0.0, 500.0, road.length])
    np.testing.assert_allclose(road.lane_lateral_offset(s, -1), -3.07 / 2)
    np.testing.assert_allclose(road.lane_lateral_offset(s, -2), -(3.07 + 5 / 2))
    np.testing.assert_allclose(road.lane_lateral_offset(s, 3), 3.07 + 5 + 6 / 2)
    np.testing.assert_allclose(road.lane_lateral_offset(s, 0), 0.0)
    np.testing.assert_array_equal(road.lane_offset(s), 0.0)


def test_lane_width_records_are_picked_by_s_offset() -> None:
    road = read(PARKING).road("1")
    # lane 3: width 6 - (ds - 13.35) from 13.35, 0.65 from 18.7; lane 2: 0 + (ds - 13.35)...
    s = np.array([0.0, 13.35, 15.0, 18.7, 60.0])
    width_3 = np.array([6.0, 6.0, 6.0 - 1.65, 0.65, 0.65])
    width_2 = np.array([0.0, 0.0, 1.65, 5.35, 5.35])
    expected = 3.25 + width_2 + width_3 / 2
    np.testing.assert_allclose(road.lane_lateral_offset(s, 3), expected, atol=1e-12)


def test_lane_offset_polynomials(e6mini_with_lane_offset: Road) -> None:
    road = e6mini_with_lane_offset
    s = np.array([0.0, 100.0, 699.0, 700.0, 1000.0])
    ds = np.array([0.0, 100.0, 699.0, 0.0, 300.0])
    first = 0.5 + 0.01 * ds - 2e-5 * ds**2 + 1e-8 * ds**3
    second = 1.2 - 0.004 * ds + 1e-5 * ds**2 - 3e-9 * ds**3
    expected = np.where(s < 700.0, first, second)
    np.testing.assert_allclose(road.lane_offset(s), expected, rtol=1e-14)
    # lane -1 (border, 2.6 m) is centred 1.3 m right of the shifted centre lane
    np.testing.assert_allclose(road.lane_lateral_offset(s, -1), expected - 1.3, rtol=1e-14)


def fourth_order_derivatives(values: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivative at the middle of 5-point rows spaced by ``h``."""
    m2, m1, _, p1, p2 = values.T
    first = (m2 - 8 * m1 + 8 * p1 - p2) / (12 * h)
    second = (-m2 + 16 * m1 - 30 * values[:, 2] + 16 * p1 - p2) / (12 * h * h)
    return first, second


def breakpoints(road: Road) -> np.ndarray:
    """Stations where a geometry, laneOffset, lane-section or width record starts."""
    points = [record.s for record in road.geometries] + [road.length]
    points += [record.s for record in road.lane_offsets]
    for section in road.lane_sections:
        points.append(section.s)
        points += [section.s + w.s_offset for lane in section.lanes for w in lane.widths]
    return np.array(points)


def check_lane_against_finite_differences(road: Road, lane_id: int) -> None:
    """Heading and curvature of lane_center versus 4th-order differences of (x, y)."""
    h = 0.05
    s = np.arange(3 * h, road.length - 3 * h, 0.731)
    s = s[np.min(np.abs(s[:, None] - breakpoints(road)[None, :]), axis=1) > 3 * h]
    stencil = s[:, None] + h * np.arange(-2, 3)
    x, y, heading, curvature = road.lane_center(stencil, lane_id)
    dx, ddx = fourth_order_derivatives(x, h)
    dy, ddy = fourth_order_derivatives(y, h)
    curvature_fd = (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3
    turn = (heading[:, 2] - np.arctan2(dy, dx) + math.pi) % (2 * math.pi) - math.pi
    scale = max(1e-3, float(np.abs(curvature).max()))
    curvature_error = float(np.abs(curvature[:, 2] - curvature_fd).max())
    assert curvature_error < 1e-7 * scale + 2e-9, (
        f"road {road.id} lane {lane_id}: curvature differs by up to {curvature_error:.2e} 1/m"
    )
    assert float(np.abs(turn).max()) < 1e-8


@pytest.mark.parametrize(
    ("path", "road_id", "lane_id"),
    [
        (CURVES, "1", -1),
        (CURVES, "1", 3),
        (E6MINI, "0", -1),
        (E6MINI, "0", 4),
        (PARKING, "1", 3),  # piecewise-linear widths
        (PARKING, "100", -1),  # sharp junction spirals
        (EX_LINE_SPIRAL_ARC, "1", -2),
    ],
    ids=lambda value: value.name if isinstance(value, Path) else str(value),
)
def test_lane_center_matches_finite_differences(path: Path, road_id: str, lane_id: int) -> None:
    check_lane_against_finite_differences(read(path).road(road_id), lane_id)


@pytest.mark.parametrize("lane_id", [-2, 0, 3])
def test_lane_center_with_lane_offset_matches_finite_differences(
    e6mini_with_lane_offset: Road, lane_id: int
) -> None:
    check_lane_against_finite_differences(e6mini_with_lane_offset, lane_id)


@pytest.mark.parametrize("lane_id", [-3, -1, 1, 2])
def test_constant_offset_on_an_arc_scales_the_curvature(lane_id: int) -> None:
    road = read(CIRCLE).road("1")
    s = np.linspace(0.0, road.length, 7)
    kappa = road.reference_curvature(s)
    t = road.lane_lateral_offset(s, lane_id)
    _, _, heading, curvature = road.lane_center(s, lane_id)
    np.testing.assert_allclose(curvature, kappa / (1 - t * kappa), rtol=1e-13)
    np.testing.assert_allclose(heading, road.reference_heading(s), atol=1e-15)
    # and on the 100 m arc (curvature 0.005) of curves.xodr
    curves = read(CURVES).road("1")
    s = np.linspace(760.0, 850.0, 5)
    t = curves.lane_lateral_offset(s, lane_id)
    np.testing.assert_allclose(curves.lane_center(s, lane_id)[3], 0.005 / (1 - 0.005 * t))


def test_lane_center_is_the_offset_point() -> None:
    road = read(CURVES).road("1")
    s = np.linspace(0.0, road.length, 31)
    x, y, _, _ = road.lane_center(s, -2)
    heading = road.reference_heading(s)
    expected = road.reference_point(s) - 5.57 * np.stack([-np.sin(heading), np.cos(heading)], -1)
    np.testing.assert_allclose(np.stack([x, y], -1), expected, atol=1e-12)


def test_sample_lane_ends_at_the_road_length() -> None:
    road = read(CURVES).road("1")
    lane = road.sample_lane(-1, 0.5)
    assert len(lane) == 2310
    assert lane.s[0] == 0.0
    assert lane.s[-1] == road.length
    np.testing.assert_allclose(np.diff(lane.s[:-1]), 0.5, rtol=0, atol=1e-12)
    assert 0.0 < lane.s[-1] - lane.s[-2] <= 0.5
    x, y, heading, curvature = road.lane_center(lane.s, -1)
    np.testing.assert_array_equal(lane.points, np.column_stack([x, y]))
    np.testing.assert_array_equal(lane.heading, heading)
    np.testing.assert_array_equal(lane.curvature, curvature)
    assert (lane.road_id, lane.lane_id) == ("1", -1)
    assert not lane.x.flags.writeable
    # a length that is a multiple of the step gets no duplicate end sample
    straight = read(DATA / "esmini" / "straight_500m.xodr").road("1").sample_lane(1, 0.5)
    assert len(straight) == 1001
    assert straight.s[-1] == 500.0


@pytest.mark.parametrize("step", [0.0, -1.0, math.nan, math.inf])
def test_sample_lane_rejects_bad_steps(step: float) -> None:
    road = read(CURVES).road("1")
    with pytest.raises(ValueError, match="step must be"):
        road.sample_lane(-1, step)


def test_out_of_domain_arguments_raise() -> None:
    road = read(CURVES).road("1")
    with pytest.raises(ValueError, match=r"^s must lie within"):
        road.reference_point([0.0, road.length + 1.0])
    with pytest.raises(ValueError, match=r"^s must be finite"):
        road.lane_center(math.nan, -1)
    with pytest.raises(ValueError, match=r"lane_id -4 is not in laneSection\[0\]"):
        road.lane_center(10.0, -4)


def test_lane_beyond_the_centre_of_curvature_raises(tmp_path: Path) -> None:
    text = document(
        minimal_road("7", shape='<arc curvature="-0.01"/>').replace('a="3.5"', 'a="250"')
    )
    road = read(write(tmp_path, text, "wide.xodr")).road("7")
    road.lane_center(40.0, -1)  # on the line: fine
    with pytest.raises(ValueError, match=r"lane_id -1 passes the centre of curvature.*s = 60.0 m"):
        road.lane_center([40.0, 60.0], -1)


def test_networks_pickle_for_worker_processes() -> None:
    network = read(E6MINI)
    copy = pickle.loads(pickle.dumps(network))
    assert copy == network
    s = np.linspace(0.0, network.road("0").length, 11)
    np.testing.assert_array_equal(
        copy.road("0").lane_center(s, -2), network.road("0").lane_center(s, -2)
    )


def test_missing_road_lists_available_ids() -> None:
    network = read(PARKING)
    with pytest.raises(KeyError, match=r"'7' not in parking_demo.xodr.*1, 2, 3, 4, 100, 101, 102"):
        network.road("7")


# -- links ----------------------------------------------------------------------------------


def minimal_road(road_id: str, links: str = "", shape: str = '<arc curvature="0.01"/>') -> str:
    return f"""
    <road id="{road_id}" name="r{road_id}" length="100" junction="-1">
        <link>{links}</link>
        <planView>
            <geometry s="0" x="0" y="0" hdg="0" length="50"><line/></geometry>
            <geometry s="50" x="50" y="0" hdg="0" length="50">{shape}</geometry>
        </planView>
        <lanes><laneSection s="0">
            <center><lane id="0" type="none"/></center>
            <right><lane id="-1" type="driving">
                <width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></right>
        </laneSection></lanes>
    </road>"""


def document(*roads: str) -> str:
    body = "".join(roads)
    return (
        f'<?xml version="1.0"?>\n<OpenDRIVE><header revMajor="1" revMinor="6"/>{body}</OpenDRIVE>'
    )


def write(tmp_path: Path, text: str, name: str = "broken.xodr") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_follow_successors_on_real_files() -> None:
    assert follow_successors(read(PARKING), "1") == ["1", "2"]  # then a junction
    assert follow_successors(read(CIRCLE), "1") == ["1"]  # loops onto itself
    assert follow_successors(read(CURVES), "1") == ["1"]  # no links


def test_follow_successors_drives_against_s_after_an_end_contact(tmp_path: Path) -> None:
    def link(kind: str, target: str, contact: str) -> str:
        return f'<{kind} elementType="road" elementId="{target}" contactPoint="{contact}"/>'

    text = document(
        minimal_road("a", link("successor", "b", "end")),
        minimal_road("b", link("successor", "a", "end") + link("predecessor", "c", "start")),
        minimal_road("c", link("successor", "a", "start")),
        minimal_road("d", '<successor elementType="road" elementId="nowhere"/>'),
    )
    network = read(write(tmp_path, text, "links.xodr"))
    assert follow_successors(network, "a") == ["a", "b", "c"]
    assert follow_successors(network, "d") == ["d"]


# -- malformed files ------------------------------------------------------------------------

BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol9 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
]>
<OpenDRIVE><header/><road id="1" length="&lol9;"/></OpenDRIVE>"""

BAD_PARAM_POLY3 = (
    '<paramPoly3 aU="0" bU="1" cU="0" dU="0" aV="0" bV="0" cV="0" dV="0" pRange="meters"/>'
)
MALFORMED = {
    "not_xml": ("this is <not xml", ["not well-formed XML"]),
    "entity_bomb": (BILLION_LAUGHS, ["DTD", "entities are not allowed"]),
    "missing_attribute": (
        document(minimal_road("7", shape="<arc/>")),
        ["road 7", "planView geometry[1] <arc>", "attribute 'curvature' missing"],
    ),
    "non_numeric_attribute": (
        document(minimal_road("7").replace('length="100"', 'length="abc"')),
        ["road 7", "attribute 'length' must be a number > 0, got 'abc'"],
    ),
    "non_numeric_shape_attribute": (
        document(minimal_road("7", shape='<spiral curvStart="0" curvEnd="1e-2x"/>')),
        ["road 7", "geometry[1] <spiral>", "'curvEnd' must be a finite number, got '1e-2x'"],
    ),
    "unknown_geometry_type": (
        document(minimal_road("7", shape='<clothoid a="1"/>')),
        ["road 7", "planView geometry[1]", "unknown geometry type <clothoid>"],
    ),
    "missing_road_id": (
        document(minimal_road("7").replace('id="7" ', "", 1)),
        ["road[0] (no id)", "attribute 'id' missing"],
    ),
    "bad_p_range": (
        document(minimal_road("7", shape=BAD_PARAM_POLY3)),
        ["road 7", "geometry[1] <paramPoly3>", "'pRange' must be one of"],
    ),
    "missing_width_attribute": (
        document(minimal_road("7").replace('sOffset="0" a="3.5"', 'sOffset="0"')),
        ["road 7", "laneSection[0]: <right> lane -1: width[0]", "attribute 'a' missing"],
    ),
    "lane_id_gap": (
        document(minimal_road("7").replace('lane id="-1"', 'lane id="-2"')),
        ["road 7", "laneSection[0]", "lane ids must be -1, -2, ... without gaps, got [-2]"],
    ),
    "gap_in_stations": (
        document(minimal_road("7").replace('geometry s="50"', 'geometry s="51"')),
        ["road 7", "planView geometry[1]", "attribute 's' = 51.0 does not follow"],
    ),
    "no_plan_view": (
        document(minimal_road("7").replace("planView", "planVue")),
        ["road 7", "<planView> missing"],
    ),
    "duplicate_road_id": (
        document(minimal_road("7"), minimal_road("7")),
        ["road 7", "duplicate road id"],
    ),
    "not_opendrive": ("<OpenSCENARIO/>", ["root element is <OpenSCENARIO>"]),
}


@pytest.mark.parametrize("case", MALFORMED)
def test_malformed_files_raise_one_error_naming_where(tmp_path: Path, case: str) -> None:
    text, expected = MALFORMED[case]
    path = write(tmp_path, text, f"{case}.xodr")
    with pytest.raises(OpenDriveError) as excinfo:
        read_opendrive(path)
    message = str(excinfo.value)
    assert isinstance(excinfo.value, ValueError)
    assert message.startswith(f"{case}.xodr: "), message
    assert "\n" not in message
    for part in expected:
        assert part in message, message


def test_a_minimal_valid_document_reads(tmp_path: Path) -> None:
    road = read(write(tmp_path, document(minimal_road("7")), "ok.xodr")).road("7")
    assert [record.kind for record in road.geometries] == ["line", "arc"]
    assert road.name == "r7"
    assert road.lane_sections[0].center.type == "none"  # type: ignore[union-attr]
    np.testing.assert_allclose(
        road.reference_point(100.0), [50 + 100 * math.sin(0.5), 100 * (1 - math.cos(0.5))]
    )
