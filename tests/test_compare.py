"""Tests for utpp.study.compare and the ``utpp compare`` command."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.sim.config import ConfigError, apply_overrides, dump_config, load_config
from utpp.sim.experiment import build_experiment
from utpp.sim.metrics import METRIC_NAMES
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate
from utpp.study.compare import (
    SUMMARY_COLUMNS,
    TABLE_METRICS,
    compare,
    parse_specs,
    sanitize_label,
    summary_table,
)

STEPS = 40
RUNS = 8


@pytest.fixture
def config():
    """The paper's circle with noise, shortened."""
    return paper_config("circle", "utpp_with_noise", steps=STEPS, runs=1, seed=3)


@pytest.fixture
def config_file(tmp_path: Path, config) -> Path:
    path = tmp_path / "circle.toml"
    path.write_text(dump_config(config), encoding="utf-8")
    return path


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- specs ----------------------------------------------------------------------------------


def test_specs_set_type_and_overrides(config) -> None:
    specs = parse_specs(
        config,
        "pp, utpp:ut.alpha=1:controller.min_lookahead=0.5,utpp:ut.alpha=0.5;ut.kappa=1",
        runs=5,
    )
    assert [s.label for s in specs] == [
        "pp",
        "utpp:ut.alpha=1:controller.min_lookahead=0.5",
        "utpp:ut.alpha=0.5;ut.kappa=1",
    ]
    assert [s.config.controller["type"] for s in specs] == ["pp", "utpp", "utpp"]
    assert specs[1].config.ut["alpha"] == 1.0
    assert specs[1].config.controller["min_lookahead"] == 0.5
    assert specs[2].config.ut["kappa"] == 1.0
    assert all(s.config.simulation["runs"] == 5 for s in specs)
    assert all(s.config.simulation["seed"] == 3 for s in specs)  # the file's seed
    assert specs[1].file_stem == "utpp_ut.alpha_1_controller.min_lookahead_0.5"


def test_spec_values_are_toml_scalars(config) -> None:
    (spec,) = parse_specs(config, ["pp:noise.enabled=false:road.direction=cw"], runs=2, seed=7)
    assert spec.config.noise["enabled"] is False
    assert spec.config.road["direction"] == "cw"  # a bare word is a string
    assert spec.config.simulation["seed"] == 7
    (quoted,) = parse_specs(config, ['pp:road.direction="cw"'], runs=2)
    assert quoted.config.road["direction"] == "cw"


@pytest.mark.parametrize(
    ("specs", "message"),
    [
        ("pp,foo", "unknown controller type 'foo'"),
        ("pp,utpp:ut.alfa=1", "alfa: unknown key"),
        ("pp,utpp:ut.alpha=abc", "alpha = 'abc': must be a number"),
        ("pp,utpp:ut.alpha=[1]", "must be a TOML scalar"),
        ("pp,pp", "'pp': duplicate label"),
        ("pp,", "empty controller spec"),
        ("pp:", "expected an override key=value"),
        ("pp:controller.type=utpp", "controller.type: cannot be overridden"),
        ("pp:simulation.seed=1", "simulation.seed: cannot be overridden"),
        ("pp:ut.alpha=1:ut.alpha=2", "ut.alpha: given twice"),
        ("pp:noise.lateral_limit=6", "must be < the circle's radius"),
        ("pp:ut.alpha=1;ut.beta=2,pp:ut.alpha=1:ut.beta=2", "give the same file name"),
    ],
)
def test_bad_specs_raise_one_line(config, specs: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_specs(config, specs, runs=4)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_runs_must_be_at_least_two(config) -> None:
    with pytest.raises(ConfigError, match="runs = 1"):
        compare(config, "pp,utpp", runs=1)
    with pytest.raises(ConfigError, match="runs = 1"):  # the file's runs = 1
        compare(config, "pp,utpp")


def test_sanitize_label() -> None:
    assert sanitize_label("utpp:ut.alpha=1") == "utpp_ut.alpha_1"
    assert sanitize_label("pp") == "pp"
    assert sanitize_label("::") == "controller"


# --- computation ----------------------------------------------------------------------------


def test_difference_with_itself_is_exactly_zero(config) -> None:
    comparison = compare(config, "pp,pp:controller.lookahead_gain=1.0", runs=RUNS)
    a, b = (r.metrics for r in comparison.results)
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    table = summary_table(comparison)
    diff = table["kind"] == "difference"
    assert diff.sum() == len(TABLE_METRICS)
    for field in ("mean", "low", "high"):
        assert np.all(table[field][diff] == 0.0)
    assert set(table["excludes_zero"][diff]) == {"no"}
    second = comparison.results[1].abs_lateral_difference
    assert second is not None
    assert np.all(second.low == 0.0) and np.all(second.high == 0.0)


def test_common_random_numbers(config) -> None:
    comparison = compare(config, "pp,utpp", runs=RUNS)
    assert comparison.seed == 3
    for label in ("pp", "utpp"):
        direct_config = apply_overrides(config, {"controller.type": label})
        kwargs = build_experiment(direct_config).simulate_kwargs()
        assert kwargs["noise"] is not None
        full = simulate(**{**kwargs, "runs": RUNS})
        got = comparison[label]
        for k in (0, 5):
            # run k alone (first_run=k) draws the same numbers as run k of the batch
            alone = simulate(**{**kwargs, "runs": 1, "first_run": k})
            np.testing.assert_array_equal(got.paths[k], alone.poses[0, :, :2])
            np.testing.assert_array_equal(got.paths[k], full.poses[k, :, :2])
        np.testing.assert_allclose(
            got.metrics.rms_lateral, np.sqrt(np.mean(full.lateral**2, axis=1)), atol=1e-9
        )
    # different controllers, different paths: the noise really is on
    assert not np.array_equal(comparison["pp"].paths, comparison["utpp"].paths)


def test_comparison_shapes(config) -> None:
    comparison = compare(config, "pp,utpp", runs=RUNS)
    assert comparison.labels == ("pp", "utpp")
    r = comparison["utpp"]
    assert r.time.shape == (STEPS + 1,)
    assert np.shape(r.abs_lateral.mean) == (STEPS + 1,)
    assert np.all(r.abs_lateral.low <= r.abs_lateral.mean)
    assert np.all(r.abs_lateral.mean <= r.abs_lateral.high)
    assert r.paths.shape == (RUNS, STEPS + 1, 2)
    assert comparison["pp"].abs_lateral_difference is None
    assert set(comparison.metrics) == {"pp", "utpp"}
    with pytest.raises(KeyError):
        comparison["nope"]


# --- command line ---------------------------------------------------------------------------

EXPECTED_FILES = {
    "metrics.csv",
    "summary.csv",
    "summary.md",
    "comparison.json",
    "config_pp.toml",
    "config_utpp.toml",
    "config_utpp_ut.alpha_1.toml",
    "lateral_over_time.png",
    "rms_lateral_distribution.png",
    "paths.png",
}


def test_cli_end_to_end(tmp_path: Path, config_file: Path, capsys) -> None:
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            str(config_file),
            "--controllers",
            "pp,utpp,utpp:ut.alpha=1",
            "--runs",
            str(RUNS),
            "--seed",
            "11",
            "--out",
            str(out),
        ]
    )
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert {p.name for p in out.iterdir()} == EXPECTED_FILES
    for name in ("lateral_over_time.png", "rms_lateral_distribution.png", "paths.png"):
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000
    markdown = (out / "summary.md").read_text(encoding="utf-8")
    assert markdown.strip() in printed.out
    assert "Student-t" in markdown and "paired t-interval" in markdown and "Wilson" in markdown
    assert "excludes 0" in markdown and "[deg]" in markdown

    # summary.csv: every row is an interval with low <= mean <= high
    rows = _csv(out / "summary.csv")
    assert tuple(rows[0]) == SUMMARY_COLUMNS
    assert len(rows) == 3 * (len(TABLE_METRICS) + 1) + 2 * len(TABLE_METRICS)
    for row in rows:
        low, mean, high = float(row["low"]), float(row["mean"]), float(row["high"])
        assert low <= mean <= high, row
        assert int(row["n"]) == RUNS
        if row["kind"] == "difference":
            assert row["reference"] == "pp"
            assert row["excludes_zero"] == ("no" if low <= 0.0 <= high else "yes")
        else:
            assert row["excludes_zero"] == ""
    assert {r["metric"] for r in rows if r["kind"] == "proportion"} == {"settled"}
    assert "settled" not in {r["metric"] for r in rows if r["kind"] != "proportion"}
    angle = next(r for r in rows if r["metric"] == "rms_steer")
    assert angle["unit"] == "rad"

    # metrics.csv: one long table
    metrics = _csv(out / "metrics.csv")
    assert tuple(metrics[0]) == ("controller", "run", *METRIC_NAMES)
    assert len(metrics) == 3 * RUNS
    assert [m["run"] for m in metrics[:RUNS]] == [str(k) for k in range(RUNS)]
    assert {m["controller"] for m in metrics} == {"pp", "utpp", "utpp:ut.alpha=1"}

    meta = json.loads((out / "comparison.json").read_text())
    assert meta["labels"] == ["pp", "utpp", "utpp:ut.alpha=1"]
    assert meta["runs"] == RUNS and meta["seed"] == 11
    assert "version" in meta
    resolved = load_config(out / "config_utpp_ut.alpha_1.toml")
    assert resolved.ut["alpha"] == 1.0
    assert resolved.controller["type"] == "utpp"
    assert resolved.simulation["runs"] == RUNS and resolved.simulation["seed"] == 11


@pytest.mark.parametrize(
    ("controllers", "runs", "message"),
    [
        ("pp,fuzzy", "4", "unknown controller type 'fuzzy'"),
        ("pp,utpp:ut.alfa=1", "4", "alfa"),
        ("pp,utpp:ut.alpha=fast", "4", "alpha = 'fast': must be a number"),
        ("pp,pp", "4", "duplicate label"),
        ("pp,utpp", "1", "--runs = 1: must be >= 2"),
    ],
)
def test_cli_bad_specs_exit_2(
    tmp_path: Path, config_file: Path, capsys, controllers: str, runs: str, message: str
) -> None:
    out = tmp_path / "never"
    argv = ["compare", str(config_file), "--controllers", controllers, "--runs", runs]
    code = main([*argv, "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 2
    assert printed.out == ""
    lines = printed.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("utpp: error: ")
    assert message in lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["circle.toml"]
