"""The MPC controller (``[controller] type = "mpc"``): its linearization against the
PythonRobotics anchor, the convergence and steering-rate bars, and runs that do not depend
on the batch.

The anchor (``PathTracking/model_predictive_speed_and_steer_control``) predicts the global
state ``(x, y, v, yaw)`` with speed and steering inputs (cvxpy); utpp's MPC predicts the path
errors ``(e, theta_e)`` at the vehicle's speed, steering only (OSQP). The formulations are
comparable in the linearized dynamics: the steering column of the yaw row (``v dt / (L
cos^2 delta)``, at the feed-forward angle) and the lateral response to the heading (``v
dt``) are checked to rounding; their solvers, horizons and costs differ and are not
compared. The anchor imports cvxpy at its top; the tests load it with a stand-in module
where cvxpy is not installed (its solver function, the only user of cvxpy, is not called).
"""

from __future__ import annotations

import math
import sys
import types

import numpy as np
import pytest

from test_trackers import load_anchor
from utpp.controllers.mpc import LinearMpc
from utpp.sim.config import apply_overrides
from utpp.sim.experiment import build_experiment
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate

ANCHOR = "PathTracking/model_predictive_speed_and_steer_control/"
ANCHOR += "model_predictive_speed_and_steer_control.py"


def _anchor(monkeypatch):
    if "cvxpy" not in sys.modules:
        try:
            import cvxpy  # noqa: F401
        except ImportError:
            monkeypatch.setitem(sys.modules, "cvxpy", types.ModuleType("cvxpy"))
    return load_anchor(ANCHOR)


def _mpc(wheelbase, dt, horizon=10):
    law = LinearMpc(
        {"mpc_horizon": horizon, "mpc_q_lateral": 1.0, "mpc_q_heading": 0.5,
         "mpc_r_steer": 0.01, "mpc_r_rate": 1.0}
    )  # fmt: skip
    config = {"vehicle": {"wheelbase": wheelbase}, "simulation": {"dt": dt}}
    law.reset(1, None, config)  # type: ignore[arg-type]
    return law


@pytest.mark.parametrize(("v", "kappa"), [(2.78, 0.0), (2.78, 0.1), (1.0, -0.2)])
def test_the_linearization_is_the_anchors(monkeypatch, v, kappa):
    mpc = _anchor(monkeypatch)
    law = _mpc(mpc.WB, mpc.DT, horizon=2)
    ff = math.atan(mpc.WB * kappa)
    psi = 0.7  # the road heading at the vehicle (on the road, aligned)
    a, b, _ = mpc.get_linear_model_matrix(v, psi, ff)
    # utpp's QP from x0 = 0: its prediction G's first steering column, rows (e_1, theta_1)
    h, f, lo, hi = law._qp(0.0, 0.0, np.full(2, kappa), v, ff)
    n = np.array([-math.sin(psi), math.cos(psi)])  # the road's left normal
    lateral_per_heading = float(n @ a[:2, 3])  # d(e') / d(yaw): v dt
    assert lateral_per_heading == pytest.approx(v * mpc.DT, rel=1e-14)
    steer_gain = v * mpc.DT * (1.0 + (mpc.WB * kappa) ** 2) / mpc.WB  # utpp's b_k
    assert b[3, 1] == pytest.approx(steer_gain, rel=1e-14)
    # and the QP is that model: with x0 = 0 and the wheels at the feed-forward, the
    # feed-forward is optimal
    assert np.all(np.abs(np.linalg.solve(h, -f) - ff) < 1e-12)
    rows = law.constraints @ np.full(2, ff)  # (u; D u) within the hard bounds
    assert np.all(lo <= rows) and np.all(rows <= hi)


def _run(overrides, runs=1, first_run=0):
    config = apply_overrides(
        paper_config("circle", "utpp_with_noise"),
        {"controller.type": "mpc", "simulation.runs": runs, **overrides},
    )
    kw = build_experiment(config).simulate_kwargs()
    return simulate(**{**kw, "first_run": first_run}), kw["dt"]


def test_converges_from_half_a_metre_off_the_paper_circle():
    result, dt = _run({"noise.enabled": False})
    lateral = result.lateral[0]
    assert lateral[0] == pytest.approx(0.5)
    late = np.abs(lateral[round(20.0 / dt) :])
    assert late.size > 50 and late.max() < 0.05


def test_the_steering_rate_bound_is_hard():
    result, dt = _run({"noise.enabled": False, "vehicle.max_steer_rate_deg": 20.0})
    steer = np.concatenate(([0.0], result.steer[0]))  # the wheels start straight
    rate = np.abs(np.diff(steer)) / dt
    assert math.degrees(rate.max()) <= 20.0 * (1 + 1e-12)
    assert math.degrees(rate.max()) > 19.9  # the bound is active (the start is 0.5 m off)
    # the commands themselves keep it: the actuator had nothing to cut
    np.testing.assert_array_equal(result.command[0], result.steer[0])


def test_runs_do_not_depend_on_the_batch():
    whole, _ = _run({"simulation.steps": 60}, runs=4)
    part, _ = _run({"simulation.steps": 60}, runs=2, first_run=2)
    assert whole.poses[2:].tobytes() == part.poses.tobytes()
    assert whole.steer[2:].tobytes() == part.steer.tobytes()
