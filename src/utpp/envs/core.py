"""The state of N path-tracking environments and their spaces, built from an experiment.

:class:`EnvBatch` turns an experiment configuration (any file ``utpp simulate`` runs) into
the flat arrays of the compiled loop (:func:`utpp.sim.simulate.loop_data`, the same ones
``simulate`` builds) and keeps the per-environment state between calls of the case's
compiled steps (:func:`utpp.envs.batch.step_kernels`). The scalar and the vector environment of
:mod:`utpp.envs.path_tracking` are thin Gymnasium front ends over it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from utpp.controllers.python import PythonController
from utpp.envs import batch as kb
from utpp.errors import UtppError
from utpp.kernels import control as kc
from utpp.kernels import loop as kl
from utpp.roads.keys import LENGTH, STATION
from utpp.roads.table import start_stations
from utpp.sim.config import (
    ConfigError,
    ExperimentConfig,
    apply_overrides,
    load_config,
)
from utpp.sim.experiment import Experiment, build_experiment
from utpp.sim.metrics import LANE_HALF_WIDTH
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import LoopData, loop_data

__all__ = ["ACTIONS", "EnvBatch", "EnvOptions", "UkfFailedError", "resolve_config"]

ACTIONS = ("steer", "residual")
"""``action``: the steering angle itself, or a correction added to the controller's."""

DEFAULT_AHEAD = (0.0, 2.0, 5.0, 10.0)
"""Default stations [m] ahead of the observed pose where the road curvature is observed."""

DEFAULT_RATE_WEIGHT = 0.01
"""Default ``w_rate`` [m^2 s^2 / rad^2] of the steering-rate term of the reward."""

MAX_RATE_WEIGHT = 1e100
"""Largest ``rate_weight``: its reward term stays finite at any steering rate the loop can
produce (two steering bounds within the shortest period of 1 us, about 3e6 rad/s)."""

PARALLEL_FROM = 64
"""Smallest number of environments that may be stepped on all cores (fewer: one core)."""

PROBE_EVERY = 2048
"""From :data:`PARALLEL_FROM` environments on, both compiled kernels (one core, all cores)
are timed on a few calls every this many calls and the faster is used until the next probe:
on shared cores the parallel kernel can be slower (its threads wait for a core), and which
one pays depends on the load. Both give the same bytes."""


class UkfFailedError(UtppError, ValueError):
    """The in-loop UKF's covariance stopped being positive definite."""


@dataclass(frozen=True)
class EnvOptions:
    """Options of the environment (besides the experiment file).

    Attributes
    ----------
    action : str
        ``"steer"``: the action is the steering command [rad]; ``"residual"``: it is added
        to the configured controller's command. The actuator limits of the experiment apply
        after it either way.
    rate_weight : float
        ``w_rate`` [m^2 s^2 / rad^2] >= 0 of the reward ``-(e^2 + w_rate rate^2)``.
    lane_half_width : float
        [m] > 0: an episode terminates when the true ``|e|`` exceeds it.
    curvature_ahead : tuple of float
        Distances [m] >= 0 ahead of the observed pose's station where the road curvature
        [1/m] is observed (may be empty).
    """

    action: str = "steer"
    rate_weight: float = DEFAULT_RATE_WEIGHT
    lane_half_width: float = LANE_HALF_WIDTH
    curvature_ahead: tuple[float, ...] = DEFAULT_AHEAD

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise ConfigError(
                f"action = {self.action!r}: must be one of " + ", ".join(map(repr, ACTIONS))
            )
        for name in ("rate_weight", "lane_half_width"):
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            ok = (
                ok and math.isfinite(value) and (value >= 0 if name == "rate_weight" else value > 0)
            )
            if not ok:
                bound = ">= 0" if name == "rate_weight" else "> 0 m"
                raise ConfigError(f"{name} = {value!r}: must be a finite number {bound}")
        # the shared ranges (utpp.roads.keys): a length, and a weight whose reward stays finite
        # at the largest steering rate (two steering bounds in the shortest period, 3e6 rad/s)
        problem = LENGTH(self.lane_half_width)
        if problem is not None:
            raise ConfigError(f"lane_half_width = {self.lane_half_width!r}: {problem}")
        if self.rate_weight > MAX_RATE_WEIGHT:
            raise ConfigError(
                f"rate_weight = {self.rate_weight!r}: must be <= {MAX_RATE_WEIGHT:g} m^2 s^2/rad^2 "
                "(the reward stays finite at any steering rate)"
            )
        ahead = self.curvature_ahead
        good = isinstance(ahead, Sequence) and not isinstance(ahead, str)
        good = good and all(
            isinstance(v, int | float) and not isinstance(v, bool) and STATION(v) is None
            for v in ahead
        )
        if not good:
            raise ConfigError(
                f"curvature_ahead = {ahead!r}: must be a sequence of finite distances in [0, 1e7] m"
            )
        object.__setattr__(self, "curvature_ahead", tuple(float(v) for v in ahead))


def resolve_config(
    config: str | Path | ExperimentConfig | None, overrides: Mapping[str, Any]
) -> ExperimentConfig:
    """The experiment: a file, a parsed configuration or (None) the paper's circle with
    UTPP and its noise; ``overrides`` are dotted keys (``{"ut.alpha": 1.0}``)."""
    if config is None:
        resolved = paper_config("circle", "utpp_with_noise")
    elif isinstance(config, ExperimentConfig):
        resolved = config
    elif isinstance(config, str | Path):
        resolved = load_config(config)
    else:
        raise ConfigError(
            f"config = {config!r}: must be an experiment file path or an ExperimentConfig"
        )
    return apply_overrides(resolved, dict(overrides)) if overrides else resolved


class EnvBatch:
    """N environments of one experiment, stepped together by one compiled call.

    Environment ``i`` plays run ``runs[i]`` of seed ``seeds[i]`` of the experiment: with the
    controller's own steering it reproduces that run of :func:`utpp.sim.simulate`.
    """

    def __init__(self, config: ExperimentConfig, options: EnvOptions, num_envs: int) -> None:
        self.config = config
        self.options = options
        self.experiment: Experiment = build_experiment(config)
        e = self.experiment
        if isinstance(e.controller, PythonController):
            raise ConfigError(
                f"[controller] type = {e.controller.type!r}: the environment's reference "
                "steering must be a compiled controller (the agent is the Python controller)"
            )
        self.data: LoopData = loop_data(
            e.road, e.controller, e.vehicle, e.dt, e.noise, e.actuator, e.estimator,
            e.speed_profile, e.localization_delay,
        )  # fmt: skip
        # the steering bound applies after the action (the controllers' own commands are
        # within it already, so their runs are those of simulate): an angle limit of the
        # actuator, kept with the experiment's rate limit and regulated speed if it has them
        v = self.data.vehicle
        v[kl.V_ACTUATOR] = 1.0
        v[kl.V_MAX_STEER] = min(float(v[kl.V_MAX_STEER]), self.steer_limit)
        self.num_envs = int(num_envs)
        n = self.num_envs
        self.start = np.ascontiguousarray(e.start, dtype=np.float64)
        self.s_start = float(start_stations(self.data.table, self.start[None, :])[0])
        self.std0 = np.sqrt(np.diag(e.covariance.matrix)).astype(np.float64)
        self.ahead = np.array(options.curvature_ahead, dtype=np.float64)
        self.params = np.zeros(kb.P_SIZE)
        self.params[kb.P_STEPS] = e.steps
        self.params[kb.P_LANE] = options.lane_half_width
        self.params[kb.P_RATE_WEIGHT] = options.rate_weight
        self.params[kb.P_MODE] = kl.ACT_RESIDUAL if options.action == "residual" else kl.ACT_STEER
        self.seeds = np.zeros(n, dtype=np.int64)
        self.runs = np.zeros(n, dtype=np.int64)
        self.pose = np.zeros((n, 3))
        self.sv = np.zeros((n, kl.S_SIZE))
        self.extra = np.zeros((n, kb.X_SIZE))
        self.mean = np.zeros((n, 3))
        self.cov = np.zeros((n, 3, 3))
        self.factor = np.zeros((n, 3, 3))
        self.obs_size = kb.OBS_FIXED + self.ahead.size
        self.obs = np.zeros((n, self.obs_size))
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        self.columns = np.zeros((kb.I_SIZE, n))
        self.lateral = self.columns[kb.I_LATERAL]
        """True lateral offset [m] of each environment (a row of :attr:`columns`)."""
        self.code = np.zeros(n, dtype=np.int64)
        d = self.data
        self.kernels = kb.step_kernels(d.ctrl, d.noise, d.vehicle)
        self._z, self._work, self._no_rows = kb.scratch(d.ctrl, n)
        self._no_hold = np.zeros(n, dtype=np.bool_)
        self._kernel = self.kernels.serial
        self._calls = 0
        self._probing = False
        self._times = {self.kernels.serial: math.inf, self.kernels.parallel: math.inf}

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.experiment.dt

    @property
    def steer_limit(self) -> float:
        """Bound [rad] of the action space: the controllers' steering bound, the vehicle's
        ``max_steer_deg`` or else 89 deg (``utpp.controllers.pure_pursuit``)."""
        return float(self.data.ctrl[kc.C_LIMIT])

    def call(
        self,
        reset: NDArray[np.bool_],
        actions: NDArray[np.float64],
        hold: NDArray[np.bool_] | None = None,
    ) -> None:
        """Reset the environments where ``reset``, leave those where ``hold``, step the
        others by ``actions`` [rad] (C-contiguous, ``(N,)``)."""
        d = self.data
        kernel = self._choose()
        began = time.perf_counter()
        kernel(
            d.table, d.ctrl, d.vehicle, d.noise, d.factors, d.covs, self.seeds, self.runs,
            reset, self._no_hold if hold is None else hold, actions, self.params, self.start,
            self.s_start, self.std0, self.ahead, self.pose, self.sv, self.extra, self.mean,
            self.cov, self.factor, self.obs, self.reward, self.terminated, self.truncated,
            self.columns, self.code, self._z, self._work, self._no_rows,
        )  # fmt: skip
        if self._probing:
            self._times[kernel] = min(self._times[kernel], time.perf_counter() - began)
        if self.code.any():  # kb.OK is 0
            i = int(np.argmax(self.code != kb.OK))
            raise UkfFailedError(
                f"environment {i} (seed {int(self.seeds[i])}, run {int(self.runs[i])}): the "
                f"UKF's covariance is not positive definite at step {int(self.extra[i, kb.X_STEP])}"
                " (even with a jitter of 1e-12 of its trace); check [estimator] and the "
                "measurement covariances"
            )

    def _choose(self) -> Any:
        """The kernel of this call (:data:`PROBE_EVERY`): calls 1-6 of every probe alternate
        the two (call 0 of the first probe may compile or load them), then the faster."""
        phase = self._calls % PROBE_EVERY
        self._calls += 1
        self._probing = self.num_envs >= PARALLEL_FROM and phase < 7
        if not self._probing:
            return self._kernel
        if phase == 0:
            self._times = {self.kernels.serial: math.inf, self.kernels.parallel: math.inf}
        if phase == 6:
            self._probing = False
            self._kernel = min(self._times, key=self._times.__getitem__)
            return self._kernel
        return self.kernels.parallel if phase % 2 else self.kernels.serial

    def info(self) -> dict[str, NDArray[Any]]:
        """Per-environment truth and diagnostics (copies): see :mod:`utpp.envs`."""
        c = self.columns.copy()  # one copy for the rows of the info's values
        return {
            "pose": self.pose.copy(),
            "lateral_true": c[kb.I_LATERAL],
            "station": c[kb.I_STATION],
            "reference_steer": c[kb.I_REFERENCE],
            "steer": c[kb.I_STEER],
            "command": c[kb.I_COMMAND],
            "fallback": c[kb.I_FALLBACK] != 0.0,
            "step": c[kb.I_STEP].astype(np.int64),
            "seed": self.seeds.copy(),
            "run": self.runs.copy(),
        }
