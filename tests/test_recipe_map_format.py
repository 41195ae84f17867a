"""The recipe "Add a map format": a JSON file of x, y points, declared and registered here,
then driven by ``utpp simulate`` like a built-in format."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest

from utpp.cli import main
from utpp.errors import ConfigError
from utpp.roads.curve import Curve, Polyline
from utpp.roads.formats import (
    MapFormat,
    map_format,
    map_format_types,
    register_map_format,
    unregister_map_format,
)
from utpp.roads.keys import Key, non_negative
from utpp.sim.config import load_config


def json_points(table: Mapping[str, Any]) -> Curve:
    """The builder: ``{"points": [[x, y], ...]}`` [m] to a polyline."""
    data = json.loads(Path(table["file"]).read_text())
    return Polyline(data["points"], closed=table["closed"])


JSON_POINTS = MapFormat(
    "json-points",
    {"file": Key(str), "closed": Key(bool, False), "s_start": Key(float, 0.0, non_negative)},
    json_points,
    required=("file",),
    files=("file",),
)


@pytest.fixture
def registered() -> Iterator[MapFormat]:
    fmt = register_map_format(JSON_POINTS)
    yield fmt
    unregister_map_format(fmt.type)


STRAIGHT = [[float(x), 0.0] for x in range(61)]  # y = 0 from x = 0 to 60 m, a vertex a metre

EXPERIMENT = """
[road]
type = "{type}"
file = "{file}"
[controller]
type = "pp"
[noise]
enabled = false
[simulation]
runs = 2
steps = 250
start_lateral = 0.5
"""


def _metrics(out: Path) -> list[dict[str, str]]:
    with (out / "metrics.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_simulate_on_a_registered_json_format(tmp_path: Path, registered: MapFormat) -> None:
    (tmp_path / "line.json").write_text(json.dumps({"points": STRAIGHT}))
    (tmp_path / "line.csv").write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in STRAIGHT))
    for name, kind, file in (
        ("json", "json-points", "line.json"),
        ("csv", "waypoints", "line.csv"),
    ):
        (tmp_path / f"{name}.toml").write_text(EXPERIMENT.format(type=kind, file=file))
        out = tmp_path / name
        assert main(["simulate", str(tmp_path / f"{name}.toml"), "--out", str(out)]) == 0
    rows = _metrics(tmp_path / "json")
    assert len(rows) == 2
    rms = float(rows[0]["rms_lateral"])
    # PP pulls the 0.5 m start offset in: the RMS over 25 m is well below the offset itself
    assert 0.0 < rms < 0.25
    # the same points as a waypoint file are the same road: the same metrics, to the bit
    assert rows == _metrics(tmp_path / "csv")
    resolved = (tmp_path / "json" / "config.toml").read_text()
    assert 'type = "json-points"' in resolved
    # the result folder keeps a copy of the map, named relative to it with its digest
    assert 'file = "road/line.json"' in resolved and "sha256 = " in resolved
    assert (tmp_path / "json" / "road" / "line.json").read_bytes() == (
        tmp_path / "line.json"
    ).read_bytes()


def test_registered_format_keys_are_checked(tmp_path: Path, registered: MapFormat) -> None:
    (tmp_path / "line.json").write_text(json.dumps({"points": STRAIGHT}))
    exp = tmp_path / "exp.toml"
    exp.write_text(EXPERIMENT.format(type="json-points", file="line.json"))
    config = load_config(exp)
    assert config.road["closed"] is False and config.road["s_start"] == 0.0
    exp.write_text(
        EXPERIMENT.format(type="json-points", file="line.json").replace(
            "[controller]", "colour = 1\n[controller]"
        )
    )
    with pytest.raises(ConfigError, match=r"\[road\] colour: unknown key \(allowed: closed, file"):
        load_config(exp)
    exp.write_text(EXPERIMENT.format(type="json-points", file="missing.json"))
    with pytest.raises(ConfigError, match=r"\[road\] file = 'missing.json': no such file"):
        load_config(exp)
    exp.write_text(
        EXPERIMENT.format(type="json-points", file="line.json").replace(
            "[controller]", "s_start = -1.0\n[controller]"
        )
    )
    with pytest.raises(ConfigError, match=r"\[road\] s_start = -1.0: must be >= 0"):
        load_config(exp)


def test_unregistered_format_is_refused_naming_the_types(tmp_path: Path) -> None:
    assert "json-points" not in map_format_types()
    with pytest.raises(ConfigError, match=r"\[road\] type = 'json-points': must be one of 'line'"):
        map_format("json-points")
    exp = tmp_path / "exp.toml"
    exp.write_text(EXPERIMENT.format(type="json-points", file="line.json"))
    with pytest.raises(ConfigError, match=r"'lanelet2', 'maneuver'$"):
        load_config(exp)


def test_map_format_declarations_are_validated(registered: MapFormat) -> None:
    with pytest.raises(ValueError, match="registered already"):
        register_map_format(JSON_POINTS)
    with pytest.raises(ValueError, match=r"MapFormat.type = 'Bad Name'"):
        MapFormat("Bad Name", {}, json_points)
    with pytest.raises(ValueError, match="a closed-form road type"):
        MapFormat("circle", {}, json_points)
    with pytest.raises(
        ValueError, match=r"MapFormat.required = \('file',\): 'file' is not in keys"
    ):
        MapFormat("x", {}, json_points, required=("file",))
    with pytest.raises(ValueError, match="an entry point must be 'module:function'"):
        MapFormat("x", {}, "utpp.roads.files")
    with pytest.raises(
        ValueError, match=r"Key.kind must be float, int, bool or str, got <class 'list'>"
    ):
        Key(list)
