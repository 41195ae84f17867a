"""Property-based: finite steering within the limit for any pose near a road."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from utpp.controllers import PHYSICAL_STEER_LIMIT, PurePursuit, UnscentedPurePursuit
from utpp.roads import Circle, Line
from utpp.uncertainty.unscented import PoseCovariance, SigmaPoints

roads = st.one_of(
    st.builds(Line, st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi)),
    st.builds(
        Circle,
        st.floats(-10, 10),
        st.floats(-10, 10),
        st.floats(0.5, 50),
        st.sampled_from(["ccw", "cw"]),
    ),
)


@settings(max_examples=300, deadline=None)
@given(
    road=roads,
    station=st.floats(-20, 20),
    offset=st.floats(-3, 3),
    yaw=st.floats(-4, 4),
    stds=st.tuples(st.floats(0, 2), st.floats(0, 2), st.floats(0, 1.5)),
    alpha=st.sampled_from([1e-3, 0.1, 1.0]),
    gain=st.floats(0.2, 3.0),
    max_steer=st.one_of(st.none(), st.floats(0.05, 1.5)),
)
def test_finite_steering_within_limit(road, station, offset, yaw, stds, alpha, gain, max_steer):
    if isinstance(road, Line):
        xy = road.point_at(station, offset)
    else:
        ang = station / 3.0
        rho = max(road.radius - road.sense * offset, 0.0)
        xy = np.array([road.xc + rho * math.cos(ang), road.yc + rho * math.sin(ang)])
    pose = np.array([*xy, yaw])
    pp = PurePursuit(lookahead_gain=gain, max_steer=max_steer)
    limit = PHYSICAL_STEER_LIMIT if max_steer is None else min(max_steer, PHYSICAL_STEER_LIMIT)
    cov = PoseCovariance.from_std(*stds)
    for controller in (pp, UnscentedPurePursuit(pp, cov, SigmaPoints(alpha))):
        out = controller.steer(road, pose, 1.0)
        assert np.isfinite(out.angle) and abs(float(out.angle)) <= limit
        assert out.fallback.dtype == bool
