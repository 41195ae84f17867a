"""Lanelet2 maps: centre lines against lanelet2's centerline, routing-graph checks, tracking."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from utpp.errors import RouteError
from utpp.roads.curve import CurveRoad
from utpp.roads.lanelet2 import Lanelet2Error, lanelet2_polyline, read_lanelet2
from utpp.sim.config import ConfigError, load_config
from utpp.sim.experiment import build_experiment

lanelet2 = pytest.importorskip("lanelet2")
from lanelet2.core import Lanelet, LaneletMap, LineString3d, Point3d, getId  # noqa: E402
from lanelet2.io import Origin  # noqa: E402
from lanelet2.projection import UtmProjector  # noqa: E402

from utpp.sim.examples import MAPS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MAP = MAPS / "lanelet2" / "mapping_example.osm"
ROUTE = ["45214", "45080", "45082", "45086", "45066", "45064", "45062", "45060", "45154"]


def _library_centerline(path: Path, lat: float, lon: float, lanelet_id: int) -> np.ndarray:
    """lanelet2's own centerline, loaded independently of utpp."""
    m = lanelet2.io.load(str(path), UtmProjector(Origin(lat, lon)))
    return np.array([[p.x, p.y] for p in m.laneletLayer[lanelet_id].centerline])


def _compiled_distance(points: np.ndarray, road: CurveRoad) -> float:
    """Largest distance [m] of the points from the compiled road (its table)."""
    return float(np.max(np.abs(road.lateral_offset(points))))


def test_route_centre_line_matches_lanelet2_end_to_end():
    line = lanelet2_polyline(MAP, 49.0, 8.4, route=ROUTE)
    road = CurveRoad(line)
    ends = []
    for k, lanelet_id in enumerate(ROUTE):
        ref = _library_centerline(MAP, 49.0, 8.4, int(lanelet_id))
        assert _compiled_distance(ref, road) < 1e-3
        ends.append((ref[0], ref[-1]))
        if k == 0:
            assert np.hypot(*(line.points[0] - ref[0])) < 1e-3  # starts at the first vertex
    assert np.hypot(*(line.points[-1] - ends[-1][1])) < 1e-3  # ends at the last one
    total = 0.0
    for lanelet_id in ROUTE:
        ref = _library_centerline(MAP, 49.0, 8.4, int(lanelet_id))
        total += float(np.sum(np.hypot(*np.diff(ref, axis=0).T)))
    assert line.length == pytest.approx(total, rel=1e-12)  # no seam added or lost
    assert line.length >= 150.0


def _random_map(path: Path, rng: np.random.Generator, lat: float, lon: float) -> list[int]:
    """A chain of random curved lanelets written as a Lanelet2 OSM file; consecutive
    lanelets share their end points, so lanelet2's routing graph connects them."""
    projector = UtmProjector(Origin(lat, lon))
    x, y, h = 0.0, 0.0, float(rng.uniform(-math.pi, math.pi))
    lanelets, prev = [], None
    for _ in range(4):
        n = int(rng.integers(3, 12))
        pts = [(x, y, h)]
        for _ in range(n - 1):
            h += float(rng.normal(0.0, 0.06))
            ds = float(rng.uniform(1.0, 8.0))
            x, y = x + ds * math.cos(h), y + ds * math.sin(h)
            pts.append((x, y, h))
        left, right = [], []
        for k, (px, py, ph) in enumerate(pts):
            if k == 0 and prev is not None:
                left.append(prev[0][-1])
                right.append(prev[1][-1])
                continue
            wl, wr = rng.uniform(1.4, 2.0, 2)
            left.append(Point3d(getId(), px - wl * math.sin(ph), py + wl * math.cos(ph), 0.0))
            right.append(Point3d(getId(), px + wr * math.sin(ph), py - wr * math.cos(ph), 0.0))
        ll = Lanelet(getId(), LineString3d(getId(), left), LineString3d(getId(), right))
        ll.attributes["subtype"] = "road"
        ll.attributes["location"] = "urban"
        ll.attributes["one_way"] = "yes"
        lanelets.append(ll)
        prev = (left, right)
    m = LaneletMap()
    for ll in lanelets:
        m.add(ll)
    lanelet2.io.write(str(path), m, projector)
    return [ll.id for ll in lanelets]


def test_unseen_random_maps(tmp_path):
    rng = np.random.default_rng(7)
    for trial, (lat, lon) in enumerate([(49.0, 8.4), (-33.9, 151.2), (60.2, 24.9)]):
        path = tmp_path / f"random_{trial}.osm"
        ids = _random_map(path, rng, lat, lon)
        line = lanelet2_polyline(path, lat, lon, route=[str(i) for i in ids])
        road = CurveRoad(line)
        for lanelet_id in ids:
            ref = _library_centerline(path, lat, lon, lanelet_id)
            assert _compiled_distance(ref, road) < 1e-3
        first = _library_centerline(path, lat, lon, ids[0])[0]
        last = _library_centerline(path, lat, lon, ids[-1])[-1]
        assert np.hypot(*(line.points[0] - first)) < 1e-3
        assert np.hypot(*(line.points[-1] - last)) < 1e-3


def test_routing_graph_break_is_named():
    m = read_lanelet2(MAP, 49.0, 8.4)
    with pytest.raises(
        RouteError,
        match=r"breaks after lanelet 45214: .* to lanelet 45082 "
        r"\(it leads to: 45080\)",
    ):
        m.route_centerline(["45214", "45082"])
    with pytest.raises(RouteError, match="has no lanelet 1"):
        m.route_centerline(["1"])
    with pytest.raises(RouteError, match="is not an integer"):
        m.route_centerline(["x"])


def test_bad_input(tmp_path):
    with pytest.raises(Lanelet2Error, match=r"origin_lat = 91"):
        read_lanelet2(MAP, 91, 8.4)
    with pytest.raises(Lanelet2Error, match="no such file"):
        read_lanelet2(tmp_path / "none.osm", 49, 8.4)
    bad = tmp_path / "bad.osm"
    bad.write_text("garbage<")
    with pytest.raises(Lanelet2Error, match="lanelet2 cannot read it"):
        read_lanelet2(bad, 49, 8.4)


def test_config_errors(tmp_path):
    base = f'[road]\ntype = "lanelet2"\nfile = "{MAP}"\n'
    cases = {
        'lanelet_id = "45214"\n': "origin_lat: missing",
        "origin_lat = 49.0\norigin_lon = 8.4\n": "lanelet_id: missing",
        'origin_lat = 95.0\norigin_lon = 8.4\nlanelet_id = "45214"\n': "origin_lat = 95.0",
        'origin_lat = 49.0\norigin_lon = 8.4\nroute = ["45214", "45082"]\n': "breaks after",
    }
    for extra, match in cases.items():
        path = tmp_path / "c.toml"
        path.write_text(base + extra)
        with pytest.raises(ConfigError, match=match):
            build_experiment(load_config(path))


def test_cli_lists_and_exports(capsys):
    from utpp.cli import main

    assert main(["roads", str(MAP), "--origin", "49,8.4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 371
    assert "lanelet 45214: " in "\n".join(lines)
    assert main(["roads", str(MAP), "--origin", "49,8.4", "--road", "45214", "--csv"]) == 0
    rows = capsys.readouterr().out.splitlines()
    ref = _library_centerline(MAP, 49.0, 8.4, 45214)
    first = [float(v) for v in rows[1].split(",")]
    np.testing.assert_allclose(first[1:3], ref[0], atol=1e-9)
    assert main(["roads", str(MAP)]) == 2
    assert "needs --origin LAT,LON" in capsys.readouterr().err
