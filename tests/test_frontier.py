"""Pareto fronts of a sweep (``utpp sweep --frontier``) and the matched-gain check."""

from __future__ import annotations

import csv
import itertools
import math

import numpy as np
import pytest

from utpp.cli import main
from utpp.sim.config import ConfigError, apply_overrides
from utpp.sim.scenarios import paper_config
from utpp.study.compare import compare
from utpp.study.frontier import dominated, frontier_table, parse_frontier
from utpp.study.stats import paired_difference_ci


def _brute(x, y):
    """Dominated flags by the definition, one pair at a time."""
    out = []
    for i in range(len(x)):
        flag = False
        for j in range(len(x)):
            if j == i:
                continue
            if x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i]):
                flag = True
        out.append(flag)
    return np.array(out)


@pytest.mark.parametrize("seed", range(6))
def test_dominance_matches_brute_force_with_ties(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    # integer coordinates: many ties in one or both metrics, and duplicated points
    x = rng.integers(0, 6, n).astype(float)
    y = rng.integers(0, 6, n).astype(float)
    np.testing.assert_array_equal(dominated(x, y), _brute(x, y))


def test_dominance_small_cases():
    assert not dominated([1.0, 1.0], [2.0, 2.0]).any()  # equal points: neither dominates
    np.testing.assert_array_equal(dominated([1.0, 1.0], [1.0, 2.0]), [False, True])
    np.testing.assert_array_equal(dominated([0.0, 1.0, 2.0], [2.0, 1.0, 0.0]), [False] * 3)
    with pytest.raises(ValueError, match="finite"):
        dominated([np.nan], [1.0])


def _rows(means):
    """Sweep rows (kind=mean) for {(cell, controller): (x, y)}."""
    rows = []
    for (cell, ctrl), (x, y) in means.items():
        for metric, v in (("rms_lateral", x), ("rms_steer_rate", y)):
            rows.append({
                "cell": str(cell), "kind": "mean", "controller": ctrl, "metric": metric,
                "mean": repr(v), "low": repr(v - 0.1), "high": repr(v + 0.1), "n": "10",
                "method": "t", "g": str(cell),
            })  # fmt: skip
    return rows


def test_frontier_table_flags_across_and_within_controllers():
    rng = np.random.default_rng(7)
    means = {
        (c, k): (float(rng.integers(0, 5)), float(rng.integers(0, 5)))
        for c, k in itertools.product(range(6), ("pp", "utpp"))
    }
    t = frontier_table(_rows(means), ["g"], ["pp", "utpp"], "rms_lateral", "rms_steer_rate")
    x, y = t["rms_lateral_mean"], t["rms_steer_rate_mean"]
    np.testing.assert_array_equal(t["dominated"] == "yes", _brute(x, y))
    for k in ("pp", "utpp"):
        sel = t["controller"] == k
        np.testing.assert_array_equal(t["dominated_in_controller"][sel] == "yes",
                                      _brute(x[sel], y[sel]))  # fmt: skip
    assert list(t["controller"][:6]) == ["pp"] * 6  # controller order, then cell order
    np.testing.assert_allclose(t["rms_lateral_low"], x - 0.1)


@pytest.mark.parametrize(
    "bad", ["rms_lateral", "rms_lateral,nope", "a,b,c", "rms_lateral,rms_lateral"]
)
def test_parse_frontier_rejects(bad):
    with pytest.raises(ConfigError, match="--frontier"):
        parse_frontier(bad)


def test_pp_steering_rate_falls_with_its_lookahead_gain():
    """The physics check: a longer look-ahead steers more gently."""
    base = paper_config("circle", "pp_with_noise", steps=150, runs=300)
    rates = []
    for gain in (0.6, 0.8, 1.0, 1.3, 1.7, 2.2):
        cfg = apply_overrides(base, {"controller.lookahead_gain": gain})
        rates.append(float(np.mean(compare(cfg, ["pp"])["pp"].metrics.rms_steer_rate)))
    assert np.all(np.diff(rates) < 0), rates
    assert rates[0] > 2.0 * rates[-1]


def _read(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_sweep_frontier_end_to_end(tmp_path, capsys):
    toml = tmp_path / "exp.toml"
    toml.write_text(
        "\n".join([
            "[road]", 'type = "circle"', "center_x = 0.0", "center_y = 5.0", "radius = 5.0",
            "[controller]", 'type = "utpp"', "lookahead_gain = 1.0",
            "[simulation]", "steps = 100", "runs = 2", "start_x = 0.0", "start_y = 0.5",
        ]),
        encoding="utf-8",
    )  # fmt: skip
    out = tmp_path / "sw"
    code = main([
        "sweep", str(toml), "--param", "controller.lookahead_gain=0.7,1,1.4,2",
        "--controllers", "pp,utpp", "--runs", "300", "--out", str(out), "--workers", "1",
        "--frontier", "rms_lateral,rms_steer_rate",
    ])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "frontier: utpp at K_d = 1 s vs pp at K_d =" in printed
    rows = _read(out / "frontier.csv")
    assert len(rows) == 8
    x = np.array([float(r["rms_lateral_mean"]) for r in rows])
    y = np.array([float(r["rms_steer_rate_mean"]) for r in rows])
    np.testing.assert_array_equal([r["dominated"] == "yes" for r in rows], _brute(x, y))
    # the means are the sweep's own
    sweep = {(r["cell"], r["controller"], r["metric"]): r for r in _read(out / "sweep.csv")
             if r["kind"] == "mean"}  # fmt: skip
    for r in rows:
        assert float(sweep[(r["cell"], r["controller"], "rms_lateral")]["mean"]) == float(
            r["rms_lateral_mean"]
        )
    pp = sorted((float(r["controller.lookahead_gain"]), float(r["rms_steer_rate_mean"]))
                for r in rows if r["controller"] == "pp")  # fmt: skip
    assert all(b[1] < a[1] for a, b in itertools.pairwise(pp))
    (check,) = _read(out / "frontier_check.csv")
    assert check["pp_rate_falls"] == "yes"
    gain = float(check["matched_pp_gain"])
    assert 0.7 < gain < 2.0
    # the reported paired differences are those of a fresh paired comparison at K*
    from utpp.sim.config import load_config

    cfg = load_config(toml)
    spec = f"pp:controller.lookahead_gain={gain!r}"
    pair = compare(cfg, ["utpp", spec], runs=300)
    lat = paired_difference_ci(pair["utpp"].metrics.rms_lateral, pair[spec].metrics.rms_lateral)
    rate = paired_difference_ci(pair["utpp"].metrics.rms_steer_rate,
                                pair[spec].metrics.rms_steer_rate)  # fmt: skip
    assert float(check["lateral_difference"]) == pytest.approx(float(lat.mean), rel=1e-12)
    assert float(check["lateral_low"]) == pytest.approx(float(lat.low), rel=1e-12)
    assert float(check["rate_difference"]) == pytest.approx(float(rate.mean), rel=1e-12)
    if int(check["evaluations"]) < 4:  # stopped because the rates match
        assert rate.low <= 0.0 <= rate.high
    assert (out / "frontier.png").stat().st_size > 0
    assert math.isfinite(float(check["utpp_rate"]))


def test_bad_frontier_writes_nothing(tmp_path, capsys):
    toml = tmp_path / "exp.toml"
    toml.write_text('[road]\ntype = "line"\n[simulation]\nstart_y = 0.5\n', encoding="utf-8")
    out = tmp_path / "sw"
    code = main([
        "sweep", str(toml), "--param", "controller.lookahead_gain=1,2", "--controllers", "pp",
        "--runs", "2", "--out", str(out), "--frontier", "rms_lateral,speed",
    ])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert "--frontier 'rms_lateral,speed': unknown metric 'speed'" in err
    assert not out.exists()
