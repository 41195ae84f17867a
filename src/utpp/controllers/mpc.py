"""Linear time-varying model predictive steering on the path-error model, solved by OSQP.

``[controller] type = "mpc"``. Each period, for each run, one quadratic programme over the
horizon of ``N = mpc_horizon`` periods of the kinematic bicycle's error model linearized
along the road ahead (LTV: the road curvature ``kappa_k`` at the stations ``s + v dt k`` the
vehicle is predicted to reach):

    x = (e, theta_e),   x_{k+1} = A_k x_k + b_k (delta_k - delta_ff,k),
    A_k = [[1, v dt], [-v dt kappa_k^2, 1]],   b_k = (0, v dt (1 + (L kappa_k)^2) / L),
    delta_ff,k = atan(L kappa_k),

the linearization at ``e = theta_e = 0`` and the feed-forward steering of
``e' = v sin(theta_e)``, ``theta_e' = v tan(delta) / L - kappa v cos(theta_e) / (1 - kappa e)``
(``tan(delta) = L kappa + (1 + (L kappa)^2)(delta - delta_ff) + O(delta - delta_ff)^2``:
PythonRobotics' ``get_linear_model_matrix`` has the same ``v dt / (L cos^2 delta)``).

It minimizes ``sum_k q_e e_k^2 + q_theta theta_k^2 (k = 1..N) + r (delta_k -
delta_ff,k)^2 + r_rate (delta_k - delta_{k-1})^2 (k = 0..N-1)`` subject to the hard
constraints ``|delta_k| <= delta_max`` and ``|delta_k - delta_{k-1}| <= rate_max dt``, with
``delta_{-1}`` the steering on the wheels now. The first angle is the command, projected
onto the hard bounds (which the solver meets to its tolerance, 1e-7). One OSQP solver per
run, warm-started from its previous solution: the runs do not depend on each other or on the
batch.

It runs as a user's controller does (:mod:`utpp.controllers.python`): the compiled loop
pauses once per period for all runs (:mod:`utpp.sim.pausing`), on the same random numbers
as the built-in controllers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from utpp.controllers.keys import CONTROLLER_KEYS
from utpp.controllers.python import Observation, PythonController
from utpp.controllers.registry import ExperimentSettings, register
from utpp.frames import wrap_angle
from utpp.roads.base import Road
from utpp.roads.keys import Key

__all__ = ["DEFAULT_MAX_STEER_DEG", "DEFAULT_MAX_STEER_RATE_DEG", "LinearMpc", "ModelPredictive"]

DEFAULT_MAX_STEER_DEG = 45.0
"""Steering bound [deg] without ``[vehicle] max_steer_deg`` (PythonRobotics' ``MAX_STEER``)."""
DEFAULT_MAX_STEER_RATE_DEG = 30.0
"""Steering-rate bound [deg/s] without ``[vehicle] max_steer_rate_deg`` (PythonRobotics'
``MAX_DSTEER``)."""

ENTRY = "utpp.controllers.mpc:LinearMpc"


class LinearMpc:
    """The MPC law of the module docstring, in the user-controller protocol.

    Parameters
    ----------
    config : dict
        The ``[controller]`` table: ``mpc_horizon`` ``N`` [-], ``mpc_q_lateral`` [1/m^2],
        ``mpc_q_heading`` [1/rad^2], ``mpc_r_steer`` [1/rad^2], ``mpc_r_rate`` [1/rad^2]
        (PythonRobotics' T = 5 at 0.2 s, here 10 periods of 0.1 s; Q 1 and 0.5, R 0.01,
        Rd 1).
    """

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.horizon = int(config["mpc_horizon"])
        self.q = np.array([config["mpc_q_lateral"], config["mpc_q_heading"]], dtype=np.float64)
        self.r = float(config["mpc_r_steer"])
        self.r_rate = float(config["mpc_r_rate"])
        self.solvers: list[Any] = []

    def reset(self, runs: int, road: Road, config: Mapping[str, Any]) -> None:
        """Limits and period from the experiment; one solver per run, set up on its first
        QP."""
        v = config["vehicle"]
        self.road = road
        self.wheelbase = float(v["wheelbase"])
        self.dt = float(config["simulation"]["dt"])
        steer = v.get("max_steer_deg")
        rate = v.get("max_steer_rate_deg")
        self.max_steer = math.radians(DEFAULT_MAX_STEER_DEG if steer is None else steer)
        self.max_step = math.radians(DEFAULT_MAX_STEER_RATE_DEG if rate is None else rate) * self.dt
        self.solvers = [None] * runs
        n = self.horizon
        diff = np.eye(n) - np.eye(n, k=-1)  # (D u)_k = u_k - u_{k-1}; row 0: u_0 (- u_{-1})
        self.diff = diff
        self.constraints = np.vstack((np.eye(n), diff))
        cols, rows = np.tril_indices(n)  # CSC order of the upper triangle: column by column
        self.upper = (rows, cols)

    def _qp(
        self, e: float, theta: float, kappa: NDArray[np.float64], speed: float, wheels: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Hessian ``H`` (N, N), linear term ``f``, bounds ``l``, ``u`` of one run's QP."""
        n, dt, big_l = self.horizon, self.dt, self.wheelbase
        ff = np.arctan(big_l * kappa)
        b = speed * dt * (1.0 + (big_l * kappa) ** 2) / big_l
        # the stacked prediction X = F x0 + G w, w = delta - delta_ff (rows: e_1, th_1, ...)
        big_f = np.zeros((2 * n, 2))
        big_g = np.zeros((2 * n, n))
        trans = np.eye(2)
        for k in range(n):
            a_k = np.array([[1.0, speed * dt], [-speed * dt * kappa[k] ** 2, 1.0]])
            trans = a_k @ trans
            big_f[2 * k : 2 * k + 2] = trans
            if k > 0:
                big_g[2 * k : 2 * k + 2, :k] = a_k @ big_g[2 * k - 2 : 2 * k, :k]
            big_g[2 * k + 1, k] = b[k]
        weights = np.tile(self.q, n)
        x0 = np.array([e, theta])
        d0 = np.zeros(n)
        d0[0] = wheels
        gq = big_g.T * weights
        h = gq @ big_g + self.r * np.eye(n) + self.r_rate * (self.diff.T @ self.diff)
        f = gq @ (big_f @ x0 - big_g @ ff) - self.r * ff - self.r_rate * (self.diff.T @ d0)
        lo = np.concatenate((np.full(n, -self.max_steer), d0 - self.max_step))
        hi = np.concatenate((np.full(n, self.max_steer), d0 + self.max_step))
        return h, f, lo, hi

    def _solve(
        self,
        i: int,
        h: NDArray[np.float64],
        f: NDArray[np.float64],
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        import osqp  # here: only the MPC needs it
        import scipy.sparse as sparse

        px = h[self.upper]
        solver = self.solvers[i]
        if solver is None:
            n = self.horizon
            pattern = sparse.csc_matrix((px, self.upper), shape=(n, n))
            solver = osqp.OSQP()
            solver.setup(
                pattern, f, sparse.csc_matrix(self.constraints), lo, hi, verbose=False,
                eps_abs=1e-9, eps_rel=1e-9, polishing=False, max_iter=20000,
                adaptive_rho_interval=25,  # by iterations, not by time: reproducible
            )  # fmt: skip
            self.solvers[i] = solver
        else:
            solver.update(Px=px, q=f, l=lo, u=hi)
        result = solver.solve(raise_error=False)
        if result.info.status_val not in (1, 2) or result.x is None:  # solved (inaccurate)
            raise RuntimeError(f"OSQP: {result.info.status}")
        x: NDArray[np.float64] = np.asarray(result.x, dtype=np.float64)
        return x

    def steer(self, obs: Observation) -> NDArray[np.float64]:
        """The first angle of each active run's QP solution [rad]."""
        road, n = self.road, self.horizon
        xy = obs.pose[:, :2]
        e = road.lateral_offset(xy, obs.station)
        theta = wrap_angle(obs.pose[:, 2] - road.heading_at(xy, obs.station))
        ahead = obs.station[:, None] + obs.speed[:, None] * self.dt * np.arange(n)
        kappa = road.curvature_at(ahead)
        out = np.zeros(obs.pose.shape[0])
        for i in np.flatnonzero(obs.active):
            wheels = float(obs.steering[i])
            h, f, lo, hi = self._qp(float(e[i]), float(theta[i]), kappa[i], float(obs.speed[i]),
                                    wheels)  # fmt: skip
            first = float(self._solve(int(i), h, f, lo, hi)[0])
            low = max(-self.max_steer, wheels - self.max_step)
            high = min(self.max_steer, wheels + self.max_step)
            out[i] = min(max(first, low), high)  # the hard bounds, exactly
        return out


@dataclass(frozen=True)
class ModelPredictive(PythonController):
    """``[controller] type = "mpc"``: :class:`LinearMpc` in the paused loop."""

    type: ClassVar[str] = "mpc"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["mpc"]

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> ModelPredictive:
        """From the ``[controller]`` keys ``mpc_*``, ``[vehicle] max_steer_deg`` and
        ``max_steer_rate_deg`` (defaults :data:`DEFAULT_MAX_STEER_DEG`,
        :data:`DEFAULT_MAX_STEER_RATE_DEG`) and ``[simulation] dt``."""
        return cls(
            ENTRY,
            dict(settings.controller),
            dict(settings.experiment or {}),
            settings.covariance,
            settings.vehicle["wheelbase"],
            settings.steer_limit,
        )


register(ModelPredictive)
