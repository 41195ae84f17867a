"""Smoothed polyline centre lines: the deviation bound, the spline, and steering jitter."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from utpp.roads.commonroad import read_commonroad
from utpp.roads.curve import CurveRoad
from utpp.roads.smoothing import smooth_polyline, steering_jitter
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment
from utpp.study.experiments import run_config

ROOT = Path(__file__).resolve().parents[1]


def _polyline_distance(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Brute force: distance of each point from the nearest of all pieces of the polyline."""
    a, b = v[:-1][None], v[1:][None]
    ab = b - a
    t = np.clip(np.sum((q[:, None] - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    foot = a + t[..., None] * ab
    return np.min(np.hypot(*np.moveaxis(q[:, None] - foot, -1, 0)), axis=1)


@pytest.mark.parametrize("bound", [0.1, 0.05, 0.01])
def test_deviation_bound_on_a_real_route(bound):
    network = read_commonroad(MAPS / "commonroad" / "DEU_Starnberg-1_1_T-1.xml")
    v = network.route_centerline(["4", "74", "35", "40", "106", "21", "88"])
    curve = smooth_polyline(v, bound)
    s = np.linspace(0.0, curve.length, 40001)
    dist = _polyline_distance(curve.point(s), v)
    assert dist.max() <= bound * 1.05  # measured densely, by brute force over all pieces
    assert curve.deviation <= bound
    ends = curve.point(np.array([0.0, curve.length]))
    assert np.hypot(*(ends - v[[0, -1]]).T).max() <= bound  # covers the polyline end to end


def test_spline_derivatives_are_consistent():
    t = np.linspace(0, 1.5 * math.pi, 25)
    v = np.column_stack((30 * np.cos(t), 30 * np.sin(t)))
    curve = smooth_polyline(v, 0.2)  # more than the chords' sagitta, 5.9^2 / (8 30) = 0.145 m
    s = np.linspace(5.0, curve.length - 5.0, 50)
    h = 1e-5
    fd = (curve.point(s + h) - curve.point(s - h)) / (2 * h)
    np.testing.assert_allclose(curve.derivatives(s)[1], fd, atol=1e-7)
    # a circle of radius 30 m: the spline's curvature is close to 1/30 away from the ends
    k = curve.curvature(s)
    assert np.all((k > 0.015) & (k < 0.04))  # the circle's 1/30 = 0.033, recovered
    road = CurveRoad(curve)  # compiles to the same table as any curve
    assert road.length == pytest.approx(curve.length)


def test_bound_too_tight_is_refused():
    network = read_commonroad(MAPS / "commonroad" / "DEU_Starnberg-1_1_T-1.xml")
    v = network.route_centerline(["4", "74", "35", "40", "106", "21", "88"])
    with pytest.raises(ValueError, match="even the least smoothed spline leaves the polyline"):
        smooth_polyline(v, 1e-4)


def test_bad_bound():
    v = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]])
    for bad, match in ((0.0, "must be > 0"), (math.nan, "finite"), ("1", "finite")):
        with pytest.raises(ValueError, match=match):
            smooth_polyline(v, bad)


def test_jitter_at_vertices_osculating():
    """With the osculating look-ahead the Menger circle jumps from vertex to vertex on the
    polyline; on the smoothed centre line the circles come from the spline's own points."""
    cfg = load_config(EXAMPLES / "lanelet2_route_pp.toml")
    cfg = apply_overrides(cfg, {"controller.lookahead_point": "osculating"})
    plain = run_config(cfg)
    smooth = run_config(apply_overrides(cfg, {"road.smoothing": 0.01}))
    a = steering_jitter(plain.steer[0, : int(plain.rows[0])], plain.dt)
    b = steering_jitter(smooth.steer[0, : int(smooth.rows[0])], smooth.dt)
    assert b["max_jerk"] < a["max_jerk"]
    assert build_experiment(cfg).road.length > 150.0


def test_jitter_statistics_closed_form():
    dt = 0.1
    steer = 0.01 * np.arange(10.0) ** 2  # constant second difference 0.02
    j = steering_jitter(steer, dt)
    assert j["rms_jerk"] == pytest.approx(0.02 / dt**2)
    assert j["max_jerk"] == pytest.approx(0.02 / dt**2)
    assert j["rms_rate"] == pytest.approx(np.sqrt(np.mean((np.diff(steer) / dt) ** 2)))
    with pytest.raises(ValueError, match="at least 3 finite steps"):
        steering_jitter([0.0, np.nan, 1.0], dt)
