"""OpenDRIVE routes through junctions, route_to, and the chained / reversed curves."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from utpp.errors import RouteError
from utpp.roads.curve import CurveRoad, LaneCurve
from utpp.roads.curve import Path as SegPath
from utpp.roads.opendrive import RouteNetwork, read_opendrive
from utpp.roads.routes import ChainedCurve, ReversedCurve, opendrive_route_curve
from utpp.roads.segments import ArcSegment, LineSegment
from utpp.sim.config import ConfigError, load_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment
from utpp.study.experiments import run_config

ROOT = Path(__file__).resolve().parents[1]
TOWN = MAPS / "opendrive" / "carla" / "Town03.xodr"


@pytest.fixture(scope="module")
def town():
    network = read_opendrive(TOWN, warn=False)
    return network, RouteNetwork(network)


def _path() -> SegPath:
    a = LineSegment(0.0, 0.0, 0.0, 10.0)
    b = ArcSegment(10.0, 0.0, 0.0, 15.0, 0.05)
    return SegPath([a, b])


def test_reversed_curve_against_the_original():
    curve = _path()
    rev = ReversedCurve(curve)
    s = np.linspace(0.0, curve.length, 101)
    np.testing.assert_allclose(rev.point(s), curve.point(curve.length - s), atol=1e-12)
    inner = s[(s > 0.0) & (s < curve.length) & (s != 15.0)]  # off the mirrored breakpoint
    np.testing.assert_allclose(rev.curvature(inner), -curve.curvature(curve.length - inner))
    # c' by central differences of the points (an independent computation)
    h = 1e-5
    u = inner
    fd = (rev.point(u + h) - rev.point(u - h)) / (2 * h)
    np.testing.assert_allclose(rev.derivatives(u)[1], fd, atol=1e-8)
    # the breakpoint of the original (s = 10) is mirrored to 15; just below it the reversed
    # curve is on the arc (curvature -0.05), at and above it on the line (curvature 0)
    assert rev.breakpoints().tolist() == [0.0, 15.0, 25.0]
    below, at = rev.curvature(np.array([np.nextafter(15.0, 0.0), 15.0]))
    assert below == pytest.approx(-0.05)
    assert at == 0.0


def test_chained_curve_pieces_and_joint():
    a, b = _path(), ReversedCurve(_path())
    chain = ChainedCurve((a, b), ("a", "b"))
    assert chain.length == pytest.approx(50.0)
    s = np.array([0.0, 5.0, 24.9, 25.0, 30.0, 50.0])
    expected = np.vstack([a.point(s[:3]), b.point(s[3:] - 25.0)])
    np.testing.assert_allclose(chain.point(s), expected, atol=1e-12)
    assert set(chain.breakpoints().tolist()) == {0.0, 10.0, 25.0, 40.0, 50.0}


def test_route_through_a_junction(town):
    network, routes = town
    legs = routes.route(["76", "104", "77"], -1)
    assert [leg.road_id for leg in legs] == ["76", "104", "77"]
    assert network.road("104").junction == "94"  # a connecting road of junction 94
    curve = opendrive_route_curve(network, legs)
    # each piece is the road's own lane centre line (an independent evaluation)
    for leg, offset in zip(legs, curve.offsets, strict=False):
        road = network.road(leg.road_id)
        s = np.linspace(leg.chain.s_start, leg.chain.s_end, 7)
        x, y, _, _ = road.lane_center(s, leg.chain)
        np.testing.assert_allclose(
            curve.point(offset + s - leg.chain.s_start)[1:-1],
            np.column_stack((x, y))[1:-1],
            atol=1e-9,
        )
    # the joints meet within 1 mm and the route covers every road end to end
    for k in range(1, len(legs)):
        o = curve.offsets[k]
        gap = np.hypot(*np.diff(curve.point(np.array([np.nextafter(o, 0.0), o])), axis=0)[0])
        assert gap < 1e-3
    assert curve.length == pytest.approx(sum(network.road(r).length for r in ("76", "104", "77")))


def test_route_against_the_road_direction(town):
    network, routes = town
    legs = routes.route(["76", "725", "56"], 2)
    assert [leg.forward for leg in legs] == [False, False, True]
    curve = opendrive_route_curve(network, legs)
    road = network.road("76")
    x, y, heading, _ = road.lane_center(np.array([road.length, 0.0]), legs[0].chain)
    np.testing.assert_allclose(curve.point(np.array([0.0]))[0], [x[0], y[0]], atol=1e-9)
    # driven backwards: the heading is the lane's heading turned by pi
    diff = np.angle(np.exp(1j * (curve.heading(np.array([1e-9]))[0] - heading[0] - np.pi)))
    assert abs(diff) < 1e-6


def test_route_breaks_are_named(town):
    _, routes = town
    with pytest.raises(RouteError, match="does not link to road 56"):
        routes.route(["76", "56"], 2)
    with pytest.raises(RouteError, match="no road 'nope'"):
        routes.route(["76", "nope"], -1)
    with pytest.raises(RouteError, match="lane_id must be a non-zero lane id"):
        routes.route(["76", "104"], 0)
    with pytest.raises(RouteError, match="lane -1 has no lane link into road 98"):
        routes.route(["76", "98"], -1)


def test_route_to_is_the_shortest(town):
    _, routes = town
    best = routes.shortest_route("76", -1, "36")
    assert [leg.road_id for leg in best] == ["76", "97", "36"]
    cost = sum(leg.chain.length for leg in best[:-1])
    # brute force: every lane-linked route of up to 5 roads from the same start
    start = routes.leg("76", -1, True)
    shortest, frontier = np.inf, [(start, 0.0)]
    for _ in range(5):
        nxt = []
        for leg, c in frontier:
            for follower in routes.successors(leg):
                total = c + leg.chain.length
                if follower.road_id == "36":
                    shortest = min(shortest, total)
                nxt.append((follower, total))
        frontier = nxt
    assert cost == pytest.approx(shortest)


def test_route_to_unreachable(tmp_path):
    def road(rid: str, y: float) -> str:
        return (
            f'<road id="{rid}" length="50" junction="-1"><planView><geometry s="0" x="0" '
            f'y="{y}" hdg="0" length="50"><line/></geometry></planView><lanes><laneSection '
            's="0"><center><lane id="0" type="none"/></center><right><lane id="-1" '
            'type="driving"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane></right>'
            "</laneSection></lanes></road>"
        )

    path = tmp_path / "two.xodr"
    path.write_text(
        '<?xml version="1.0"?><OpenDRIVE><header revMajor="1" revMinor="6"/>'
        + road("1", 0.0)
        + road("2", 20.0)
        + "</OpenDRIVE>"
    )
    routes = RouteNetwork(read_opendrive(path, warn=False))
    with pytest.raises(RouteError, match=r"road 2 cannot be reached from road 1 lane -1 \(\+s\)"):
        routes.shortest_route("1", -1, "2")
    with pytest.raises(RouteError, match="its end does not link to road 2"):
        routes.route(["1", "2"], -1)


@pytest.mark.parametrize(
    "example", ["opendrive_route_pp.toml", "commonroad_route_pp.toml", "lanelet2_route_pp.toml"]
)
def test_route_is_tracked_to_its_end(example):
    """The issue's bar on each format: a route of at least 150 m tracked to its end by
    noise-free PP with an RMS lateral offset under 0.1 m after the first 10 s."""
    cfg = load_config(EXAMPLES / example)
    exp = build_experiment(cfg)
    assert isinstance(exp.road, CurveRoad) and exp.road.length >= 150.0
    result = run_config(cfg)
    n = int(result.rows[0])
    assert result.station[0, n - 1] >= exp.road.length - 1e-6
    t = np.arange(n) * result.dt
    rms = float(np.sqrt(np.mean(result.lateral[0, :n][t >= 10.0] ** 2)))
    assert rms < 0.1


def test_route_to_in_a_config(tmp_path):
    body = (
        f'[road]\ntype = "opendrive"\nfile = "{TOWN}"\nroad_id = "76"\nlane_id = -1\n'
        'route_to = "36"\n[controller]\ntype = "pp"\n[noise]\nenabled = false\n'
        "[simulation]\nsteps = 5\n"
    )
    (tmp_path / "c.toml").write_text(body)
    exp = build_experiment(load_config(tmp_path / "c.toml"))
    lengths = [read_opendrive(TOWN, warn=False).road(r).length for r in ("76", "97")]
    assert exp.road.length > sum(lengths)
    for extra, match in (
        ('route = ["76"]\n', "give only one of them"),
        ('lanelet_id = "1"\n', "lanelet_id: unknown key for type 'opendrive'"),
    ):
        (tmp_path / "c.toml").write_text(body.replace("route_to", extra + "route_to"))
        with pytest.raises(ConfigError, match=match):
            build_experiment(load_config(tmp_path / "c.toml"))


def test_lane_curve_in_route_is_a_lane_curve(town):
    network, routes = town
    curve = opendrive_route_curve(network, routes.route(["76", "104", "77"], -1))
    assert all(isinstance(p, LaneCurve) for p in curve.pieces)
    assert not list(itertools.filterfalse(lambda p: isinstance(p, LaneCurve), curve.pieces))
