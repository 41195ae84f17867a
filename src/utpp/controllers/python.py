"""A user's own controller, written in Python, in the compiled closed loop.

``[controller] type = "python"`` with ``entry = "FILE.py:Class"`` (a file, relative to the
experiment file; on the command line relative to the working directory) or
``entry = "package.module:Class"`` (an importable module). The class follows a batched
protocol::

    class MyController:
        def __init__(self, config: dict): ...  # the [controller] table, own keys too
        def reset(self, runs: int, road, config: dict): ...  # the whole experiment
        def steer(self, obs) -> numpy.ndarray: ...  # (runs,) steering [rad], left +

``obs`` is an :class:`Observation` of every run of the batch at one period; ``road`` is the
experiment's :class:`utpp.roads.base.Road` (``project(points, hint)`` stations of points,
``lateral_offset``, ``nearest_point``, ``heading_at`` of points, ``curvature_at(stations)``,
``pose_at(stations)`` and ``lookahead(poses, distance, station)``, all on arrays). The
compiled loop (:mod:`utpp.kernels.loop`) pauses once per period for all runs and takes the
returned angles as the commands of the runs (:mod:`utpp.sim.pausing`): one Python call per
period, not per run, on the same random numbers as the built-in controllers. The command is
limited to ``[vehicle] max_steer_deg`` (or 89 deg) as the built-ins' are, then the actuator
limits apply.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from utpp.controllers.keys import CONTROLLER_KEYS, resolve_entry
from utpp.controllers.pure_pursuit import PHYSICAL_STEER_LIMIT
from utpp.controllers.registry import ExperimentSettings, register
from utpp.errors import ConfigError, UtppError
from utpp.kernels import codes
from utpp.roads.keys import Key
from utpp.uncertainty.unscented import PoseCovariance

__all__ = ["ControllerFailed", "Observation", "PythonController", "load_entry", "resolve_entry"]

PROTOCOL = ("steer", "reset")
"""The methods a user's controller class has (besides ``__init__(config)``)."""


class ControllerFailed(UtppError, RuntimeError):
    """A user's controller raised or returned a bad steering (named: controller, period,
    runs)."""


@dataclass(frozen=True)
class Observation:
    """What a user's controller sees at one period, for every run of the batch.

    Attributes
    ----------
    t : float
        Time of the period [s] (``period * dt``).
    period : int
        The period (row) index.
    pose : ndarray, shape (runs, 3)
        The controller's view of the rear-axle pose ``(x, y, yaw)`` [m, m, rad]: the true
        pose without noise or with the paper's noise, the perceived pose with the
        measurement model, the UKF's mean with ``[estimator] type = "ukf"``.
    covariance : ndarray, shape (runs, 3, 3)
        Its covariance: the UKF's, or else the experiment's ``Sigma_V + Sigma_R``.
    speed : ndarray, shape (runs,)
        The speed [m/s] the built-in controllers use for their look-ahead (``[vehicle] speed``).
    steering : ndarray, shape (runs,)
        The steering angle [rad] on the wheels now (the last period's, after the actuator
        limits; 0 at the start).
    station : ndarray, shape (runs,)
        Road station [m] of the view's nearest road point (a hint for ``road.project``).
    active : ndarray of bool, shape (runs,)
        False for runs that have ended (their entries are their last values, their returned
        steering is ignored).
    runs : ndarray of int, shape (runs,)
        The run indices (the random numbers' run ``k``).
    """

    t: float
    period: int
    pose: NDArray[np.float64]
    covariance: NDArray[np.float64]
    speed: NDArray[np.float64]
    steering: NDArray[np.float64]
    station: NDArray[np.float64]
    active: NDArray[np.bool_]
    runs: NDArray[np.int64]


def load_entry(entry: str) -> type:
    """The class of ``entry`` (``"FILE.py:Class"`` with an absolute path, or
    ``"package.module:Class"``).

    Raises
    ------
    ConfigError
        ``[controller] entry = ...: ...``: the file or module cannot be imported (with the
        error), has no such class, or the class lacks ``steer`` or ``reset``.
    """
    where, _, name = entry.rpartition(":")
    head = f"[controller] entry = {entry!r}"
    try:
        if where.endswith(".py"):
            path = Path(where)
            if not path.is_file():
                raise ConfigError(f"{head}: no such file {str(path)!r}")
            digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
            module_name = f"_utpp_controller_{path.stem}_{digest}"
            module = sys.modules.get(module_name)
            if module is None:
                spec = importlib.util.spec_from_file_location(module_name, path)
                if spec is None or spec.loader is None:
                    raise ConfigError(f"{head}: cannot import {str(path)!r}")
                module = importlib.util.module_from_spec(spec)
                sys.modules[module_name] = module
                try:
                    spec.loader.exec_module(module)
                except BaseException:
                    del sys.modules[module_name]
                    raise
        else:
            module = importlib.import_module(where)
    except ConfigError:
        raise
    except (Exception, SystemExit) as exc:  # sys.exit() at import too
        raise ConfigError(
            f"{head}: cannot be imported here ({type(exc).__name__}: {exc}); the module must "
            "be importable where the runs are simulated (worker processes too)"
        ) from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ConfigError(f"{head}: {where!r} has no class {name!r}")
    missing = [m for m in PROTOCOL if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(
            f"{head}: class {name} has no {' or '.join(missing)} method (the protocol: "
            "__init__(config), reset(runs, road, config), steer(obs) -> (runs,))"
        )
    return cls


@dataclass(frozen=True)
class PythonController:
    """A user's controller class (module docstring) as a controller of the experiment.

    Parameters
    ----------
    entry : str
        ``"FILE.py:Class"`` (absolute path) or ``"package.module:Class"``.
    options : Mapping
        The ``[controller]`` table, the controller's own keys included (its ``config``).
    experiment : Mapping
        The whole resolved experiment (``reset``'s ``config``).
    covariance : PoseCovariance
        ``Sigma_V + Sigma_R`` [m, m, rad], the observation's covariance without a filter.
    wheelbase : float
        [m] (for the kernel's parameter vector).
    max_steer : float, optional
        Steering limit [rad] in (0, pi/2); default 89 deg.
    """

    type: ClassVar[str] = "python"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["python"]

    entry: str
    options: Mapping[str, Any] = field(default_factory=dict)
    experiment: Mapping[str, Any] = field(default_factory=dict)
    covariance: PoseCovariance = field(default_factory=PoseCovariance.zero)
    wheelbase: float = 1.0
    max_steer: float | None = None

    def __post_init__(self) -> None:
        load_entry(self.entry)  # importable, with the protocol's methods
        if not (math.isfinite(self.wheelbase) and self.wheelbase > 0):
            raise ValueError(f"PythonController.wheelbase must be > 0, got {self.wheelbase!r}")

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> PythonController:
        """From ``[controller] entry`` (resolved by the experiment file's reader), the
        ``[controller]`` table and the experiment.

        Raises
        ------
        ConfigError
            No ``entry``, or one that cannot be loaded.
        """
        entry = settings.controller.get("entry")
        if entry is None:
            raise ConfigError(
                "[controller] entry: required for type = 'python' ('FILE.py:Class' or "
                "'package.module:Class')"
            )
        return cls(
            entry,
            dict(settings.controller),
            dict(settings.experiment or {}),
            settings.covariance,
            settings.vehicle["wheelbase"],
            settings.steer_limit,
        )

    @property
    def name(self) -> str:
        """The class's name, for messages."""
        return self.entry.rpartition(":")[2]

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the user's steering."""
        if self.max_steer is None:
            return PHYSICAL_STEER_LIMIT
        return min(self.max_steer, PHYSICAL_STEER_LIMIT)

    def pack(self, ctrl: NDArray[np.float64]) -> NDArray[np.float64]:
        """The kernel's placeholder law for the paused loop: Stanley with zero gain (its
        command is replaced by the user's, :mod:`utpp.sim.pausing`); returns the factor of
        :attr:`covariance`."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.STANLEY)
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_LIMIT] = self.steer_limit
        ctrl[codes.C_ST_SOFT] = 1.0
        return self.covariance.factor

    def instance(self) -> Any:
        """A new object of the user's class, ``Class(config)``.

        Raises
        ------
        ControllerFailed
            The constructor raised.
        """
        cls = load_entry(self.entry)
        try:
            return cls(dict(self.options))
        except (Exception, SystemExit) as exc:  # sys.exit() in user code is its failure
            raise ControllerFailed(
                f"controller {self.name} ({self.entry}): __init__ raised "
                f"{type(exc).__name__}: {exc}"
            ) from exc


register(PythonController)
