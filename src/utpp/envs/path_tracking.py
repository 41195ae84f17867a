"""The Gymnasium front ends: one environment, and N stepped by one compiled call.

Both wrap :class:`utpp.envs.core.EnvBatch` (the scalar environment is a batch of one, stepped
on one core), so they share every line of the closed loop with :func:`utpp.sim.simulate`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from utpp.envs import batch as kb
from utpp.envs.core import DEFAULT_AHEAD, DEFAULT_RATE_WEIGHT, EnvBatch, EnvOptions, resolve_config
from utpp.envs.render import render_frame
from utpp.errors import ParameterError
from utpp.kernels import loop as kl
from utpp.sim.config import ConfigError, ExperimentConfig
from utpp.sim.metrics import LANE_HALF_WIDTH

__all__ = ["PathTrackingEnv", "PathTrackingVectorEnv", "observation_names"]

RENDER_MODES = ["rgb_array"]


def observation_names(curvature_ahead: Sequence[float] = DEFAULT_AHEAD) -> tuple[str, ...]:
    """Names (with units) of the observation's entries, in order."""
    fixed = (
        "lateral [m]",
        "heading_error [rad]",
        "speed [m/s]",
        "std_x [m]",
        "std_y [m]",
        "std_yaw [rad]",
    )
    return fixed + tuple(f"curvature_at_{d:g}m [1/m]" for d in curvature_ahead)


def _split_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted experiment overrides (``"ut.alpha": 1.0``); anything else is refused."""
    bad = sorted(k for k in kwargs if "." not in k)
    if bad:
        raise ConfigError(
            f"{bad[0]}: unknown option of utpp/PathTracking-v0 (options: config, overrides, "
            "action, rate_weight, lane_half_width, curvature_ahead, render_mode; experiment "
            "keys as dotted names, e.g. **{'ut.alpha': 1.0})"
        )
    return dict(kwargs)


def _build(
    num_envs: int,
    config: str | Path | ExperimentConfig | None,
    overrides: Mapping[str, Any] | None,
    dotted: Mapping[str, Any],
    options: EnvOptions,
    render_mode: str | None,
) -> EnvBatch:
    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
        raise ConfigError(f"num_envs = {num_envs!r}: must be an integer >= 1")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")
    merged = {**dict(overrides or {}), **_split_kwargs(dotted)}
    return EnvBatch(resolve_config(config, merged), options, int(num_envs))


def _spaces(core: EnvBatch) -> tuple[spaces.Box, spaces.Box]:
    n = core.obs_size
    low = np.full(n, -np.inf)
    high = np.full(n, np.inf)
    low[kb.O_HEADING], high[kb.O_HEADING] = -math.pi, math.pi
    low[kb.O_SPEED] = 0.0
    low[kb.O_STD : kb.O_STD + 3] = 0.0
    observation = spaces.Box(low, high, dtype=np.float64)
    limit = core.steer_limit
    action = spaces.Box(-limit, limit, shape=(1,), dtype=np.float64)
    return observation, action


def _actions(actions: Any, n: int, limit: float, vector: bool) -> NDArray[np.float64]:
    """The ``n`` actions [rad] as a flat array, each finite and within ``[-limit, limit]``
    (the action space); anything else is refused, naming the action (``action[i]`` of a
    vector environment)."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"action must be numbers [rad], got {actions!r}") from None
    if a.size != n:
        raise ParameterError(f"action must hold {n} steering value(s) [rad], got shape {a.shape}")
    a = np.ascontiguousarray(a.reshape(n))
    if kb.actions_within(a, limit):
        return a
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"action must be finite [rad], got {actions!r}")
    outside = np.abs(a) > limit
    if np.any(outside):
        i = int(np.argmax(outside))
        name = f"action[{i}]" if vector else "action"
        raise ParameterError(
            f"{name} = {float(a[i])!r} rad: must be within the action space [{-limit:.6g}, "
            f"{limit:.6g}] rad (the steering bound; clip actions first, e.g. with "
            "gymnasium.wrappers.ClipAction)"
        )
    return a


def _options(options: dict[str, Any] | None, known: tuple[str, ...]) -> dict[str, Any]:
    """``reset``'s options: a mapping of the ``known`` keys only."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ParameterError(f"options = {options!r}: must be a dict or None")
    for key in options:
        if key not in known:
            takes = ", ".join(map(repr, known)) if known else "none"
            raise ParameterError(f"options[{key!r}]: unknown option of reset (it takes {takes})")
    return dict(options)


class PathTrackingEnv(gymnasium.Env):
    """Path tracking under pose uncertainty, one vehicle (see :mod:`utpp.envs`).

    Parameters
    ----------
    config : str, Path, ExperimentConfig or None
        The experiment (any file ``utpp simulate`` runs); None: the paper's circle with UTPP
        and its noise.
    overrides : mapping, optional
        Dotted experiment keys, as ``utpp compare``'s specs (``{"ut.alpha": 1.0}``); dotted
        keyword arguments are taken as overrides too.
    action : {"steer", "residual"}
    rate_weight : float
        ``w_rate`` of the reward.
    lane_half_width : float
        [m]; the episode terminates when the true ``|e|`` exceeds it.
    curvature_ahead : sequence of float
        Distances [m] ahead of the observed pose's station where the curvature is observed.
    render_mode : None or "rgb_array"

    Notes
    -----
    Actions: :attr:`action_space` is ``[-b, b]`` rad with ``b`` the steering bound (the
    controllers' ``vehicle.max_steer_deg``, else 89 deg). An action outside it (or not
    finite) is refused with a ParameterError (a ValueError) and the episode does not
    advance; clip an agent's actions first (``gymnasium.wrappers.ClipAction``). After the
    action (the command itself, or with ``action="residual"`` the controller's command
    plus the action) the steering bound and the experiment's actuator limits apply: the
    applied steering never exceeds ``b``. ``reset(options=...)`` takes no option.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        config: str | Path | ExperimentConfig | None = None,
        *,
        overrides: Mapping[str, Any] | None = None,
        action: str = "steer",
        rate_weight: float = DEFAULT_RATE_WEIGHT,
        lane_half_width: float = LANE_HALF_WIDTH,
        curvature_ahead: Sequence[float] = DEFAULT_AHEAD,
        render_mode: str | None = None,
        **dotted: Any,
    ) -> None:
        options = EnvOptions(action, rate_weight, lane_half_width, tuple(curvature_ahead))
        self.core = _build(1, config, overrides, dotted, options, render_mode)
        self.observation_space, self.action_space = _spaces(self.core)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.dt}
        self._seed: int | None = None
        self._run = -1
        self._done = True
        self._trail: list[NDArray[np.float64]] = []

    @property
    def experiment(self) -> Any:
        """The :class:`utpp.sim.experiment.Experiment` the environment plays."""
        return self.core.experiment

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode: with ``seed``, run 0 of ``utpp simulate`` with that seed;
        without, the next run of the last seed (first: the experiment file's seed).
        ``options`` takes no key (any is refused)."""
        _options(options, ())
        if seed is not None:
            seed = _seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            self._seed, self._run = seed, 0
        elif self._seed is None:
            self._seed, self._run = self.core.experiment.seed, 0
        else:
            self._run += 1
        self.core.seeds[0], self.core.runs[0] = self._seed, self._run
        self.core.call(np.ones(1, dtype=np.bool_), np.zeros(1))
        self._done = False
        self._trail = [
            np.concatenate([self.core.pose[0], self.core.sv[0, kl.S_CX : kl.S_CYAW + 1]])
        ]
        return self.core.obs[0].copy(), self._info()

    def step(self, action: Any) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` [rad] for one period ``dt``."""
        if self._done:
            raise RuntimeError("step() called before reset() or after the episode ended")
        a = _actions(action, 1, self.core.steer_limit, vector=False)
        core = self.core
        core.call(np.zeros(1, dtype=np.bool_), a)
        terminated, truncated = bool(core.terminated[0]), bool(core.truncated[0])
        self._done = terminated or truncated
        self._trail.append(np.concatenate([core.pose[0], core.sv[0, kl.S_CX : kl.S_CYAW + 1]]))
        return core.obs[0].copy(), float(core.reward[0]), terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        info = self.core.info()
        out: dict[str, Any] = {}
        for key, value in info.items():
            out[key] = value[0].copy() if value.ndim > 1 else value[0].item()
        return out

    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: the road, the vehicle, its look-ahead point and the sigma points'
        look-ahead targets, ``(H, W, 3)`` uint8."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: nothing drawn")
            return None

        return render_frame(self.core, 0, np.array(self._trail))


class PathTrackingVectorEnv(VectorEnv):
    """N path-tracking environments stepped by one compiled call (see :mod:`utpp.envs`).

    Sub-environments reset themselves on the step after their episode ended (Gymnasium's
    next-step autoreset): that step returns the new episode's first observation, reward 0,
    and ignores the action. ``reset(seed=s)`` gives sub-environment ``i`` run ``i`` of seed
    ``s``, and its later episodes runs ``i + N``, ``i + 2 N``, ...: the vector environment's
    episodes are the runs of ``utpp simulate`` with that seed. ``reset(seed=[s_0, ...])``
    gives sub-environment ``i`` seed ``s_i``, runs 0, 1, 2, ...

    Parameters are those of :class:`PathTrackingEnv`, and ``num_envs``. Actions are
    checked as there (Notes of :class:`PathTrackingEnv`): one outside the single action
    space is refused naming its sub-environment (``action[i]``), and no sub-environment
    steps. ``reset(options=...)`` takes ``reset_mask`` only.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (an instance attribute of gymnasium's bases)
        "render_modes": RENDER_MODES,
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: str | Path | ExperimentConfig | None = None,
        *,
        overrides: Mapping[str, Any] | None = None,
        action: str = "steer",
        rate_weight: float = DEFAULT_RATE_WEIGHT,
        lane_half_width: float = LANE_HALF_WIDTH,
        curvature_ahead: Sequence[float] = DEFAULT_AHEAD,
        render_mode: str | None = None,
        **dotted: Any,
    ) -> None:
        options = EnvOptions(action, rate_weight, lane_half_width, tuple(curvature_ahead))
        self.core = _build(num_envs, config, overrides, dotted, options, render_mode)
        self.num_envs = self.core.num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.core.dt}
        self._stride = self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._started = False
        self._mask_keys = tuple(f"_{key}" for key in self.core.info())

    @property
    def experiment(self) -> Any:
        """The :class:`utpp.sim.experiment.Experiment` the environments play."""
        return self.core.experiment

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Reset all sub-environments (or those of ``options["reset_mask"]``)."""
        n = self.num_envs
        core = self.core
        mask = np.ones(n, dtype=np.bool_)
        options = _options(options, ("reset_mask",))
        if "reset_mask" in options:
            mask = np.ascontiguousarray(options["reset_mask"], dtype=np.bool_)
            if mask.shape != (n,):
                raise ParameterError(
                    f"options['reset_mask'] must have shape ({n},), got {mask.shape}"
                )
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            seeds = [_seed(s) for s in seed]
            if len(seeds) != n:
                raise ParameterError(f"seed must be one integer or {n} integers, got {len(seeds)}")
            super().reset(seed=seeds[0])
            core.seeds[mask] = np.array(seeds, dtype=np.int64)[mask]
            core.runs[mask] = 0
            self._stride = 1
        elif seed is not None or not self._started:
            s = core.experiment.seed if seed is None else _seed(seed)
            super().reset(seed=s)
            core.seeds[mask] = s
            core.runs[mask] = np.arange(n, dtype=np.int64)[mask]
            self._stride = n
        else:
            core.runs[mask] += self._stride
        self._started = True
        core.call(mask, np.zeros(n), hold=~mask)
        self._autoreset[mask] = False
        return core.obs.copy(), self._info()

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """One period for every sub-environment (a reset for those whose episode ended)."""
        if not self._started:
            raise RuntimeError("step() called before reset()")
        core = self.core
        a = _actions(actions, self.num_envs, core.steer_limit, vector=True)
        reset = self._autoreset
        if reset.any():
            core.runs[reset] += self._stride
        core.call(reset, a)
        np.logical_or(core.terminated, core.truncated, out=reset)
        return (
            core.obs.copy(),
            core.reward.copy(),
            core.terminated.copy(),
            core.truncated.copy(),
            self._info(),
        )

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = self.core.info()
        every = np.ones(self.num_envs, dtype=np.bool_)
        for key in self._mask_keys:  # Gymnasium's masks: every value is every sub-environment's
            info[key] = every
        return info

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """``rgb_array``: one frame per sub-environment (see :meth:`PathTrackingEnv.render`)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: nothing drawn")
            return None

        return tuple(render_frame(self.core, i, None) for i in range(self.num_envs))


def _seed(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= value < 2**63:
        raise ParameterError(f"seed must be an integer in [0, 2**63), got {value!r}")
    return int(value)
