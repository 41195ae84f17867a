"""The field's error-model path trackers: rear-wheel feedback and LQR steering.

Both steer a batch of rear-axle poses ``(..., 3)`` with the compiled laws of
:mod:`utpp.kernels.tracking` and return a :class:`~utpp.controllers.pure_pursuit.Steering`
(``fallback`` True where ``1 - kappa e <= 0``). Neither uses the pose covariance.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.keys import CONTROLLER_KEYS
from utpp.controllers.pure_pursuit import PHYSICAL_STEER_LIMIT, Steering, compiled_steer
from utpp.controllers.registry import ExperimentSettings, register
from utpp.errors import ConfigError
from utpp.frames import as_poses
from utpp.kernels import codes
from utpp.roads.base import Road
from utpp.roads.keys import Key

__all__ = ["LqrSteering", "RearWheelFeedback", "lqr_gains"]


def _finite(owner: str, name: str, value: float, *, strict: bool) -> float:
    v = float(value)
    if not (math.isfinite(v) and (v > 0.0 if strict else v >= 0.0)):
        op = ">" if strict else ">="
        raise ValueError(f"{owner}.{name} must be a finite number {op} 0, got {value!r}")
    return v


def _limit(owner: str, max_steer: float | None) -> None:
    if max_steer is not None and not (math.isfinite(max_steer) and 0.0 < max_steer < math.pi / 2):
        raise ValueError(f"{owner}.max_steer must be in (0, pi/2) rad, got {max_steer!r}")


def _steer_limit(max_steer: float | None) -> float:
    return PHYSICAL_STEER_LIMIT if max_steer is None else min(max_steer, PHYSICAL_STEER_LIMIT)


@dataclass(frozen=True)
class RearWheelFeedback:
    """Rear-wheel feedback steering (Samson 1992), as in PythonRobotics'
    ``rear_wheel_feedback_control``: ``omega = v kappa cos(theta_e) / (1 - kappa e) -
    k_theta |v| theta_e - k_e v e sin(theta_e) / theta_e``, ``delta = atan(L omega / v)``
    (:func:`utpp.kernels.tracking.rear_wheel_angle`).

    Parameters
    ----------
    wheelbase : float
        ``L`` [m] > 0.
    heading_gain : float
        ``k_theta`` [1/m] >= 0 (PythonRobotics' ``KTH = 1``).
    lateral_gain : float
        ``k_e`` [1/m^2] >= 0 (PythonRobotics' ``KE = 0.5``).
    max_steer : float, optional
        Steering limit [rad] in (0, pi/2); default 89 deg.

    References
    ----------
    C. Samson, "Path following and time-varying feedback stabilization of a wheeled mobile
    robot", ICARCV 1992; PythonRobotics ``PathTracking/rear_wheel_feedback_control``.
    """

    type: ClassVar[str] = "rear-wheel"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["rear-wheel"]

    wheelbase: float = 2.5
    heading_gain: float = 1.0
    lateral_gain: float = 0.5
    max_steer: float | None = None

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(
            self, "wheelbase", _finite(owner, "wheelbase", self.wheelbase, strict=True)
        )
        for name in ("heading_gain", "lateral_gain"):
            object.__setattr__(self, name, _finite(owner, name, getattr(self, name), strict=False))
        _limit(owner, self.max_steer)

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> RearWheelFeedback:
        """From ``[vehicle] wheelbase``, ``max_steer_deg`` and the ``[controller]`` keys
        ``rw_heading_gain`` and ``rw_lateral_gain``."""
        c = settings.controller
        return cls(
            settings.vehicle["wheelbase"],
            c["rw_heading_gain"],
            c["rw_lateral_gain"],
            settings.steer_limit,
        )

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the returned steering angle."""
        return _steer_limit(self.max_steer)

    def pack(self, ctrl: NDArray[np.float64]) -> None:
        """Write the law, ``L``, the limit and the gains into ``ctrl``; no covariance."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.REAR_WHEEL)
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_LIMIT] = self.steer_limit
        ctrl[codes.C_RW_HEADING] = self.heading_gain
        ctrl[codes.C_RW_LATERAL] = self.lateral_gain

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        """Steering [rad] for each rear-axle pose ``(..., 3)`` at speed ``v`` [m/s];
        ``factor`` is accepted for a uniform interface and ignored."""
        return compiled_steer(self, road, poses, speed, station, None)


LQR_Q_KEYS = ("q_lateral", "q_lateral_rate", "q_heading", "q_heading_rate")
"""The ``[controller]`` keys of ``Q``'s diagonal, in the order of the state."""


@functools.lru_cache(maxsize=256)
def lqr_gains(
    speed: float, dt: float, wheelbase: float, q: tuple[float, float, float, float], r: float
) -> tuple[float, float, float, float]:
    """The LQR gains ``K = (R + B^T X B)^-1 B^T X A`` of the discrete kinematic error model
    ``x_{k+1} = A x_k + B delta_k``, ``x = (e, e', theta_e, theta_e')``, with ``A`` the
    identity plus ``A[0, 1] = A[2, 3] = dt``, ``A[1, 2] = v`` and the rate rows' diagonal
    zero, and ``B[3] = v / L`` (PythonRobotics ``lqr_steer_control``), ``X`` the solution of
    the discrete algebraic Riccati equation (:func:`scipy.linalg.solve_discrete_are`).
    Cached: one solve per speed and parameters.

    Raises
    ------
    ValueError
        The Riccati equation has no stabilizing solution for these values (for example
        ``speed = 0``: the steering does not reach the state).
    """
    from scipy.linalg import solve_discrete_are  # here: scipy.linalg is slow to import

    a = np.zeros((4, 4))
    a[0, 0], a[0, 1], a[1, 2], a[2, 2], a[2, 3] = 1.0, dt, speed, 1.0, dt
    b = np.zeros((4, 1))
    b[3, 0] = speed / wheelbase
    qm, rm = np.diag(q), np.array([[r]])
    try:
        with warnings.catch_warnings():  # scipy's casts warn on tiny weights; checked below
            warnings.simplefilter("ignore", RuntimeWarning)
            x = solve_discrete_are(a, b, qm, rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(
            f"LQR at speed {speed!r} m/s, dt {dt!r} s: the Riccati equation has no stabilizing "
            f"solution ({exc})"
        ) from None
    k = np.linalg.solve(rm + b.T @ x @ b, b.T @ x @ a)[0]
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(k))):
        raise ValueError(f"LQR at speed {speed!r} m/s, dt {dt!r} s: gains are not finite")
    return float(k[0]), float(k[1]), float(k[2]), float(k[3])


@dataclass(frozen=True)
class LqrSteering:
    """LQR steering with curvature feed-forward (PythonRobotics ``lqr_steer_control``):
    ``delta = atan(L kappa) + wrap(-K x)``, ``x = (e, e', theta_e, theta_e')`` and ``K`` of
    :func:`lqr_gains` at ``speed`` and ``dt`` (:func:`utpp.kernels.tracking.lqr_angle`).

    The rates are those of the kinematic model at the decision, ``e' = v sin(theta_e)`` and
    ``theta_e' = v tan(delta_w) / L - kappa v cos(theta_e) / (1 - kappa e)`` with
    ``delta_w`` the steering on the wheels (the anchor takes backward differences of the
    errors over the last period instead; on the same rates the two laws are equal).

    Parameters
    ----------
    wheelbase : float
        ``L`` [m] > 0.
    speed : float
        The speed [m/s] > 0 the gains are solved for (steering at another speed solves
        again, cached).
    dt : float
        The control period [s] > 0 of the discrete model.
    q : tuple of 4 floats
        Diagonal of ``Q`` >= 0 on ``(e, e', theta_e, theta_e')``.
    r : float
        ``R`` > 0 on the steering [1/rad^2].
    max_steer : float, optional
        Steering limit [rad] in (0, pi/2); default 89 deg.
    """

    type: ClassVar[str] = "lqr"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = CONTROLLER_KEYS["lqr"]

    wheelbase: float = 2.5
    speed: float = 1.0
    dt: float = 0.1
    q: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    r: float = 1.0
    max_steer: float | None = None

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("wheelbase", "speed", "dt", "r"):
            object.__setattr__(self, name, _finite(owner, name, getattr(self, name), strict=True))
        q = tuple(self.q)
        if len(q) != 4:
            raise ValueError(f"{owner}.q must have 4 entries, got {self.q!r}")
        object.__setattr__(self, "q", tuple(_finite(owner, "q", v, strict=False) for v in q))
        _limit(owner, self.max_steer)
        lqr_gains(self.speed, self.dt, self.wheelbase, self.q, self.r)  # solvable

    @classmethod
    def from_experiment(cls, settings: ExperimentSettings) -> LqrSteering:
        """From ``[vehicle] wheelbase``, ``speed``, ``max_steer_deg``, ``[simulation] dt`` and
        the ``[controller]`` keys ``q_lateral``, ``q_lateral_rate``, ``q_heading``,
        ``q_heading_rate`` and ``r_steer``."""
        c, v = settings.controller, settings.vehicle
        q = (c["q_lateral"], c["q_lateral_rate"], c["q_heading"], c["q_heading_rate"])
        try:
            return cls(
                v["wheelbase"], v["speed"], settings.dt, q, c["r_steer"], settings.steer_limit
            )
        except ValueError as exc:  # no stabilizing solution for these weights
            keys = ", ".join(f"{k} = {c[k]!r}" for k in (*LQR_Q_KEYS, "r_steer"))
            raise ConfigError(
                f"[controller] {keys}: {exc}; weights closer to each other are solved"
            ) from None

    @property
    def steer_limit(self) -> float:
        """The bound [rad] applied to the returned steering angle."""
        return _steer_limit(self.max_steer)

    @property
    def gains(self) -> tuple[float, float, float, float]:
        """``K`` at :attr:`speed` (:func:`lqr_gains`)."""
        return lqr_gains(self.speed, self.dt, self.wheelbase, self.q, self.r)

    def pack(self, ctrl: NDArray[np.float64]) -> None:
        """Write the law, ``L``, the limit and the gains ``K`` into ``ctrl``; no covariance."""
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.LQR)
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_LIMIT] = self.steer_limit
        ctrl[codes.C_LQR_K : codes.C_LQR_K + 4] = self.gains

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
        applied: ArrayLike = 0.0,
    ) -> Steering:
        """Steering [rad] for each rear-axle pose ``(..., 3)`` at speed ``v`` [m/s] (the
        gains solved at that speed), ``applied`` the steering [rad] on the wheels at each
        pose (broadcast; default straight). ``factor`` is ignored."""
        q = as_poses(poses)
        law = self if speed == self.speed else replace(self, speed=float(speed))
        wheels = np.broadcast_to(np.asarray(applied, dtype=np.float64), q.shape[:-1])
        if not np.all(np.isfinite(wheels)):
            raise ValueError("applied must be finite steering angles [rad]")
        normals = np.zeros((*q.shape[:-1], 1, 3))
        normals[..., 0, 0] = wheels
        return compiled_steer(law, road, q, speed, station, None, normals=normals)


register(RearWheelFeedback)
register(LqrSteering)
