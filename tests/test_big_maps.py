"""Big maps: streaming listing and one-road builds agree with the eager reader.

A synthetic map of 300 roads (``bench/big_map.py``'s generator at a small scale) is listed
one road at a time and simulated road by road; only the road a run uses is built.
"""

from __future__ import annotations

import importlib.util
import io
import warnings
from contextlib import redirect_stderr
from pathlib import Path

import pytest

from utpp.roads import opendrive
from utpp.roads.files import curve_from_table
from utpp.roads.opendrive import (
    OpenDriveError,
    OpenDriveWarning,
    read_opendrive,
    scan_opendrive,
    stream_roads,
)
from utpp.roads.opendrive import reader as odr_reader
from utpp.sim.examples import MAPS
from utpp.viz import roads as roadtools

ROOT = Path(__file__).resolve().parents[1]
DATA = MAPS / "opendrive"
XODR_FILES = sorted(DATA.rglob("*.xodr"))
ROADS = 300


def _bench():
    spec = importlib.util.spec_from_file_location("big_map", ROOT / "bench" / "big_map.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def big_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("big") / "big.xodr"
    return _bench().make_big_map(out, ROADS)


@pytest.fixture
def count_builds(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Ids of the roads built (``parse_road`` calls) while the test runs."""
    built: list[str] = []
    original = odr_reader.parse_road

    def counting(element, index, file):  # type: ignore[no-untyped-def]
        road = original(element, index, file)
        built.append(road.id)
        return road

    monkeypatch.setattr(odr_reader, "parse_road", counting)
    return built


def _eager(path: Path) -> opendrive.OpenDriveNetwork:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveWarning)
        return read_opendrive(path)


def test_big_map_is_well_formed(big_map: Path) -> None:
    network = _eager(big_map)
    assert network.road_ids == tuple(str(i) for i in range(1, ROADS + 1))
    assert opendrive.follow_successors(network, "1")[:3] == ["1", "2", "3"]


@pytest.mark.parametrize("path", [*XODR_FILES, None], ids=lambda p: "big" if p is None else p.name)
def test_stream_equals_eager(path: Path | None, big_map: Path) -> None:
    path = big_map if path is None else path
    network = _eager(path)
    assert tuple(stream_roads(path)) == network.roads
    lazy = scan_opendrive(path, warn=False)
    assert lazy.road_ids == network.road_ids
    assert lazy.built_ids == ()
    assert lazy.roads == network.roads


def test_one_road_request_builds_one_road(big_map: Path, count_builds: list[str]) -> None:
    eager = _eager(big_map)
    count_builds.clear()
    lazy = scan_opendrive(big_map, build=["150"], warn=False)
    assert count_builds == ["150"]
    assert lazy.built_ids == ("150",)
    assert lazy.road("150") == eager.road("150")
    assert lazy.road("150") is lazy.road("150")  # cached
    assert count_builds == ["150"]
    assert lazy.road("7") == eager.road("7")  # built on demand
    assert count_builds == ["150", "7"]
    assert "nowhere" not in lazy
    with pytest.raises(KeyError, match="available road ids: 1, 2, 3"):
        lazy.road("nowhere")


def test_simulated_road_is_the_only_one_built(big_map: Path, count_builds: list[str]) -> None:
    eager = _eager(big_map)
    count_builds.clear()
    table = {"type": "opendrive", "file": big_map, "road_id": "42", "lane_id": -1}
    curve = curve_from_table(table)
    assert count_builds == ["42"]
    assert curve.road == eager.road("42")
    with pytest.raises(ValueError, match="has no road 'x'; roads: 1, 2"):
        curve_from_table({**table, "road_id": "x"})
    with pytest.raises(ValueError, match=f"holds {ROADS} roads: give road_id"):
        curve_from_table({**table, "road_id": None})


def test_streaming_listing_equals_eager(big_map: Path, count_builds: list[str]) -> None:
    expected = roadtools.road_listing(_eager(big_map))
    count_builds.clear()
    assert roadtools.roads_command(big_map) == expected
    assert len(count_builds) == ROADS


@pytest.mark.parametrize("path", XODR_FILES, ids=lambda p: p.name)
def test_listing_reports_as_before(path: Path) -> None:
    eager_err, stream_err = io.StringIO(), io.StringIO()
    with redirect_stderr(eager_err):
        expected = roadtools.road_listing(roadtools.read_network(path))
    with redirect_stderr(stream_err):
        assert roadtools.stream_listing(path) == expected
    assert stream_err.getvalue() == eager_err.getvalue()
    if eager_err.getvalue():
        with pytest.raises(OpenDriveError) as eager:
            roadtools.read_network(path, strict=True)
        with pytest.raises(OpenDriveError) as stream:
            roadtools.stream_listing(path, strict=True)
        assert str(stream.value) == str(eager.value)


def test_built_road_is_checked(tmp_path: Path) -> None:
    """Discontinuity checks and validation run for the roads built, and only for them."""
    text = (DATA / "esmini" / "curves.xodr").read_text()
    road = _bench().ROAD.search(text.encode()).group(0).decode()
    broken = road.replace('x="', 'x="1', 2)  # moves the first two records: a planView gap
    bad = road.replace('length="', 'length="-', 1)
    head, _, tail = text.partition(road)
    path = tmp_path / "mixed.xodr"
    body = (
        broken.replace('id="', 'id="gap', 1)
        + road.replace('id="', 'id="ok', 1)
        + bad.replace('id="', 'id="bad', 1)
    )
    path.write_text(head + body + tail)
    ids = scan_opendrive(path, warn=False).road_ids
    gap_id, ok_id, bad_id = ids
    lazy = scan_opendrive(path, build=[ok_id], strict=True)
    assert lazy.warning_lines() == []
    with pytest.raises(OpenDriveError, match="refused by strict mode"):
        lazy.road(gap_id)
    with pytest.warns(OpenDriveWarning, match="planView"):
        scan_opendrive(path, build=[gap_id])
    with pytest.raises(OpenDriveError, match=f"road {bad_id}: attribute 'length'"):
        scan_opendrive(path, build=[bad_id], warn=False)
    with pytest.raises(OpenDriveError, match=f"road {bad_id}: attribute 'length'"):
        list(stream_roads(path))


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
]>
<OpenDRIVE><header/><road id="1" length="&lol2;"/></OpenDRIVE>"""
EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE r [<!ENTITY e SYSTEM "file:///etc/passwd">]>
<OpenDRIVE><header/><road id="&e;" length="1"/></OpenDRIVE>"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (BILLION_LAUGHS, "DTDs and entities are not allowed"),
        (EXTERNAL, "DTDs and entities are not allowed"),
        ("this is <not xml", "not well-formed XML"),
        ("<OpenDRIVE><header/>", "not well-formed XML"),
        ("<OpenDRIVE><header/></OpenDRIVE>", "no <road> records"),
        ("<Other><road id='1'/></Other>", "root element is <Other>, not <OpenDRIVE>"),
        (
            "<OpenDRIVE><road id='1' length='1'/><road id='1' length='1'/></OpenDRIVE>",
            "road 1: duplicate road id",
        ),
        ("<OpenDRIVE><road length='1'/></OpenDRIVE>", r"road\[0\] \(no id\)"),
    ],
)
def test_streaming_parser_is_safe(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.xodr"
    path.write_text(text)
    with pytest.raises(OpenDriveError, match=message):
        scan_opendrive(path)
    if "duplicate" in message:
        return  # streaming builds each road: these roads are malformed before that
    with pytest.raises(OpenDriveError, match=message):
        list(stream_roads(path))
    with pytest.raises(OpenDriveError, match=message):
        roadtools.stream_listing(path)


def test_listing_of_missing_file(tmp_path: Path) -> None:
    with pytest.raises(roadtools.RoadToolError, match="no such file"):
        roadtools.roads_command(tmp_path / "none.xodr")
    with pytest.raises(roadtools.RoadToolError, match="is a folder"):
        roadtools.roads_command(tmp_path)


def test_road_kept_for_the_same_file_content(tmp_path: Path, count_builds: list[str]) -> None:
    """A run builds its road more than once: the second build reuses the first, unless the
    file was rewritten."""
    path = tmp_path / "one.xodr"
    text = (DATA / "esmini" / "curves.xodr").read_text()
    path.write_text(text)
    table = {"type": "opendrive", "file": path, "road_id": None, "lane_id": -1}
    first = curve_from_table(table).road
    assert curve_from_table(table).road is first
    assert len(count_builds) == 1
    path.write_text(text.replace('<road name="', '<road name="x', 1))
    second = curve_from_table(table).road
    assert len(count_builds) == 2
    assert second.name == "x" + first.name
