"""CommonRoad lanelets: centre lines against commonroad-io, routes, tracking, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from utpp.errors import RouteError
from utpp.roads.commonroad import CommonRoadError, commonroad_polyline, read_commonroad
from utpp.sim.config import ConfigError, load_config
from utpp.sim.examples import MAPS
from utpp.sim.experiment import build_experiment

ROOT = Path(__file__).resolve().parents[1]
DATA = MAPS / "commonroad"
FILES = sorted(DATA.glob("*.xml"))
ROUTE = ["4", "74", "35", "40", "106", "21", "88", "32", "101", "15", "83", "2"]

crio = pytest.importorskip("commonroad.common.file_reader")


def _reference(path: Path) -> dict[str, np.ndarray]:
    scenario, _ = crio.CommonRoadFileReader(str(path)).open()
    return {str(ll.lanelet_id): ll.center_vertices for ll in scenario.lanelet_network.lanelets}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_centre_lines_match_commonroad_io(path):
    ref = _reference(path)
    network = read_commonroad(path)
    assert set(network.ids) == set(ref)
    for lanelet_id, centre in ref.items():
        mine = network.lanelet(lanelet_id).center
        assert mine.shape == centre[:, :2].shape  # end to end: every vertex
        assert np.max(np.hypot(*(mine - centre[:, :2]).T)) < 1e-3


def _write_scenario(path: Path, lanelets: list[tuple[int, np.ndarray, np.ndarray, list[int]]]):
    def bound(tag, v):
        pts = "".join(f"<point><x>{x:.17g}</x><y>{y:.17g}</y></point>" for x, y in v)
        return f"<{tag}>{pts}</{tag}>"

    body = "".join(
        f'<lanelet id="{i}">{bound("leftBound", left)}{bound("rightBound", right)}'
        + "".join(f'<successor ref="{s}"/>' for s in succ)
        + "<laneletType>urban</laneletType></lanelet>"
        for i, left, right, succ in lanelets
    )
    path.write_text(
        "<?xml version='1.0' encoding='UTF-8'?>"
        '<commonRoad timeStepSize="0.1" commonRoadVersion="2020a" author="t" affiliation="t" '
        'source="t" benchmarkID="ZAM_Random-1_1_T-1" date="2024-01-01">'
        "<location><geoNameId>-999</geoNameId><gpsLatitude>999</gpsLatitude>"
        "<gpsLongitude>999</gpsLongitude></location><scenarioTags><urban/></scenarioTags>"
        + body
        + "</commonRoad>"
    )


def _random_lanes(rng: np.random.Generator, count: int):
    """A chain of random curved lanelets of random widths, each starting where the previous
    one ends (bounds share the joint), with 3 to 30 vertices each."""
    out, x, y, h = [], 0.0, 0.0, 0.0
    for k in range(count):
        n = int(rng.integers(3, 31))
        steps = rng.uniform(0.5, 6.0, n - 1)
        turns = rng.normal(0.0, 0.08, n - 1)
        pts = [(x, y, h)]
        for ds, dh in zip(steps, turns, strict=True):
            h += dh
            x, y = x + ds * math.cos(h), y + ds * math.sin(h)
            pts.append((x, y, h))
        c = np.array(pts)
        nrm = np.column_stack((-np.sin(c[:, 2]), np.cos(c[:, 2])))
        left = c[:, :2] + rng.uniform(1.2, 2.2, n)[:, None] * nrm
        right = c[:, :2] - rng.uniform(1.2, 2.2, n)[:, None] * nrm
        if k:
            left[0], right[0] = out[-1][1][-1], out[-1][2][-1]
        out.append((k + 1, left, right, [k + 2] if k + 1 < count else []))
    return out


def test_unseen_random_maps_against_commonroad_io(tmp_path):
    rng = np.random.default_rng(20261216)
    for trial in range(5):
        path = tmp_path / f"random_{trial}.xml"
        lanes = _random_lanes(rng, 6)
        _write_scenario(path, lanes)
        ref = _reference(path)
        network = read_commonroad(path)
        for lanelet_id, centre in ref.items():
            assert np.max(np.abs(network.lanelet(lanelet_id).center - centre[:, :2])) < 1e-3
        # the route joins the centre lines without a seam: each joint vertex once
        ids = [str(i) for i, *_ in lanes]
        joined = network.route_centerline(ids)
        expected = np.concatenate([ref[ids[0]]] + [ref[i][1:] for i in ids[1:]])[:, :2]
        assert joined.shape == expected.shape
        assert np.max(np.abs(joined - expected)) < 1e-3
        line = commonroad_polyline(path, route=ids)
        piece = np.hypot(*np.diff(line.points, axis=0).T)
        assert piece.min() > 0.0  # no zero-length piece at a joint
        total = sum(network.lanelet(i).length for i in ids)
        assert line.length == pytest.approx(total, rel=1e-12)


def test_route_breaks_are_named():
    network = read_commonroad(DATA / "DEU_Starnberg-1_1_T-1.xml")
    with pytest.raises(
        RouteError, match=r"breaks after lanelet 4: 35 is not one of its successors"
    ):
        network.route_centerline(["4", "35"])
    with pytest.raises(RouteError, match="has no lanelet '999999'"):
        network.route_centerline(["4", "999999"])


def test_geometric_gap_is_refused(tmp_path):
    rng = np.random.default_rng(3)
    lanes = _random_lanes(rng, 2)
    i, left, right, succ = lanes[1]
    shift = np.array([0.0, 0.5])
    lanes[1] = (i, left + shift, right + shift, succ)
    path = tmp_path / "gap.xml"
    _write_scenario(path, lanes)
    with pytest.raises(RouteError, match=r"breaks between lanelet 1 and lanelet 2: .* 0\.5 m"):
        read_commonroad(path).route_centerline(["1", "2"])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<commonRoad><lanelet><leftBound/></lanelet></commonRoad>", "attribute 'id' missing"),
        (
            '<commonRoad><lanelet id="1"><leftBound><point><x>0</x><y>0</y></point>'
            "<point><x>a</x><y>0</y></point></leftBound></lanelet></commonRoad>",
            r"lanelet 1: leftBound point\[1\]: <x> 'a' is not a number",
        ),
        (
            '<commonRoad><lanelet id="1"><leftBound><point><x>0</x><y>0</y></point>'
            "<point><x>1</x><y>0</y></point></leftBound><rightBound><point><x>0</x><y>1</y>"
            "</point><point><x>1</x><y>1</y></point><point><x>2</x><y>1</y></point>"
            "</rightBound></lanelet></commonRoad>",
            "leftBound has 2 points and rightBound 3",
        ),
        ("<commonRoad></commonRoad>", "holds no <lanelet>"),
        ('<!DOCTYPE x [<!ENTITY a "b">]><commonRoad/>', "not a readable XML file"),
        ("<osm/>", "expected <commonRoad>"),
    ],
)
def test_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(CommonRoadError, match=match):
        read_commonroad(path)


def test_config_errors(tmp_path):
    base = f'[road]\ntype = "commonroad"\nfile = "{DATA / "ZAM_Tutorial-1_2_T-1.xml"}"\n'
    cases = {
        "": "lanelet_id: missing",
        'lanelet_id = "1"\nroute = ["1"]\n': "give only one of them",
        "route = []\n": "must be a non-empty array of ids",
        "route = [1.5]\n": r"route\[0\] = 1.5: must be an id",
        'lanelet_id = "1"\nsmoothing = -1.0\n': "smoothing = -1.0",
        'route_to = "1"\n': "route_to: unknown key for type 'commonroad'",
    }
    for extra, match in cases.items():
        path = tmp_path / "c.toml"
        path.write_text(base + extra)
        with pytest.raises(ConfigError, match=match):
            build_experiment(load_config(path))
    path = tmp_path / "c.toml"
    path.write_text(base + 'route = ["1", "2"]\n')
    with pytest.raises(ConfigError, match="breaks after lanelet 1"):
        build_experiment(load_config(path))


def test_cli_lists_and_exports(capsys):
    from utpp.cli import main

    path = DATA / "DEU_Starnberg-1_1_T-1.xml"
    assert main(["roads", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 91
    assert any(line.startswith("lanelet 4: ") and "successors: 74" in line for line in lines)
    assert main(["roads", str(path), "--road", "4", "--step", "0.5", "--csv"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "s,x,y,heading,curvature"
    data = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    lanelet = read_commonroad(path).lanelet("4")
    assert data[-1, 0] == pytest.approx(lanelet.length)
    np.testing.assert_allclose(data[[0, -1], 1:3], lanelet.center[[0, -1]], atol=1e-9)
    assert main(["roads", str(path), "--road", "nope"]) == 2
    assert "has no lanelet 'nope'" in capsys.readouterr().err
