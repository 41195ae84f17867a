"""Dotted overrides (``apply_overrides``, ``utpp sweep --param``) of a sub-table the config
does not have yet: ``vehicle.overrides.mu`` creates ``[vehicle.overrides]``."""

from __future__ import annotations

import csv
import json

import pytest

from utpp.cli import main
from utpp.sim.config import ConfigError, apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.study.compare import compare, summary_table

ST_FILE = (
    EXAMPLES.joinpath("paper_circle_utpp.toml")
    .read_text(encoding="utf-8")
    .replace("steps = 300", "steps = 20")
)


@pytest.fixture(scope="module")
def st_file(tmp_path_factory):
    """The paper's circle with the single-track model and no ``[vehicle.overrides]``."""
    path = tmp_path_factory.mktemp("cfg") / "st.toml"
    text = ST_FILE.replace('model = "paper"', 'model = "st"', 1)
    assert text != ST_FILE and "overrides" not in text
    path.write_text(text, encoding="utf-8")
    return path


def test_a_dotted_override_creates_the_overrides_table(st_file):
    config = load_config(st_file)
    assert "overrides" not in config.vehicle
    wet = apply_overrides(config, {"vehicle.overrides.mu": 0.5})
    assert wet.vehicle["overrides"] == {"mu": 0.5}
    assert "overrides" not in config.vehicle  # the original is left alone
    wetter = apply_overrides(wet, {"vehicle.overrides.mu": 0.3, "vehicle.overrides.m": 1500})
    assert wetter.vehicle["overrides"] == {"mu": 0.3, "m": 1500.0}
    assert wet.vehicle["overrides"] == {"mu": 0.5}  # nested tables are not shared
    # the created table is validated like a written one
    with pytest.raises(ConfigError, match=r"^\[vehicle.overrides\] mass = 1: unknown parameter"):
        apply_overrides(config, {"vehicle.overrides.mass": 1})
    with pytest.raises(ConfigError, match=r"^\[vehicle.overrides\] mu = -0.2: must be > 0"):
        apply_overrides(config, {"vehicle.overrides.mu": -0.2})
    # an unknown top-level section and a key below a scalar stay errors
    with pytest.raises(ConfigError, match=r"^wheels.mu: unknown section \[wheels\]$"):
        apply_overrides(config, {"wheels.mu": 0.5})
    with pytest.raises(ConfigError, match=r"^vehicle.speed.x: unknown section \[vehicle.speed\]$"):
        apply_overrides(config, {"vehicle.speed.x": 1.0})


def test_the_override_acts_as_the_written_table(st_file, tmp_path):
    written = tmp_path / "wet.toml"
    written.write_text(
        st_file.read_text(encoding="utf-8") + "\n[vehicle.overrides]\nmu = 0.3\n", encoding="utf-8"
    )
    by_override = apply_overrides(load_config(st_file), {"vehicle.overrides.mu": 0.3})
    assert by_override == load_config(written)


def test_sweep_over_friction(st_file, tmp_path):
    out = tmp_path / "sweep"
    argv = ["sweep", str(st_file), "--controllers", "pp", "--runs", "3", "--out", str(out),
            "--workers", "1", "--param", "vehicle.overrides.mu=1,0.5,0.3"]  # fmt: skip
    assert main(argv) == 0
    manifest = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert manifest["params"] == [{"key": "vehicle.overrides.mu", "values": [1, 0.5, 0.3]}]
    with (out / "sweep.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    mu = {int(r["cell"]): float(r["vehicle.overrides.mu"]) for r in rows}
    assert mu == {0: 1.0, 1: 0.5, 2: 0.3}
    # cell 2 is compare() of the file with mu = 0.3 written in it
    wet = apply_overrides(load_config(st_file), {"vehicle.overrides.mu": 0.3})
    table = summary_table(compare(wet, "pp", runs=3))
    cell = [r for r in rows if r["cell"] == "2"]
    assert [float(r["mean"]) for r in cell] == [float(x) for x in table["mean"]]
