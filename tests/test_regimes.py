"""The regime search ``utpp study --regimes``: Holm by intervals, the quick study."""

from __future__ import annotations

import csv
import io
import re

import numpy as np
import pytest
from scipy import stats as sstats

from utpp.cli import main
from utpp.sim.examples import EXAMPLES
from utpp.study.regimes import REGIMES, holm_levels, holm_verdicts, regime_config
from utpp.study.stats import mean_ci


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _classic_holm(p, alpha=0.05):
    """Holm (1979) by adjusted p-values: p_adj(i) = max_{j <= i} (m - j) p_(j)."""
    p = np.asarray(p)
    m = p.size
    order = np.argsort(p, kind="stable")
    adj = np.maximum.accumulate((m - np.arange(m)) * p[order])
    out = np.empty(m, dtype=bool)
    out[order] = adj <= alpha
    return out


@pytest.mark.parametrize("seed", range(5))
def test_holm_by_intervals_is_holm(seed):
    rng = np.random.default_rng(seed)
    samples = [rng.normal(rng.choice([0.0, 0.05, 0.1, 0.3, -0.2]), 1.0, 400) for _ in range(25)]
    p = [float(sstats.ttest_1samp(s, 0.0).pvalue) for s in samples]
    levels, ranks = holm_levels(p)
    intervals = [mean_ci(s, level=float(lv)) for s, lv in zip(samples, levels, strict=True)]
    verdicts = holm_verdicts(intervals, ranks)
    rejected = np.array([v != "not distinguishable" for v in verdicts])
    np.testing.assert_array_equal(rejected, _classic_holm(p))
    for s, v in zip(samples, verdicts, strict=True):
        if v == "smaller":
            assert np.mean(s) < 0
        elif v == "larger":
            assert np.mean(s) > 0


def test_holm_levels_by_rank():
    levels, ranks = holm_levels([0.04, 0.001, 0.5])
    np.testing.assert_array_equal(ranks, [1, 0, 2])
    np.testing.assert_allclose(levels, [1 - 0.05 / 2, 1 - 0.05 / 3, 1 - 0.05 / 1])


def test_every_regime_builds():
    for r in REGIMES:
        cfg = regime_config(r, runs=2, steps=5, seed=0)
        assert cfg.simulation["runs"] == 2


def test_quick_study(tmp_path, monkeypatch):
    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    monkeypatch.setattr("utpp.sim.progress.DELAY", 0.0)  # the bar from the start
    code = main(["study", "--regimes", "--quick", "--runs", "40", "--out", str(tmp_path)])
    assert code == 0
    done, total = map(int, re.findall(r"(\d+)/(\d+) \[", tty.getvalue())[-1])
    assert done == total > 0  # the bar's total grew with the refinements to the runs done
    text = (tmp_path / "regimes.md").read_text(encoding="utf-8")
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    assert heads[0] == "## Short answer"
    assert "Holm" in text and "## Is UTPP just a smoother PP?" in text
    with open(tmp_path / "regimes" / "cells.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["metric"] for r in rows} == {"rms_lateral", "rms_steer_rate"}
    for r in rows:  # every verdict follows from its Holm interval
        low, high = float(r["holm_low"]), float(r["holm_high"])
        if r["verdict"] == "larger":
            assert low > 0
        elif r["verdict"] == "smaller":
            assert high < 0
        assert low <= float(r["difference"]) <= high
        assert float(r["low95"]) >= low - 1e-15 and float(r["high95"]) <= high + 1e-15
    # the second-order limit equals UTPP at alpha = 0.001 to far below the intervals
    by = {(r["cell"], r["controller"], r["metric"]): float(r["mean"]) for r in rows}
    for cell in {r["cell"] for r in rows}:
        a = by[(cell, "UTPP alpha 0.001", "rms_lateral")]
        b = by[(cell, "UTPP second order", "rms_lateral")]
        assert abs(a - b) < 1e-6
    assert (tmp_path / "regimes" / "frontier-circle" / "frontier.csv").exists()


def test_tangency_probe_shows_the_kink_amplified():
    from utpp.study.regimes import tangency_probe

    rows = {r["gap_m"]: r for r in tangency_probe()}
    for gap in (1e-1, 1e-2, 1e-3):  # sigma points all on the intersection branch: O(alpha^2)
        assert abs(rows[gap]["difference_deg"]) < 1e-6
    for gap in (1e-4, 1e-5):  # one sigma point beyond tangency: the kink times ~1.7e5
        assert rows[gap]["utpp_deg"] == pytest.approx(89.0)
        assert abs(rows[gap]["second_order_deg"] - rows[gap]["pp_deg"]) < 1.0


def _cells(shift):
    """Two cells whose second-order RMS lateral offsets are UTPP's plus ``shift`` [m]."""
    from types import SimpleNamespace

    rng = np.random.default_rng(3)
    cells = []
    for key, s in zip(("a", "b"), shift, strict=True):
        ut = 0.2 + 0.01 * rng.standard_normal(50)
        so = ut + s + 1e-6 * rng.standard_normal(50)
        metrics = {
            "UTPP alpha 0.001": SimpleNamespace(rms_lateral=ut),
            "UTPP second order": SimpleNamespace(rms_lateral=so),
        }
        cells.append(SimpleNamespace(regime=SimpleNamespace(key=key), metrics=metrics))
    return cells


def test_second_order_words_follow_the_cells():
    from utpp.study.regime_document import _second_order_words

    parts = [
        {"case": "c", "where": "elsewhere", "poses": 9, "max_deg": 1e-6},
        {"case": "c", "where": "near tangency", "poses": 2, "max_deg": 150.0},
    ]
    text = _second_order_words(_cells((0.0, 0.0)), parts)
    assert "excludes 0 in 0 of 2: on these roads the paper's alpha behaves as" in text
    assert "part most at poses 'near tangency' (c: up to 150 deg)" in text
    text = _second_order_words(_cells((0.0, 0.003)), parts[:1])
    assert "within 3 mm" in text and "excludes 0 in 1 of 2 (`b`)" in text
    assert "behaves as" not in text and "'elsewhere'" in text


def test_tangency_words_follow_the_probe():
    from utpp.study.regime_document import _tangency_words
    from utpp.study.regimes import tangency_probe

    probe = tangency_probe()
    near = [{"case": "c", "where": "near tangency", "poses": 39, "max_deg": 178.0}]
    text = _tangency_words(probe, near)
    assert "differ by more than 0.01 deg at 2 of the 5 gaps, at gaps of 1e-04 m and smaller" in text
    assert "(below the spread)" in text and "+-89 degree guard in 2 of them" in text
    assert "the 39 'near tangency' poses differ by up to 178 degrees (two commands" in text
    assert "neither law is reliable" in text
    # a probe where the two laws agree, and closed-loop paths without a large difference
    agreeing = [{**r, "utpp_deg": r["second_order_deg"], "difference_deg": 0.0} for r in probe]
    text = _tangency_words(agreeing, [{**near[0], "max_deg": 1e-3}])
    assert "agree within 0.01 deg at all 5 gaps" in text and "guard" not in text
    assert "differ by at most 0.001 degrees" in text and "reliable" not in text
    assert "no pose along the closed-loop paths" in _tangency_words(probe, [])


def test_short_answer_with_a_win_keeps_the_parting_rows():
    from types import SimpleNamespace

    from utpp.study.regime_document import _short_answer

    win = SimpleNamespace(
        cell="a", controller="CI-PP", verdict="smaller", holm=SimpleNamespace(mean=-0.001),
        reference=0.1,
    )  # fmt: skip
    parts = [{"case": "c", "where": "near tangency", "poses": 2, "max_deg": 150.0}]
    text = "\n".join(_short_answer([win], [], _cells((0.0, 0.0)), {}, parts))
    assert "in 1 of 2 regimes: `a` (CI-PP: -1.00 mm, -1.0% of PP's 100.0 mm)" in text
    assert "part most at poses 'near tangency'" in text


def test_quick_study_with_extra_controllers(tmp_path):
    # a user's controller and a built-in one beside the study's: judged against PP in every
    # cell, in the same Holm family, and named in the document
    entry = f"{EXAMPLES / 'pp_feedforward.py'}:PurePursuitFeedForward"
    user = f"python:controller.entry={entry}"
    code = main(
        ["study", "--regimes", "--quick", "--runs", "20", "--out", str(tmp_path),
         "--controllers", f"{user},rear-wheel"]
    )  # fmt: skip
    assert code == 0
    with open(tmp_path / "regimes" / "cells.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    cells = {r["cell"] for r in rows}
    for name in (user, "rear-wheel"):
        assert {(r["cell"], r["metric"]) for r in rows if r["controller"] == name} == {
            (c, m) for c in cells for m in ("rms_lateral", "rms_steer_rate")
        }
    levels = {float(r["holm_level"]) for r in rows if r["metric"] == "rms_lateral"}
    assert len(levels) == len(cells) * 8  # one Holm family: 8 comparisons a cell, all ranked
    text = (tmp_path / "regimes.md").read_text(encoding="utf-8")
    assert f"`{user}`" in text and "`rear-wheel`" in text


def test_an_extra_controller_that_does_not_resolve_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["study", "--regimes", "--quick", "--out", str(out), "--controllers"]
    assert main([*argv, "python:controller.entry=missing.py:Nope"]) == 2
    assert main([*argv, "pp"]) == 2  # already one of the study's
    assert main(["study", "--out", str(out), "--controllers", "rear-wheel"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("utpp: error:") for line in err)
    assert "only with --regimes" in err[2]
    assert not out.exists()


def _differences(config, anchor):
    """The dotted keys where two resolved configs differ (``wheelbase`` and the steering
    limits follow the model's parameters and are not factors of their own)."""
    out = set()
    a, b = config.to_dict(), anchor.to_dict()
    for section in a:
        for key in set(a[section]) | set(b[section]):
            if a[section].get(key) != b[section].get(key):
                out.add(f"{section}.{key}")
    return out


def test_vehicle_cells_move_the_dynamic_anchor_one_or_two_factors():
    from utpp.study.regimes import QUICK, STD_RUNS, VEHICLE_CELLS, VEHICLE_RUNS

    cells = {r.key: r for r in REGIMES}
    assert tuple(k for k, r in cells.items() if r.axis) == VEHICLE_CELLS
    assert len(set(VEHICLE_CELLS)) == len(VEHICLE_CELLS)
    configs = {k: regime_config(cells[k], runs=2, steps=5, seed=0) for k in VEHICLE_CELLS}
    anchor = configs["st"]
    assert anchor.vehicle["model"] == "st" and anchor.vehicle["parameters"] == "bmw_320i"
    assert anchor.vehicle["speed"] == 15.0 and anchor.road["file"].endswith("curves.xodr")
    assert anchor.controller["lookahead_gain"] == 1.0
    assert anchor.controller["min_lookahead"] == 3.0
    factors = {
        "vehicle.model", "vehicle.speed", "vehicle.overrides", "vehicle.steer_time_constant",
        "vehicle.steer_delay", "road.file", "noise.model", "estimator.type",
        "noise.localization_delay",
    }  # fmt: skip
    limits = {"vehicle.wheelbase", "vehicle.max_steer_deg", "vehicle.max_steer_rate_deg"}
    road = {"road.road_id", "road.route", "road.s_start"}  # the Town03 route
    seen: dict[str, set] = {}
    for key, config in configs.items():
        moved = _differences(config, anchor) - limits - road
        assert moved <= factors, (key, moved)
        groups = {"road" if m == "road.file" else m for m in moved}
        groups -= {"estimator.type"}  # the UKF comes with the measurement model
        assert len(groups) <= 2, (key, moved)
        seen.setdefault("model", set()).add(config.vehicle["model"])
        seen.setdefault(config.road["file"].rsplit("/", 1)[-1], set()).add(config.vehicle["speed"])
        seen.setdefault("mu", set()).add(config.vehicle.get("overrides", {}).get("mu", 1.0))
        seen.setdefault("lag", set()).add(config.vehicle.get("steer_time_constant", 0.0))
        seen.setdefault("delay", set()).add(config.vehicle.get("steer_delay", 0.0))
        seen.setdefault("late", set()).add(config.noise.get("localization_delay", 0.0))
    assert seen["model"] == {"exact", "st", "std"}
    assert min(seen["curves.xodr"]) == 5.0 and max(seen["curves.xodr"]) == 30.0
    assert min(seen["Town03.xodr"]) == 5.0 and max(seen["Town03.xodr"]) == 30.0
    assert seen["mu"] == {1.0, 0.5, 0.3}
    assert min(seen["lag"]) == 0.0 and max(seen["lag"]) == 0.3
    assert min(seen["delay"]) == 0.0 and max(seen["delay"]) == 0.3
    assert min(seen["late"]) == 0.0 and max(seen["late"]) == 0.3
    # the exact bicycle with the BMW's wheelbase and steering limits
    exact = configs["st-exact"]
    assert exact.vehicle["wheelbase"] == anchor.vehicle["wheelbase"]
    assert exact.vehicle["max_steer_deg"] == anchor.vehicle["max_steer_deg"]
    # fewer runs where a run is dear
    assert cells["st-std"].cell_runs(10_000) == STD_RUNS < VEHICLE_RUNS
    assert cells["st-std"].steps < cells["st"].steps
    assert cells["st"].cell_runs(10_000) == VEHICLE_RUNS and cells["st"].cell_runs(40) == 40
    assert cells["circle"].cell_runs(10_000) == 10_000
    # the quick design holds the dynamic anchor
    assert "st-exact" in QUICK and set(QUICK) <= set(cells)


def test_town03_runs_stay_on_the_route():
    from utpp.sim.experiment import build_experiment

    town = {r.key: r for r in REGIMES if r.road == "town03"}
    for r in town.values():
        config = regime_config(r, runs=2, steps=r.steps, seed=0)
        road = build_experiment(config).road
        travel = config.vehicle["speed"] * config.simulation["dt"] * r.steps
        assert config.road["s_start"] + travel < road.length, r.key


def _judged(cell, controller, mean, ref, low, high, verdict):
    from utpp.study.regimes import Judged
    from utpp.study.stats import Interval

    ci = Interval(mean - ref, low, high, 2000, 0.95, "t")
    return Judged(cell, controller, "rms_lateral", mean, ref, ci, 0.99, ci, verdict)


def test_vehicle_section_counts_the_verdicts():
    from types import SimpleNamespace

    from utpp.study.regime_document import _AWARE, _vehicle_section

    def cell(key, axis):
        regime = SimpleNamespace(key=key, axis=axis, steps=150, cell_runs=lambda n: min(n, 1000))
        return SimpleNamespace(regime=regime)

    cells = [cell("a", "anchor"), cell("m1", "friction"), cell("m2", "friction"), cell("p", "")]
    by = {}
    ut = {"a": (0.101, "larger"), "m1": (0.098, "smaller"), "m2": (0.1, "not distinguishable")}
    for k, (mean, verdict) in ut.items():
        by[(k, "UTPP alpha 0.001")] = _judged(k, "UTPP alpha 0.001", mean, 0.1, mean - 0.1001,
                                              mean - 0.0999, verdict)  # fmt: skip
        for name in _AWARE[1:]:
            by[(k, name)] = _judged(k, name, 0.1005, 0.1, 0.0004, 0.0006, "larger")
        stanley = 4.0 if k == "m2" else 0.2
        by[(k, "Stanley")] = _judged(k, "Stanley", stanley, 0.1, stanley - 0.11,
                                     stanley - 0.09, "larger")  # fmt: skip
    text = "\n".join(_vehicle_section(cells, by, 10_000))
    assert "## Vehicles as they are" in text and "`p`" not in text
    assert (
        "In the 3 vehicle cells UTPP at alpha = 0.001 has a significantly smaller RMS lateral "
        "offset than PP in 1 (`m1`), a larger one in 1 (`a`) and is not distinguishable from PP "
        "in 1 (`m2`)."
    ) in text
    assert "Its largest difference from PP is -2.00 mm in `m1` (-2.00% of PP's 100.0 mm)" in text
    assert "beats PP significantly in 1 of the 3: `m1` (UTPP alpha 0.001: -2.00 mm" in text
    assert "- friction (`m1`, `m2`): UTPP - PP smaller in 1, not distinguishable in 1 of 2." in text
    assert "up to 40.0 times PP's (`m2`); in 1 cells (`m2`) it is 3.5 m or more" in text
    assert "| `m1` | friction | 1000 x 150 | 100.0 |" in text
    assert _vehicle_section([cells[-1]], by, 10_000) == []  # no vehicle cells: no section
