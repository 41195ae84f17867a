"""Hostile maps and roads: positions beyond the shared coordinate range, curvatures and road
tables beyond what the compiled road model resolves, lanelet maps with broken records, and the
evaluation of lane ends at lane-section starts. Every refusal is one line naming the field,
the value and what was expected (exit 2 on the command line), before anything is written.

All maps here are generated; none needs a file outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.errors import MapError
from utpp.roads.commonroad import CommonRoadError, read_commonroad
from utpp.roads.opendrive import OpenDriveError, read_opendrive

RANGE = r"must be in \[-1e\+07, 1e\+07\] m \(a continent"


def run(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    return code, out, err


def xodr(
    tmp_path: Path,
    *,
    geometry: str = 's="0" x="0" y="0" hdg="0" length="100"',
    shape: str = "<line/>",
    length: str = "100",
    lanes: str = "",
    section: str = 's="0"',
    width: str = 'sOffset="0" a="3.5" b="0" c="0" d="0"',
    name: str = "hostile.xodr",
) -> Path:
    """One road 1 of one planView record, lane -1 of ``width``, ``lanes`` before the section."""
    text = f"""<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="1" length="{length}" junction="-1">
  <planView><geometry {geometry}>{shape}</geometry></planView>
  <lanes>{lanes}<laneSection {section}><center><lane id="0" type="none"/></center>
    <right><lane id="-1" type="driving"><width {width}/></lane></right></laneSection></lanes>
</road></OpenDRIVE>
"""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def experiment(tmp_path: Path, road: str, *, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(f"[road]\n{road}\n[simulation]\nsteps = 5\n", encoding="utf-8")
    return path


def refused_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path, config: Path) -> str:
    """``utpp simulate`` of ``config`` exits 2 with one line on stderr, writing nothing."""
    out = tmp_path / "out"
    code, _, err = run(capsys, "simulate", config, "--out", out)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert not out.exists()
    return err.strip()


# -- 8. positions beyond the shared coordinate range, in every map format -----------------------


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        (
            {"geometry": 's="0" x="1e300" y="0" hdg="0" length="100"'},
            rf"planView geometry\[0\] <line>: attribute 'x' = '1e300': {RANGE}",
        ),
        (
            {"geometry": 's="0" x="0" y="-2e7" hdg="0" length="100"'},
            rf"planView geometry\[0\] <line>: attribute 'y' = '-2e7': {RANGE}",
        ),
        (
            {"geometry": 's="0" x="0" y="0" hdg="0" length="1e300"', "length": "1e300"},
            r"road 1: attribute 'length' = '1e300': must be in \(0, 1e\+07\] m",
        ),
        (
            {"section": 's="1e300"'},
            r"laneSection\[0\]: attribute 's' = '1e300': must be in \[-0.001, 1e\+07\] m",
        ),
        (
            {"width": 'sOffset="0" a="1e300" b="0" c="0" d="0"'},
            r"lane -1: width\[0\]: attribute 'a' = '1e300': " + RANGE,
        ),
        (
            {"lanes": '<laneOffset s="0" a="1e300" b="0" c="0" d="0"/>'},
            r"laneOffset\[0\]: attribute 'a' = '1e300': " + RANGE,
        ),
        (
            # 1e3 m^-2 ds^3 reaches 1e9 m at the end of the road: the lane centre's offset
            {"lanes": '<laneOffset s="0" a="0" b="0" c="0" d="1e3"/>'},
            r"laneOffset\[0\] \(s = 0.0, a = 0.0, b = 0.0, c = 0.0, d = 1000.0\) reaches "
            r"1e\+09 m at s = 100 m: a lateral offset must stay within \[-1e\+07, 1e\+07\] m",
        ),
        (
            {"width": 'sOffset="0" a="3.5" b="0" c="0" d="1e5"'},
            r"laneSection\[0\] lane -1: width\[0\] \(sOffset = 0.0, a = 3.5, b = 0.0, c = 0.0, "
            r"d = 100000.0\) reaches 1e\+11 m at s = 100 m",
        ),
    ],
)
def test_opendrive_positions_beyond_the_range_are_refused(tmp_path, kwargs, expected):
    path = xodr(tmp_path, **kwargs)
    with pytest.raises(OpenDriveError, match=expected) as info:
        read_opendrive(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("shape", "geometry", "expected"),
    [
        # the polynomial's own coefficients put the road beyond the range
        (
            '<paramPoly3 aU="1e300" bU="1" cU="0" dU="0" aV="0" bV="0" cV="0" dV="0" '
            'pRange="arcLength"/>',
            's="0" x="0" y="0" hdg="0" length="100"',
            r"OpenDRIVE lane -1 of road 1 \(laneSection\[0\], s = 0 to 100 m\): the road reaches "
            rf"x = 1e\+300 at station 0 m: {RANGE}",
        ),
        # 1e10 u^3: a bend of 1e5 1/m and more, with the lane 1.75 m to its side (before: the
        # table halved every piece at the noise of the poly3's inversion, for minutes)
        (
            '<poly3 a="0" b="0" c="0" d="1e10"/>',
            's="0" x="0" y="0" hdg="0" length="100"',
            r"the compiled road misses the curve by .* m at station .* m, more than 1e-06 m",
        ),
        # every bend of the record rounded away at a heading of 1e300 rad
        (
            '<arc curvature="0.01"/>',
            's="0" x="0" y="0" hdg="1e300" length="100"',
            r"attribute 'hdg' = '1e300': must be in \[-10000, 10000\] rad",
        ),
    ],
)
def test_opendrive_records_whose_road_cannot_be_followed_exit_2_quickly(
    tmp_path, capsys, shape, geometry, expected
):
    import time

    path = xodr(tmp_path, shape=shape, geometry=geometry)
    config = experiment(tmp_path, f'type = "opendrive"\nfile = "{path}"\nlane_id = -1')
    began = time.perf_counter()
    message = refused_one_line(capsys, tmp_path, config)
    assert time.perf_counter() - began < 30.0
    assert re.search(expected, message), message


def test_opendrive_beyond_the_range_exits_2_in_one_line(tmp_path, capsys):
    path = xodr(tmp_path, geometry='s="0" x="1e300" y="0" hdg="0" length="100"')
    config = experiment(tmp_path, f'type = "opendrive"\nfile = "{path}"\nlane_id = -1')
    message = refused_one_line(capsys, tmp_path, config)
    assert re.search(rf"attribute 'x' = '1e300': {RANGE}", message), message


def test_opendrive_at_the_range_reads(tmp_path):
    path = xodr(tmp_path, geometry='s="0" x="-1e7" y="9999000" hdg="0" length="100"')
    road = read_opendrive(path).road("1")
    assert road.lane_center(np.array([50.0]), -1)[0][0] == pytest.approx(-1e7 + 50.0)


def _commonroad(path: Path, lanelets: list[tuple[str, list, list, list[str]]]) -> Path:
    def bound(tag, v):
        pts = "".join(f"<point><x>{x!r}</x><y>{y!r}</y></point>" for x, y in v)
        return f"<{tag}>{pts}</{tag}>"

    body = "".join(
        f'<lanelet id="{i}">{bound("leftBound", left)}{bound("rightBound", right)}'
        + "".join(f'<successor ref="{s}"/>' for s in succ)
        + "</lanelet>"
        for i, left, right, succ in lanelets
    )
    path.write_text(f"<?xml version='1.0'?><commonRoad>{body}</commonRoad>", encoding="utf-8")
    return path


def test_commonroad_and_waypoints_use_the_shared_range_message(tmp_path):
    far = _commonroad(
        tmp_path / "far.xml", [("1", [(0.0, 1.0), (1e300, 1.0)], [(0.0, -1.0), (1.0, -1.0)], [])]
    )
    with pytest.raises(CommonRoadError, match=rf"leftBound point\[1\]: <x> '1e\+300': {RANGE}"):
        read_commonroad(far)


def test_a_manoeuvre_file_beyond_the_range_exits_2(tmp_path, capsys):
    csv = tmp_path / "park.csv"
    csv.write_text("x,y,direction\n0,0,1\n5,0,1\n2e7,0,-1\n", encoding="utf-8")
    config = experiment(tmp_path, f'type = "maneuver"\nfile = "{csv}"')
    message = refused_one_line(capsys, tmp_path, config)
    assert re.search(rf"park.csv: line 4: x = 20000000.0, y = 0.0 {RANGE}", message), message


def _osm(path: Path, second: tuple[str, str] = ("49.0001", "8.4"), extra: str = "") -> Path:
    """One lanelet 100 of a left way 10 (nodes 1, 2) and a right way 11 (nodes 3, 4);
    node 2 at ``second`` (lat, lon), node 4 at the same latitude when it is a number."""
    lat, lon = second
    try:
        lat4 = repr(float(lat)) if abs(float(lat)) <= 90 else "49.0001"
    except ValueError:
        lat4 = "49.0001"
    path.write_text(
        f"""<?xml version='1.0' encoding='UTF-8'?>
<osm version='0.6'>
  <node id='1' lat='49.0' lon='8.4' />
  <node id='2' lat='{lat}' lon='{lon}' />
  <node id='3' lat='49.0' lon='8.40005' />
  <node id='4' lat='{lat4}' lon='8.40005' />
  <way id='10'><nd ref='1'/><nd ref='2'/><tag k='type' v='line_thin'/></way>
  <way id='11'><nd ref='3'/><nd ref='4'/><tag k='type' v='line_thin'/></way>
  <relation id='100'><member type='way' ref='10' role='left'/>
    <member type='way' ref='11' role='right'/><tag k='type' v='lanelet'/>
    <tag k='subtype' v='road'/><tag k='location' v='urban'/><tag k='one_way' v='yes'/>
  </relation>{extra}
</osm>
""",
        encoding="utf-8",
    )
    return path


@pytest.mark.parametrize(
    ("second", "expected"),
    [
        # lanelet2 reads a latitude it cannot parse as 0 (2,700 km south) and says nothing
        (("abc", "8.4"), r"node 2: lat = 'abc': must be a number of degrees in \[-90, 90\]"),
        (("49.0001", "nan"), r"node 2: lon = 'nan': must be a number of degrees in \[-180, 180\]"),
        (("1e300", "8.4"), r"node 2: lat = '1e300': must be a number of degrees in \[-90, 90\]"),
        # 14,000 km south of the origin after the projection
        (("-80", "8.4"), r"lanelet 100: centre line vertex \d at y = -1.4\d+e\+07: " + RANGE),
    ],
)
def test_lanelet2_nodes_beyond_the_range_are_refused(tmp_path, second, expected):
    pytest.importorskip("lanelet2")
    from utpp.roads.lanelet2 import Lanelet2Error, lanelet2_polyline

    path = _osm(tmp_path / "far.osm", second)
    with pytest.raises(Lanelet2Error, match=expected) as info:
        lanelet2_polyline(path, 49.0, 8.4, lanelet_id="100")
    assert "\n" not in str(info.value)


def test_lanelet2_parse_errors_keep_their_first_cause(tmp_path):
    pytest.importorskip("lanelet2")
    from utpp.roads.lanelet2 import Lanelet2Error, read_lanelet2

    path = _osm(tmp_path / "dangling.osm")
    text = path.read_text().replace("ref='11' role='right'", "ref='12' role='right'")
    path.write_text(text)
    with pytest.raises(Lanelet2Error) as info:
        read_lanelet2(path, 49.0, 8.4)
    message = str(info.value)
    assert message.startswith("dangling.osm: 2 parse error(s), first: Error reading primitive")
    assert "Relation has nonexistent member 12" in message and "\n" not in message


# -- 6. curvatures and road tables beyond what the compiled road model resolves ---------------

CURVATURE = r"must be in \[-1000, 1000\] 1/m \(a radius of at least 1 mm"


@pytest.mark.parametrize(
    ("shape", "expected"),
    [
        ('<arc curvature="1e6"/>', rf"<arc>: attribute 'curvature' = '1e6': {CURVATURE}"),
        (
            '<spiral curvStart="0" curvEnd="1e9"/>',
            rf"<spiral>: attribute 'curvEnd' = '1e9': {CURVATURE}",
        ),
        (
            '<spiral curvStart="-1e300" curvEnd="0"/>',
            rf"<spiral>: attribute 'curvStart' = '-1e300': {CURVATURE}",
        ),
    ],
)
def test_opendrive_curvatures_beyond_the_table_are_refused(tmp_path, capsys, shape, expected):
    path = xodr(tmp_path, shape=shape)
    with pytest.raises(OpenDriveError, match=expected):
        read_opendrive(path)
    config = experiment(tmp_path, f'type = "opendrive"\nfile = "{path}"\nlane_id = -1')
    assert re.search(expected, refused_one_line(capsys, tmp_path, config))


@pytest.mark.parametrize(
    ("segment", "expected"),
    [
        (
            'type = "arc"\nlength = 100.0\ncurvature = 1e6',
            rf"\[road.segments\[0\]\] curvature = 1000000.0: {CURVATURE}",
        ),
        (
            'type = "spiral"\nlength = 100.0\ncurv_start = 0.0\ncurv_end = 1e9',
            rf"\[road.segments\[0\]\] curv_end = 1000000000.0: {CURVATURE}",
        ),
    ],
)
def test_path_segment_curvatures_beyond_the_table_are_refused(tmp_path, capsys, segment, expected):
    config = experiment(tmp_path, f'type = "path"\n[[road.segments]]\n{segment}')
    assert re.search(expected, refused_one_line(capsys, tmp_path, config))


def test_segments_refuse_curvatures_beyond_the_table_too():
    from utpp.roads.segments import ArcSegment, SpiralSegment

    with pytest.raises(ValueError, match=rf"ArcSegment.curv = 1000000.0: {CURVATURE}"):
        ArcSegment(0.0, 0.0, 0.0, 100.0, 1e6)
    with pytest.raises(ValueError, match=rf"SpiralSegment.curv_end = -2000.0: {CURVATURE}"):
        SpiralSegment(0.0, 0.0, 0.0, 100.0, 0.0, -2e3)


@pytest.mark.parametrize(
    ("segments", "expected"),
    [
        # 10 km bending at the largest curvature: 1e7 rad of turning, pieces of < 0.5 rad
        ([("arc", 1e4, 1e3)], r"path of 1 segment \(10000 m\): its road table needs"),
        # 2,000 km of straight road: a million pieces of 2 m
        ([("line", 2e6, 0.0)], r"path of 1 segment \(2e\+06 m\): its road table needs"),
        # a near-arc spiral of 1e6 rad of turning (its curvature changes by 1e-9 1/m)
        ([("spiral", 1e3, 1e3)], r"turns by 1e\+06 rad"),
    ],
)
def test_a_road_whose_table_would_not_fit_is_refused_quickly(segments, expected):
    import time

    from utpp.roads.curve import CurveRoad, Path
    from utpp.roads.files import chain_segments
    from utpp.roads.table import MAX_PIECES

    pieces = [
        {"type": "arc", "length": length, "curvature": k}
        if kind == "arc"
        else {"type": "spiral", "length": length, "curv_start": k, "curv_end": k - 1e-9}
        if kind == "spiral"
        else {"type": "line", "length": length}
        for kind, length, k in segments
    ]
    began = time.perf_counter()
    with pytest.raises(ValueError, match=expected) as info:
        CurveRoad(Path(chain_segments((0.0, 0.0, 0.0), pieces)))
    assert time.perf_counter() - began < 10.0
    message = str(info.value)
    assert "\n" not in message
    if "its road table" in message:
        assert f"more than {MAX_PIECES:,} pieces" in message


def test_a_large_table_within_the_limit_builds_within_the_memory_bound():
    import resource

    from utpp.roads.curve import CurveRoad, Path
    from utpp.roads.segments import ArcSegment
    from utpp.roads.table import MAX_PIECES

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # 100 m at curvature 1e3: 1e5 rad of turning, about 6 pieces per radian
    road = CurveRoad(Path((ArcSegment(0.0, 0.0, 0.0, 60.0, 1e3),)))
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024  # MiB
    assert len(road.table.knots) - 1 <= MAX_PIECES and grown < 1024
    assert abs(float(road.lateral_offset(np.array([0.001, 0.001])))) < 1e-9  # on the circle


# -- 13. an explicit route drives its lanes in their direction of travel, as route_to does -----


def two_roads(tmp_path: Path, rule: str = "") -> Path:
    """Roads 1 (x 0..100) and 2 (x 100..200), 1's end linked to 2's start; lanes -1 and 1,
    each linked to the same lane of the other road. ``rule``: the roads' rule attribute."""

    def road(rid: str, x: float, link: str) -> str:
        lanes = "".join(
            f'<{side}><lane id="{k}" type="driving"><link>{link_lane(k)}</link>'
            f'<width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></{side}>'
            for side, k in (("left", 1), ("right", -1))
        )
        return (
            f'<road id="{rid}" length="100" junction="-1" {rule}><link>{link}</link>'
            f'<planView><geometry s="0" x="{x}" y="0" hdg="0" length="100"><line/></geometry>'
            f'</planView><lanes><laneSection s="0">{lanes}'
            '<center><lane id="0" type="none"/></center></laneSection></lanes></road>'
        )

    def link_lane(k: int) -> str:
        return f'<predecessor id="{k}"/><successor id="{k}"/>'

    text = (
        '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="6"/>'
        + road("1", 0.0, '<successor elementType="road" elementId="2" contactPoint="start"/>')
        + road("2", 100.0, '<predecessor elementType="road" elementId="1" contactPoint="end"/>')
        + "</OpenDRIVE>"
    )
    path = tmp_path / "two.xodr"
    path.write_text(text, encoding="utf-8")
    return path


def test_an_explicit_route_against_its_lanes_direction_is_refused(tmp_path, capsys):
    from utpp.roads.opendrive import RouteNetwork

    routes = RouteNetwork(read_opendrive(two_roads(tmp_path)))
    with pytest.raises(MapError) as info:
        routes.route(["2", "1"], -1)
    assert str(info.value) == (
        "route: lane -1 of road 2 is driven in +s (right of the centre line, right-hand "
        "traffic), but road 1 is linked to the start of road 2: the route would drive the "
        "lane against its direction of travel; give lane_id = 1 (the lane driven toward "
        "road 1) or the roads in driving order"
    )
    # the lanes driven their way, and route_to agrees with route
    assert [leg.forward for leg in routes.route(["2", "1"], 1)] == [False, False]
    assert [leg.forward for leg in routes.route(["1", "2"], -1)] == [True, True]
    assert routes.shortest_route("2", 1, "1") == routes.route(["2", "1"], 1)
    assert routes.shortest_route("1", -1, "2") == routes.route(["1", "2"], -1)
    config = experiment(
        tmp_path,
        f'type = "opendrive"\nfile = "{tmp_path / "two.xodr"}"\nlane_id = -1\nroute = ["2", "1"]',
    )
    assert "against its direction of travel" in refused_one_line(capsys, tmp_path, config)


def test_left_hand_traffic_roads_drive_their_left_lanes_forward(tmp_path):
    from utpp.roads.opendrive import RouteNetwork

    routes = RouteNetwork(read_opendrive(two_roads(tmp_path, rule='rule="LHT"')))
    assert [leg.forward for leg in routes.route(["1", "2"], 1)] == [True, True]
    assert [leg.forward for leg in routes.route(["2", "1"], -1)] == [False, False]
    assert routes.shortest_route("2", -1, "1") == routes.route(["2", "1"], -1)
    with pytest.raises(MapError, match=r"left of the centre line, left-hand traffic"):
        routes.route(["2", "1"], 1)
    path = tmp_path / "bad_rule.xodr"
    path.write_text((tmp_path / "two.xodr").read_text().replace('"LHT"', '"left"', 1))
    with pytest.raises(OpenDriveError, match=r"road 1: attribute 'rule' must be RHT or LHT"):
        read_opendrive(path)


# -- CommonRoad lanelets that make no road -----------------------------------------------------


def _straight(x0: float, x1: float) -> tuple[list, list]:
    xs = np.linspace(x0, x1, 5)
    return [(float(x), 1.0) for x in xs], [(float(x), -1.0) for x in xs]


def test_a_dangling_commonroad_link_is_refused(tmp_path):
    left, right = _straight(0.0, 10.0)
    path = _commonroad(tmp_path / "dangling.xml", [("1", left, right, ["7"])])
    with pytest.raises(CommonRoadError) as info:
        read_commonroad(path)
    assert str(info.value) == (
        "dangling.xml: lanelet 1: <successor ref='7'>: the file has no lanelet 7 (lanelets: 1)"
    )


def test_a_self_intersecting_commonroad_lanelet_is_refused(tmp_path):
    # a loop: the centre line crosses itself between its vertices 0-1 and 3-4
    centre = [(0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (5.0, 5.0), (5.0, -5.0)]
    left = [(x, y + 0.1) for x, y in centre]
    right = [(x, y - 0.1) for x, y in centre]
    path = _commonroad(tmp_path / "loop.xml", [("3", left, right, [])])
    with pytest.raises(
        CommonRoadError,
        match=r"^loop.xml: lanelet 3: its centre line crosses "
        r"itself: piece 0 \(vertices 0-1\) and piece 3 \(vertices 3-4\) meet at "
        r"\(5, 0\)",
    ):
        read_commonroad(path)


def test_the_bundled_commonroad_files_have_no_dangling_links_or_crossings():
    from utpp.sim.examples import MAPS

    for path in sorted((MAPS / "commonroad").glob("*.xml")):
        assert read_commonroad(path).ids


# -- a lane that ends where a lane section starts is evaluated at its end in its own section ---

LANE_END = """<?xml version="1.0"?>
<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="1" length="100" junction="-1">
  <planView><geometry s="0" x="0" y="0" hdg="0" length="100"><line/></geometry></planView>
  <lanes>
    <laneOffset s="0" a="0" b="0" c="0" d="0"/>
    <laneOffset s="50" a="7" b="0.01" c="0" d="0"/>
    <laneSection s="0"><center><lane id="0" type="none"/></center>
      <right>
        <lane id="-1" type="driving"><link><successor id="-1"/></link>
          <width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
        <lane id="-2" type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
      </right></laneSection>
    <laneSection s="50"><center><lane id="0" type="none"/></center>
      <right>
        <lane id="-1" type="driving"><link><predecessor id="-1"/></link>
          <width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>
      </right></laneSection>
  </lanes>
</road></OpenDRIVE>
"""


def test_a_lane_ending_at_a_section_start_keeps_its_own_lane_offset_at_its_end(tmp_path):
    # CARLA style: the lane offset jumps by 7 m where the next section starts (Town04 road
    # 663 lane -2 and others); lane -2 ends there. Before, its last point was evaluated with
    # the next section's laneOffset record: 7 m off, at y = 1.75 instead of -5.25
    from utpp.roads.curve import CurveRoad, LaneCurve

    path = tmp_path / "lane_end.xodr"
    path.write_text(LANE_END, encoding="utf-8")
    road = read_opendrive(path, warn=False).road("1")
    curve = LaneCurve(road, -2)
    assert curve.length == 50.0
    s = np.array([0.0, 25.0, np.nextafter(50.0, 0.0), 50.0])
    np.testing.assert_array_equal(curve.point(s)[:, 1], -5.25)
    x, y, heading, curvature = road.lane_center(np.array([50.0]), curve.chain)
    assert (x[0], y[0], heading[0], curvature[0]) == (50.0, -5.25, 0.0, 0.0)
    assert road.sample_lane(curve.chain, 1.0).y[-1] == -5.25
    assert CurveRoad(curve, "osculating").waypoints[-1].tolist() == [50.0, -5.25]
    # the centre lane's chain ends at the jump too, at its own offset (0 m); lane -1, which
    # continues, takes the new record from s = 50 m on
    centre = LaneCurve(road, 0)
    assert centre.length == 50.0 and centre.point(np.array([50.0]))[0].tolist() == [50.0, 0.0]
    through = road.lane_chain(-1, 0.0)
    assert through.s_end == 100.0
    assert road.lane_center(np.array([50.0]), through)[1][0] == pytest.approx(7.0 - 1.75)


# -- variants: degenerate lanelets, huge waypoint counts ---------------------------------------


def test_a_degenerate_commonroad_lanelet_names_the_lanelet(tmp_path, capsys):
    path = _commonroad(
        tmp_path / "dot.xml", [("5", [(0.0, 1.0), (0.0, 1.0)], [(0.0, -1.0), (0.0, -1.0)], [])]
    )
    config = experiment(tmp_path, f'type = "commonroad"\nfile = "{path}"\nlanelet_id = "5"')
    message = refused_one_line(capsys, tmp_path, config)
    assert message.endswith(
        "dot.xml: lanelet 5: centre line: needs at least 2 distinct waypoints, got 1"
    ), message


def test_a_waypoint_file_too_long_for_a_table_stops_reading(tmp_path, capsys):
    from utpp.roads.table import MAX_PIECES

    csv = tmp_path / "long.csv"
    rows = "".join(f"{0.1 * i:.1f},0\n" for i in range(MAX_PIECES + 5))
    csv.write_text("x,y\n" + rows, encoding="utf-8")
    config = experiment(tmp_path, f'type = "waypoints"\nfile = "{csv}"')
    message = refused_one_line(capsys, tmp_path, config)
    assert f"long.csv: line {MAX_PIECES + 3}: more than 524,289 waypoints" in message, message


def test_a_polyline_with_more_breakpoints_than_a_table_holds_is_refused():
    from utpp.roads.curve import CurveRoad, Polyline
    from utpp.roads.table import MAX_PIECES, RoadTableError

    x = np.arange(MAX_PIECES + 2, dtype=np.float64) * 0.01
    with pytest.raises(RoadTableError, match=r"^polyline of 524,290 waypoints \(5242.89 m\): its "):
        CurveRoad(Polyline(np.column_stack((x, np.zeros_like(x)))))
