"""Road types given by stations in experiment files: opendrive, waypoints, path."""

import math
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.roads.curve import CurveRoad
from utpp.sim.config import dump_config, load_config, parse_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment
from utpp.study.experiments import run_config

ROOT = Path(__file__).resolve().parents[1]
CURVES = MAPS / "opendrive" / "esmini" / "curves.xodr"


def write(tmp_path, text, name="exp.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_opendrive_road_relative_to_the_config_file(tmp_path):
    (tmp_path / "roads").mkdir()
    (tmp_path / "roads" / "curves.xodr").write_bytes(CURVES.read_bytes())
    cfg = load_config(
        write(
            tmp_path,
            """
[road]
type = "opendrive"
file = "roads/curves.xodr"
road_id = "1"
lane_id = -1
s_start = 123.4
[simulation]
start_lateral = 0.3
start_heading_deg = 5.0
steps = 5
""",
        )
    )
    assert cfg.road["file"] == str((tmp_path / "roads" / "curves.xodr").resolve())
    exp = build_experiment(cfg)
    assert isinstance(exp.road, CurveRoad)
    assert exp.road.lateral_offset(exp.start[:2]) == pytest.approx(0.3, abs=1e-9)
    road_heading = exp.road.heading_at(exp.start[:2])
    assert exp.start[2] - road_heading == pytest.approx(math.radians(5.0), abs=1e-9)
    assert exp.road.project(exp.start[:2]) == pytest.approx(123.4, abs=1e-6)
    # the resolved config re-runs from anywhere (absolute path)
    again = parse_config(__import__("tomllib").loads(dump_config(cfg)))
    assert again.road == cfg.road and again.simulation == cfg.simulation


def test_waypoints_and_path_roads(tmp_path):
    t = np.linspace(0, 2 * math.pi, 200, endpoint=False)
    rows = "\n".join(f"{20 * math.cos(a):.12f},{20 * math.sin(a):.12f}" for a in t)
    (tmp_path / "loop.csv").write_text("x,y\n" + rows + "\n")
    cfg = load_config(
        write(
            tmp_path,
            """
[road]
type = "waypoints"
file = "loop.csv"
closed = true
[controller]
type = "pp"
[noise]
enabled = false
[simulation]
steps = 40
""",
        )
    )
    res = run_config(cfg)
    assert np.abs(res.lateral[0, -1]) < 0.2  # converging from the 0.5 m default start offset
    cfg = load_config(
        write(
            tmp_path,
            """
[road]
type = "path"
point_x = 0.0
point_y = 0.0
heading_deg = 0.0
[[road.segments]]
type = "line"
length = 10.0
[[road.segments]]
type = "spiral"
length = 10.0
curv_start = 0.0
curv_end = 0.1
[[road.segments]]
type = "arc"
length = 10.0
curvature = 0.1
[controller]
type = "utpp"
lookahead_point = "osculating"
[simulation]
steps = 400
runs = 2
""",
            "path.toml",
        )
    )
    res = run_config(cfg)
    # each run ends at the end of the 30 m open road: about 30 s at 1 m/s, not 40 s
    assert np.all((res.rows > 250) & (res.rows < 330))
    assert res.poses.shape == (2, res.steps + 1, 3)


BAD = [
    ('[road]\ntype = "opendrive"\n', "[road] file: missing"),
    ('[road]\ntype = "opendrive"\nfile = "nope.xodr"\n', "[road] file = 'nope.xodr': no such file"),
    ('[road]\ntype = "opendrive"\nfile = "CURVES"\nroad_id = "7"\n', "has no road '7'"),
    ('[road]\ntype = "opendrive"\nfile = "CURVES"\nlane_id = 9\n', "lane"),
    ('[road]\ntype = "opendrive"\nfile = "CURVES"\ns_start = 5000.0\n', "[road] s_start"),
    ('[road]\ntype = "opendrive"\nfile = "CURVES"\nlane = -1\n', "[road] lane: unknown key"),
    ('[road]\ntype = "path"\n', "[road] segments"),
    (
        '[road]\ntype = "path"\n[[road.segments]]\ntype = "arc"\nlength = 3.0\n',
        "[road.segments[0]] curvature: missing",
    ),
    (
        '[road]\ntype = "path"\n[[road.segments]]\ntype = "clothoid"\nlength = 3.0\n',
        "[road.segments[0]] type",
    ),
    ('[road]\ntype = "line"\n[simulation]\nstart_lateral = 0.2\n', "[simulation] start_lateral"),
    (
        '[road]\ntype = "opendrive"\nfile = "CURVES"\n[simulation]\nstart_x = 1.0\n'
        "start_lateral = 0.2\n",
        "not both",
    ),
    (
        '[road]\ntype = "opendrive"\nfile = "CURVES"\n[controller]\nlookahead_point = "near"\n',
        "[controller] lookahead_point",
    ),
    ('[road]\ntype = "waypoints"\nfile = "bad.csv"\n', "bad.csv: line 3"),
]


@pytest.mark.parametrize("text,key", BAD)
def test_bad_road_configs_exit_2(tmp_path, capsys, text, key):
    (tmp_path / "bad.csv").write_text("x,y\n0,0\n1,abc\n")
    cfg = write(tmp_path, text.replace("CURVES", str(CURVES)))
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert key in err and "\n" not in err
    assert not out.exists()


def test_simulate_on_curves_xodr_end_to_end(tmp_path):
    cfg = write(
        tmp_path,
        (EXAMPLES / "curves_utpp.toml")
        .read_text()
        .replace('"../maps/opendrive/esmini/curves.xodr"', f'"{CURVES}"')
        .replace("runs = 20", "runs = 2")
        .replace("steps = 2400", "steps = 60"),
    )
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 0
    assert (out / "simulation.png").stat().st_size > 10_000
    assert {p.name for p in out.iterdir()} >= {"config.toml", "metrics.csv", "trajectories.csv"}
