import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from utpp.frames import to_global, to_vehicle, wrap_angle

finite = st.floats(-1e3, 1e3, allow_nan=False)


def test_to_vehicle_known_values():
    # Vehicle at (1, 2) heading +90 deg: a point 3 m north of it is 3 m straight ahead,
    # a point 1 m east of it is 1 m to its right.
    pose = np.array([1.0, 2.0, math.pi / 2])
    pts = np.array([[1.0, 5.0], [2.0, 2.0]])
    np.testing.assert_allclose(to_vehicle(pts, pose), [[3.0, 0.0], [0.0, -1.0]], atol=1e-15)


@given(arrays(np.float64, (5, 3), elements=finite), arrays(np.float64, (5, 2), elements=finite))
def test_round_trip(poses, points):
    back = to_global(to_vehicle(points, poses), poses)
    np.testing.assert_allclose(back, points, atol=1e-9)


def test_batch_broadcasting():
    rng = np.random.default_rng(1)
    poses = rng.normal(size=(4, 7, 3))
    pts = rng.normal(size=(4, 7, 2))
    out = to_vehicle(pts, poses)
    for i in range(4):
        for j in range(7):
            c, s = math.cos(poses[i, j, 2]), math.sin(poses[i, j, 2])
            rot = np.array([[c, -s], [s, c]])
            np.testing.assert_allclose(out[i, j], rot.T @ (pts[i, j] - poses[i, j, :2]))


def test_wrap_angle():
    np.testing.assert_allclose(
        wrap_angle([3 * math.pi / 2, -3 * math.pi / 2, 0.1]), [-math.pi / 2, math.pi / 2, 0.1]
    )
