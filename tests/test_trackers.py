"""Rear-wheel feedback and LQR steering: against their PythonRobotics anchors, and the
convergence bar on the paper's circle.

The anchors are PythonRobotics' own scripts (``PathTracking/rear_wheel_feedback_control``,
``PathTracking/lqr_steer_control``), loaded from :data:`ANCHORS` at test time. Where that
folder is missing (a clean clone) these tests are skipped with the reason, unless
``UTPP_REQUIRE_ANCHORS`` is set, where they fail.

Conventions read from the anchors, and utpp's:

* reference point: the rear axle in both (the anchors' ``State.update`` moves ``(x, y)`` by
  ``v (cos yaw, sin yaw) dt``, the rear-axle kinematic bicycle; utpp's poses are rear axle);
* lateral error ``e``: left of the path positive in both (the anchors sign the distance by
  ``yaw_ref - atan2(path - pose) > 0``, which holds for a pose left of the path);
* heading error ``theta_e = wrap(yaw - yaw_ref)`` in both; curvature left-turn positive.

Differences, explained where the laws are not the same:

* rear-wheel: the anchor returns 0 where ``theta_e == 0`` (its ``sin(theta_e) / theta_e``
  is 0/0 there); utpp takes the limit 1 (a pose with ``e != 0`` and no heading error is still
  steered back). Elsewhere the two agree to rounding.
* LQR: the anchor takes ``e'`` and ``theta_e'`` as backward differences over the last period
  and solves the Riccati equation by a fixed-point iteration that stops at a change of 0.01;
  utpp takes the kinematic model's rates at the decision and ``solve_discrete_are``. With the
  anchor's differences equal to those rates and its Riccati solve replaced by scipy's, the
  two agree to rounding; the anchor's own stopped iteration changes the steering by the
  amount measured in :func:`test_lqr_anchor_iteration_is_not_converged`.
* rear-wheel's course: the anchor's ``calc_track_error`` returns the *squared* distance as
  ``e`` (its optimizer's objective), so its closed loop runs the law on ``e^2``; utpp runs
  it on the distance (:func:`test_rear_wheel_reads_the_anchors_error_signs`). The steering
  law itself is compared on the errors given to it.
* the anchors find the nearest point by an optimizer on a spline (rear-wheel) or the
  nearest waypoint (LQR); utpp projects on its road. The tests give both the same point.
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from utpp.controllers.trackers import LqrSteering, RearWheelFeedback, lqr_gains
from utpp.roads import Circle
from utpp.sim.config import apply_overrides
from utpp.sim.experiment import build_experiment
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate

ANCHORS = Path("/work/shared/anchors/pythonrobotics")
"""The PythonRobotics checkout holding ``PathTracking/`` (with its ``utils`` and
``PathPlanning`` packages, which the scripts import)."""


def load_anchor(relative: str):
    """The anchor script ``ANCHORS / relative`` as a module (matplotlib on Agg), or a skip
    (a failure with ``UTPP_REQUIRE_ANCHORS`` set) when it is missing."""
    path = ANCHORS / relative
    if not path.is_file():
        reason = f"PythonRobotics anchor {path} not found"
        if os.environ.get("UTPP_REQUIRE_ANCHORS"):
            pytest.fail(reason + " (UTPP_REQUIRE_ANCHORS is set)")
        pytest.skip(reason)
    os.environ.setdefault("MPLBACKEND", "Agg")
    if str(ANCHORS) not in sys.path:
        sys.path.append(str(ANCHORS))
    name = "anchor_" + path.stem
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# the paper's circle: centre (0, 5), radius 5, counter-clockwise (left turns, kappa = 1/R)
CENTRE, RADIUS = np.array([0.0, 5.0]), 5.0


def circle_states(rng, n, max_offset=0.4, max_heading=0.4):
    """Poses near the circle with their exact path errors: ``(poses, e, theta, phi)`` with
    ``phi`` the polar angle of the nearest point (road heading ``phi + pi/2``)."""
    phi = rng.uniform(-math.pi, math.pi, n)
    e = rng.uniform(-max_offset, max_offset, n)
    theta = rng.uniform(-max_heading, max_heading, n)
    r = RADIUS - e  # left of a ccw circle is inside
    x = CENTRE[0] + r * np.cos(phi)
    y = CENTRE[1] + r * np.sin(phi)
    yaw = phi + math.pi / 2 + theta
    return np.stack((x, y, yaw), -1), e, theta, phi


def test_rear_wheel_matches_its_anchor():
    rw = load_anchor("PathTracking/rear_wheel_feedback_control/rear_wheel_feedback_control.py")
    road = Circle(0.0, 5.0, RADIUS, "ccw")
    poses, e, _, phi = circle_states(np.random.default_rng(3), 200)
    v = 2.5
    ours = RearWheelFeedback(rw.L, rw.KTH, rw.KE).steer(road, poses, v).angle
    want = [
        rw.rear_wheel_feedback_control(
            rw.State(*pose, v=v), float(ei), 1.0 / RADIUS, float(p + math.pi / 2)
        )
        for pose, ei, p in zip(poses, e, phi, strict=True)
    ]
    np.testing.assert_allclose(ours, want, rtol=0, atol=1e-9)


def test_rear_wheel_reads_the_anchors_error_signs():
    """The anchor's own error computation on the circle: its sign of ``e`` (left positive),
    curvature and road heading are utpp's; its *size* is the squared distance (the
    optimizer's objective ``fmin_cg(...)[1]``, returned as ``e``) and its spline parameter
    is not the arc length (``sqrt(cumsum(dx^2) + cumsum(dy^2))``), so its closed loop feeds
    the law ``e^2``: utpp feeds it the distance, as the law (Samson) is written."""
    rw = load_anchor("PathTracking/rear_wheel_feedback_control/rear_wheel_feedback_control.py")
    s = np.linspace(0.0, math.pi * RADIUS, 400)  # half the circle from the bottom point
    px = CENTRE[0] + RADIUS * np.sin(s / RADIUS)
    py = CENTRE[1] - RADIUS * np.cos(s / RADIUS)
    course = rw.CubicSplinePath(px, py)
    param = np.append([0], (np.cumsum(np.diff(px) ** 2) + np.cumsum(np.diff(py) ** 2)) ** 0.5)
    road = Circle(0.0, 5.0, RADIUS, "ccw")
    for ei, i in ((0.3, 100), (-0.2, 200)):
        phi = s[i] / RADIUS - math.pi / 2
        x, y = CENTRE + (RADIUS - ei) * np.array([math.cos(phi), math.sin(phi)])
        e, k, yaw_ref, _ = course.calc_track_error(x, y, param[i])
        ours = float(road.lateral_offset(np.array([x, y])))
        assert ours == pytest.approx(ei, abs=1e-12)
        assert e == pytest.approx(math.copysign(ei * ei, ours), abs=1e-6)
        assert k == pytest.approx(1.0 / RADIUS, rel=1e-4)
        assert yaw_ref == pytest.approx(phi + math.pi / 2, abs=1e-6)


def test_rear_wheel_steers_back_without_heading_error():
    """Where the anchor returns 0 (``theta_e = 0``), utpp's limit steers toward the road."""
    road = Circle(0.0, 5.0, RADIUS, "ccw")
    pose = np.array([0.0, 0.5, 0.0])  # 0.5 m left (inside), aligned with the road
    plain = RearWheelFeedback(1.0, 1.0, 0.5).steer(road, pose, 1.0).angle
    feed_forward = math.atan(1.0 * (1.0 / RADIUS) / (1.0 - 0.5 / RADIUS))
    expected = math.atan(1.0 * (1.0 / (RADIUS - 0.5) - 0.5 * 0.5))  # omega / v, sinc = 1
    assert float(plain) == pytest.approx(expected, abs=1e-12)
    assert float(plain) < feed_forward  # turned right of the feed-forward: back out


def _lqr_anchor(monkeypatch, exact):
    lq = load_anchor("PathTracking/lqr_steer_control/lqr_steer_control.py")
    if exact:
        from scipy.linalg import solve_discrete_are

        monkeypatch.setattr(lq, "solve_DARE", solve_discrete_are)
    return lq


def _lqr_cases(lq, n=100):
    """Anchor inputs on waypoints of the circle: each pose on the normal of waypoint ``i``
    (so that the anchor's nearest waypoint is ``i``), and ``pe``, ``pth_e`` whose backward
    differences are utpp's rates with the wheels at ``applied``."""
    rng = np.random.default_rng(11)
    s = np.arange(0.0, 2 * math.pi * RADIUS, 0.05)
    phi = s / RADIUS - math.pi / 2
    cx, cy = CENTRE[0] + RADIUS * np.cos(phi), CENTRE[1] + RADIUS * np.sin(phi)
    cyaw, ck = phi + math.pi / 2, np.full(s.size, 1.0 / RADIUS)
    idx = rng.integers(0, s.size, n)
    e = rng.uniform(-0.3, 0.3, n)
    theta = rng.uniform(-0.3, 0.3, n)
    applied = rng.uniform(-0.3, 0.3, n)
    poses = np.stack(
        (
            CENTRE[0] + (RADIUS - e) * np.cos(phi[idx]),
            CENTRE[1] + (RADIUS - e) * np.sin(phi[idx]),
            cyaw[idx] + theta,
        ),
        -1,
    )
    return (cx, cy, cyaw, ck), poses, e, theta, applied


@pytest.mark.parametrize("v", [1.0, 2.78])
def test_lqr_matches_its_anchor_with_an_exact_riccati_solve(monkeypatch, v):
    lq = _lqr_anchor(monkeypatch, exact=True)
    course, poses, e, theta, applied = _lqr_cases(lq)
    road = Circle(0.0, 5.0, RADIUS, "ccw")
    law = LqrSteering(lq.L, v, lq.dt, tuple(np.diag(lq.Q)), float(lq.R[0, 0]))
    ours = law.steer(road, poses, v, applied=applied).angle
    k = 1.0 / RADIUS
    rate_e = v * np.sin(theta)
    rate_th = v * np.tan(applied) / lq.L - v * k * np.cos(theta) / (1 - k * e)
    want = []
    for i, pose in enumerate(poses):
        state = lq.State(*pose, v=v)
        pe, pth = e[i] - lq.dt * rate_e[i], theta[i] - lq.dt * rate_th[i]
        delta, _, e_a, th_a = lq.lqr_steering_control(state, *course, pe, pth)
        assert e_a == pytest.approx(e[i], abs=1e-12)  # the same point and error sign
        assert th_a == pytest.approx(theta[i], abs=1e-12)
        want.append(delta)
    np.testing.assert_allclose(ours, want, rtol=0, atol=1e-9)


def test_lqr_gains_solve_the_riccati_equation():
    """``K`` against the DARE's defining equation (scipy-independent residual) and the
    closed loop ``A - B K`` stable."""
    v, dt, big_l = 1.0, 0.1, 1.0
    k = np.array(lqr_gains(v, dt, big_l, (1.0, 1.0, 1.0, 1.0), 1.0))
    a = np.eye(4)
    a[0, 1], a[1, 2], a[2, 3] = dt, v, dt
    a[1, 1] = a[3, 3] = 0.0
    b = np.zeros((4, 1))
    b[3, 0] = v / big_l
    # fixed point of the Riccati recursion from the gain's own X: iterate to convergence
    x = np.eye(4)
    for _ in range(20000):
        g = np.linalg.solve(1.0 + b.T @ x @ b, b.T @ x @ a)
        x = a.T @ x @ a - a.T @ x @ b @ g + np.eye(4)
    k_iter = np.linalg.solve(1.0 + b.T @ x @ b, b.T @ x @ a)[0]
    np.testing.assert_allclose(k, k_iter, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(a - b @ k[None, :]))) < 1.0


def test_lqr_anchor_iteration_is_not_converged(monkeypatch):
    """The anchor's own Riccati iteration (stops at a change < 0.01) differs from the exact
    gains by a measurable amount: why the anchor comparison uses the exact solve."""
    lq = _lqr_anchor(monkeypatch, exact=False)
    v = 2.78
    a = np.zeros((4, 4))
    a[0, 0], a[0, 1], a[1, 2], a[2, 2], a[2, 3] = 1.0, lq.dt, v, 1.0, lq.dt
    b = np.zeros((4, 1))
    b[3, 0] = v / lq.L
    k_anchor = lq.dlqr(a, b, lq.Q, lq.R)[0][0]
    k_exact = np.array(lqr_gains(v, lq.dt, lq.L, (1.0, 1.0, 1.0, 1.0), 1.0))
    gap = float(np.max(np.abs(k_anchor - k_exact)))
    assert 1e-6 < gap < 0.5


@pytest.mark.parametrize("kind", ["rear-wheel", "lqr"])
def test_converges_from_half_a_metre_off_the_paper_circle(kind):
    """The paper's circle starts 0.5 m inside; noise off, within 5 cm from t = 20 s on."""
    config = paper_config("circle", "utpp_with_noise")
    config = apply_overrides(
        config, {"controller.type": kind, "noise.enabled": False, "simulation.runs": 1}
    )
    e = build_experiment(config)
    result = simulate(**e.simulate_kwargs())
    lateral = np.asarray(result.lateral)[0]
    assert lateral[0] == pytest.approx(0.5)
    late = np.abs(lateral[round(20.0 / e.dt) :])
    assert late.size > 50 and np.all(np.isfinite(late))
    assert late.max() < 0.05
