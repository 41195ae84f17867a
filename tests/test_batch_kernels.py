"""The public batch queries give the same bytes on one core (small batches) and on all
(from utpp.kernels.jit.PARALLEL_MIN items): the two compilations of one loop."""

from __future__ import annotations

import numpy as np
import pytest

from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.kernels.jit import PARALLEL_MIN
from utpp.roads import Circle
from utpp.roads.curve import CurveRoad, Polyline
from utpp.uncertainty.unscented import PoseCovariance

N = PARALLEL_MIN + 37  # above the bound: the parallel loop; its slices of 100: the serial one


def _poses(rng: np.random.Generator) -> np.ndarray:
    angle = rng.uniform(0.0, 2.0 * np.pi, N)
    radius = 10.0 + rng.normal(0.0, 0.3, N)
    yaw = angle + np.pi / 2 + rng.normal(0.0, 0.2, N)
    return np.stack((radius * np.cos(angle), 10.0 + radius * np.sin(angle), yaw), axis=-1)


def _in_slices(function, *arrays: np.ndarray) -> np.ndarray | tuple[np.ndarray, ...]:
    parts = [function(*(a[i : i + 100] for a in arrays)) for i in range(0, N, 100)]
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(p) for p in zip(*parts, strict=True))
    return np.concatenate(parts)


_T = np.linspace(-np.pi / 2, 1.4 * np.pi, 400)
ROADS = {
    "circle": Circle(0.0, 10.0, 10.0, "ccw"),
    "polyline": CurveRoad(
        Polyline(np.stack((10.0 * np.cos(_T), 10.0 + 10.0 * np.sin(_T)), axis=-1))
    ),
}


@pytest.mark.parametrize("name", sorted(ROADS))
def test_road_queries_are_the_same_bytes_on_one_core_and_on_all(name):
    road = ROADS[name]
    poses = _poses(np.random.default_rng(3))
    whole = road.lookahead(poses, 2.0)
    sliced = _in_slices(
        lambda p: (road.lookahead(p, 2.0).point, road.lookahead(p, 2.0).fallback), poses
    )
    np.testing.assert_array_equal(whole.point, sliced[0])
    np.testing.assert_array_equal(whole.fallback, sliced[1])
    if name == "polyline":
        stations = road.project(poses[:, :2])
        np.testing.assert_array_equal(stations, _in_slices(road.project, poses[:, :2]))
        curvature = road.curvature_at(stations)
        np.testing.assert_array_equal(curvature, _in_slices(road.curvature_at, stations))


@pytest.mark.parametrize("controller", ["pp", "utpp"])
def test_steering_is_the_same_bytes_on_one_core_and_on_all(controller):
    road = ROADS["polyline"]
    covariance = PoseCovariance.from_std(0.1, 0.1, 0.02)
    law = PurePursuit() if controller == "pp" else UnscentedPurePursuit(covariance=covariance)
    poses = _poses(np.random.default_rng(4))
    whole = law.steer(road, poses, 5.0)
    sliced = _in_slices(
        lambda p: (law.steer(road, p, 5.0).angle, law.steer(road, p, 5.0).fallback), poses
    )
    np.testing.assert_array_equal(whole.angle, sliced[0])
    np.testing.assert_array_equal(whole.fallback, sliced[1])
