"""``utpp report``: the replay data against independent computations, the page's contents,
and the page itself in a real browser (headless Chromium)."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from utpp.cli import main
from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment, build_road
from utpp.viz.report import ReportError, replay_controller, report_data, road_outline, write_report
from utpp.viz.report.page import MM, decode, encode, folder_replays, parse_runs

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
CURVES = EXAMPLES / "curves_utpp.toml"
XODR = MAPS / "opendrive" / "esmini" / "curves.xodr"


def _short(path: Path, tmp: Path, name: str, **overrides: object) -> Path:
    config = apply_overrides(load_config(path), overrides)
    out = tmp / f"{name}.toml"
    out.write_text(dump_config(config), encoding="utf-8")
    return out


def _vehicle_frame(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World points (..., 2) in the vehicle frames of poses (..., 3)."""
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    dx, dy = points[..., 0] - poses[..., 0], points[..., 1] - poses[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


# --- the replay data ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("example", "extra"),
    [
        (CIRCLE, {}),
        (CURVES, {}),
        (CURVES, {"controller.lookahead_point": "osculating"}),
        (
            CURVES,
            {
                "noise.model": "measurement",
                "estimator.type": "ukf",
                "uncertainty.vehicle.sigma_x": 0.05,  # a positive definite filter
            },
        ),
    ],
    ids=["circle", "curves", "curves-osculating", "curves-measured-ukf"],
)
def test_utpp_steering_is_the_ut_mean_of_the_sigma_targets(example, extra):
    """The steering the simulator applied is the UT mean (paper eq. 3-5) of the pursuit
    angles ``arctan(2 L y / d^2)`` (eq. 23) toward the 7 recomputed targets, each in its own
    sigma point's frame (sigma points of the pose the controller saw: with the UKF its
    filtered mean and the Cholesky factor of its covariance): the targets are the ones the
    controller used. alpha = 1 spreads the sigma points, so a wrong sigma target changes the
    mean."""
    config = apply_overrides(
        load_config(example),
        {"ut.alpha": 1.0, "simulation.runs": 2, "simulation.steps": 120, **extra},
    )
    replay = replay_controller("utpp", config)
    r = replay.result
    ut = config.ut
    scale = ut["alpha"] ** 2 * (3 + ut["kappa"])  # L + lambda
    n = int(r.row_counts.min())
    if r.estimate_cov is None:
        assert r.observed is None
        factor = np.broadcast_to(build_experiment(config).controller.covariance.factor, (3, 3))
        factor = np.broadcast_to(factor, (r.runs, n, 3, 3))
        seen = r.poses[:, :n]
    else:
        factor = np.linalg.cholesky(r.estimate_cov[:, :n])  # P = S S^T, positive definite
        seen = r.observed[:, :n]
    root = factor * math.sqrt(scale)
    # sigma poses in the order of the targets: +S_1, -S_1, +S_2, -S_2, +S_3, -S_3
    offsets = np.zeros((r.runs, n, 7, 3))
    for j in range(3):
        offsets[:, :, 1 + 2 * j], offsets[:, :, 2 + 2 * j] = root[..., j], -root[..., j]
    poses = seen[:, :, None, :] + offsets
    local = _vehicle_frame(poses, replay.targets[:, :n])
    d = replay.distance[:, :n, None]
    angles = np.arctan(2.0 * replay.wheelbase * local[..., 1] / d**2)
    weights = np.full(7, 1.0 / (2.0 * scale))
    weights[0] = 1.0 - 6.0 / (2.0 * scale)
    mean = angles @ weights
    assert np.isfinite(mean).all()
    np.testing.assert_allclose(mean, r.steer[:, :n], rtol=0, atol=1e-9)
    if "controller.lookahead_point" not in extra:  # exact: on the look-ahead circle
        ring = np.hypot(local[..., 0], local[..., 1])
        np.testing.assert_allclose(ring, d.repeat(7, -1), atol=1e-6)


def test_pp_steering_points_at_the_lookahead_point():
    config = apply_overrides(
        load_config(CURVES),
        {"controller.type": "pp", "simulation.runs": 2, "simulation.steps": 150},
    )
    replay = replay_controller("pp", config)
    r = replay.result
    local = _vehicle_frame(r.poses, replay.targets[:, :, 0])
    angle = np.arctan(2.0 * replay.wheelbase * local[..., 1] / replay.distance**2)
    np.testing.assert_allclose(angle, r.steer, atol=1e-9)
    assert np.isnan(replay.targets[:, :, 1:]).all()  # no sigma points for PP
    # on the road: the target's distance to the centre line is ~0 (table tolerance)
    outline = road_outline(replay.road, spacing=0.05)
    pts = replay.targets[0, :, 0]
    gap = np.min(np.hypot(*(pts[:, None, :] - outline.center[None, ::1, :]).transpose(2, 0, 1)), 1)
    assert gap.max() < 0.05


def test_lane_edges_are_half_the_file_width_either_side():
    """curves.xodr's lane -1 has the constant width a of its <width> record (read here from
    the XML): the edges are a apart, and the tracked lane centre is midway between them."""
    lane = next(e for e in ET.parse(XODR).iter("lane") if e.get("id") == "-1")
    width = float(lane.find("width").get("a"))
    config = load_config(CURVES)
    outline = road_outline(build_road(config.road), spacing=1.0)
    assert outline.left is not None and outline.right is not None and outline.band is None
    np.testing.assert_allclose(
        np.hypot(*(outline.left - outline.right).T), width, rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(0.5 * (outline.left + outline.right), outline.center, atol=1e-6)


def test_circle_has_no_lane_edges_but_the_metric_band():
    outline = road_outline(build_road(load_config(CIRCLE).road), band=1.75)
    assert outline.left is None and outline.band == 1.75 and outline.closed
    np.testing.assert_allclose(np.hypot(outline.center[:, 0], outline.center[:, 1] - 5.0), 5.0)


def test_encoding_round_trips_to_its_rounding():
    rng = np.random.default_rng(1)
    values = np.cumsum(rng.normal(size=500)) * 3.0
    codes = encode(values, MM)
    assert all(isinstance(c, int) for c in codes)
    back = decode(codes, MM)
    assert np.max(np.abs(back - values)) <= 0.5 / MM + 1e-12
    with pytest.raises(ValueError, match="finite"):
        encode(np.array([0.0, np.nan]), MM)


def test_parse_runs():
    assert parse_runs(None, 3) == [0, 1, 2]
    assert parse_runs(None, 1000) == list(range(20))  # the default: the first 20
    assert parse_runs("2,0-1", 5) == [0, 1, 2]
    for bad in ("5", "x", "3-1", ""):
        with pytest.raises(ReportError, match="--runs"):
            parse_runs(bad, 5)


# --- folders --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def compare_folder(tmp_path_factory) -> Path:
    """A compare of pp and utpp on curves.xodr, 3 runs over the whole road."""
    tmp = tmp_path_factory.mktemp("report")
    cfg = _short(CURVES, tmp, "curves", **{"simulation.runs": 3})
    out = tmp / "compare"
    assert main(["compare", str(cfg), "--controllers", "pp,utpp", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("report_sweep")
    cfg = _short(CIRCLE, tmp, "circle", **{"simulation.steps": 40})
    out = tmp / "sweep"
    args = ["sweep", str(cfg), "--param", "uncertainty.vehicle.sigma_y=0.05,0.1"]
    args += ["--param", "ut.alpha=0.001,1", "--controllers", "pp,utpp", "--runs", "3"]
    assert main([*args, "--workers", "1", "--out", str(out)]) == 0
    return out


def test_compare_replays_reproduce_the_folder(compare_folder):
    replays, keep = folder_replays(compare_folder, "1-2")
    assert [rp.label for rp in replays] == ["pp", "utpp"] and keep == [0, 1]
    assert replays[0].result.first_run == 1


def test_a_folder_that_does_not_reproduce_is_refused(compare_folder, tmp_path):
    copy = tmp_path / "edited"
    shutil.copytree(compare_folder, copy)
    text = (copy / "metrics.csv").read_text().splitlines()
    cells = text[1].split(",")
    cells[2] = repr(float(cells[2]) + 1e-3)  # rms_lateral of pp run 0
    (copy / "metrics.csv").write_text("\n".join([text[0], ",".join(cells), *text[2:]]) + "\n")
    with pytest.raises(ReportError, match=r"run 0 of 'pp' does not reproduce \(rms_lateral"):
        report_data(copy)


def test_page_is_self_contained_and_small(compare_folder):
    path = write_report(compare_folder)
    assert path == compare_folder / "report.html"
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "http://" not in html and "https://" not in html and "<link" not in html
    blob = re.search(r'<script type="application/json" id="utpp-data">(.*?)</script>', html, re.S)
    data = json.loads(blob.group(1))
    assert data["kind"] == "compare" and [c["label"] for c in data["controllers"]] == ["pp", "utpp"]
    assert len(data["controllers"][1]["runs"]) == 3
    # 3 runs of 2 controllers over 1.15 km: well under 1 MB (20 runs: about 3 MB)
    assert path.stat().st_size < 1_000_000
    run = data["controllers"][1]["runs"][0]
    assert len(run["sig"]) == 12 and run["n"] == len(run["x"])
    # the summary rows are summary.csv's
    kinds = {r[0] for r in data["summary"]}
    assert kinds == {"mean", "proportion", "difference"}


def test_simulate_folder_under_the_measurement_model(tmp_path):
    """A simulate folder without trajectories: the runs come back from config.toml, with
    the filtered pose the controller saw (ox, oy) where it differs from the true one."""
    cfg = _short(
        CIRCLE,
        tmp_path,
        "measured",
        **{
            "noise.model": "measurement",
            "estimator.type": "ukf",
            "uncertainty.vehicle.sigma_x": 0.05,
            "simulation.runs": 3,
            "simulation.steps": 50,
        },
    )
    out = tmp_path / "sim"
    assert main(["simulate", str(cfg), "--out", str(out), "--trajectories", "none"]) == 0
    data = report_data(out, "1-2")
    (ctrl,) = data["controllers"]
    assert [r["run"] for r in ctrl["runs"]] == [1, 2]
    replays, _ = folder_replays(out, "1-2")
    seen = decode(ctrl["runs"][0]["ox"], MM)
    np.testing.assert_allclose(seen, replays[0].result.observed[0, :, 0], atol=5e-4 + 1e-12)
    assert np.abs(seen - replays[0].result.poses[0, :, 0]).max() > 1e-3
    assert data["summary"][0][3] == "rms_lateral"  # in METRIC_NAMES order


def test_no_text_in_the_data_can_end_the_script():
    from utpp.viz.report.page import render

    html = render({"title": "a </script><b>", "kind": "sweep", "note": "</script><script>x"})
    assert html.count("</script>") == 2  # the data's and the page script's own
    assert "<title>a &lt;/script&gt;&lt;b&gt;</title>" in html
    blob = re.search(r'id="utpp-data">(.*?)</script>', html, re.S).group(1)
    assert json.loads(blob)["note"] == "</script><script>x"


def test_sweep_page_has_every_cell(sweep_folder):
    data = report_data(sweep_folder)
    assert data["kind"] == "sweep" and "controllers" not in data
    sw = data["sweep"]
    assert sw["shape"] == [2, 2] and [c["cell"] for c in sw["cells"]] == [0, 1, 2, 3]
    assert sw["cells"][3]["values"] == ["0.1", "1.0"]  # resolved (sweep.csv)


def test_interrupted_sweep_shows_its_finished_cells(sweep_folder, tmp_path):
    copy = tmp_path / "cut"
    shutil.copytree(sweep_folder, copy)
    (copy / "sweep.csv").unlink()
    (copy / "cells" / "cell_0001.csv").unlink()
    data = report_data(copy)
    assert [c["cell"] for c in data["sweep"]["cells"]] == [0, 2, 3]
    assert "(3 of 4 cells" in data["title"]


def test_cli_errors(tmp_path, capsys, sweep_folder):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a utpp result folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["animate", str(sweep_folder), "--out", str(tmp_path / "a.gif")]) == 2
    assert "a sweep keeps no runs" in capsys.readouterr().err


# --- in a browser ---------------------------------------------------------------------------

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _chromium() -> str | None:
    for name in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if name and os.access(name, os.X_OK):
            return name
    return None


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """A headless Chromium driven by playwright. Skipped only where none is installed and
    neither UTPP_REQUIRE_BROWSER=1 nor CI is set (.ci/run sets the first and installs
    chromium); a failure there."""
    ci = os.environ.get("CI", "").lower() not in ("", "0", "false", "no")
    required = os.environ.get("UTPP_REQUIRE_BROWSER") == "1" or ci
    exe = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if exe is None or sync_playwright is None:
        why = (
            "no Chromium found (apt-get install chromium)"
            if exe is None
            else "the playwright package is not installed (pip install -e '.[test]')"
        )
        if required:
            pytest.fail(f"browser test required (UTPP_REQUIRE_BROWSER=1 or CI) but {why}")
        pytest.skip(f"browser test: {why}")
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=exe,
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1200, "height": 900},
        )
        try:
            yield context
        finally:
            context.close()


def _open(context, path: Path):
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri(), wait_until="load")
    page.wait_for_function("window.utppReport && window.utppReport.ready", timeout=20_000)
    return page, errors


def _pixels(png: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _grey(img: np.ndarray) -> int:
    """Pixels of the road's greys (centre line #555, lane edges #9a9a9a, antialiased)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((abs(r - g) < 10) & (abs(g - b) < 10) & (r > 60) & (r < 215)).sum())


def _near(img: np.ndarray, hex_color: str, tol: int = 60) -> int:
    rgb = np.array([int(hex_color[i : i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(img - rgb).max(axis=-1) < tol).sum())


def test_compare_page_in_chromium(browser, compare_folder):
    path = write_report(compare_folder)
    page, errors = _open(browser, path)
    img = _pixels(page.locator("#view").screenshot())
    assert _grey(img) > 3000  # 1.15 km of road, its lane edges, over ~1200 px
    assert _near(img, "#ff7f0e") > 20  # utpp's vehicle (drawn last, over pp's)
    blank = _pixels(page.locator("#play").screenshot())  # no road there
    assert _grey(blank) < _grey(img) / 10
    assert page.evaluate("utppReport.step") == 0
    page.click("#play")
    page.wait_for_function("utppReport.step > 5", timeout=15_000)
    page.click("#play")  # pause
    step = page.evaluate("utppReport.step")
    assert int(page.input_value("#slider")) == step > 5
    # the page decodes the values the simulator gave, to their rounding (mm, 1e-4 rad)
    replays, _ = folder_replays(compare_folder, "0")
    r = replays[1].result
    for key, want, tol in (
        ("x", r.poses[0, 700, 0], 5e-4),
        ("lat", r.lateral[0, 700], 5e-4),
        ("steer", r.steer[0, 700], 5e-5),
        ("tx", replays[1].targets[0, 700, 0, 0], 5e-4),
    ):
        got = page.evaluate(f"utppReport.sample(1, 0, '{key}', 700)")
        assert abs(got - want) <= tol + 1e-9, key
    # another run, then the sortable table: click a header twice, the order reverses
    page.select_option("#run", "2")
    assert page.evaluate("utppReport.run") == 2
    header = page.locator("#summary table").first.locator("th").nth(4)  # mean
    header.click()
    first = page.locator("#summary table").first.locator("tbody tr").first.inner_text()
    header.click()
    assert page.locator("#summary table").first.locator("tbody tr").first.inner_text() != first
    # a per-run row selects that run
    page.locator("#runs tbody tr").nth(1).click()
    assert page.evaluate("utppReport.run") in (0, 1, 2)
    assert errors == []


def test_sweep_heatmap_in_chromium(browser, sweep_folder):
    path = write_report(sweep_folder)
    page, errors = _open(browser, path)
    assert page.locator("#heatmap td.cell").count() == 4
    page.click("#heatmap td.cell[data-cell='3']")
    detail = page.locator("#cell-detail").inner_text()
    assert "ut.alpha = 1" in detail and "RMS lateral offset" in detail
    page.select_option("#quantity", "mean|pp|rms_steer")
    assert page.locator("#heatmap td.cell").count() == 4
    assert errors == []


def test_a_manoeuvre_folder_is_refused_with_a_clear_error(tmp_path: Path) -> None:
    from utpp.cli import main

    out = tmp_path / "parking"
    assert main(["simulate", str(EXAMPLES / "parallel_parking.toml"), "--out", str(out)]) == 0
    for command in (["report", str(out)], ["animate", str(out), "--out", str(tmp_path / "a.gif")]):
        assert main(command) == 2
    assert not (out / "report.html").exists()
