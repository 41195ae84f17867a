"""Controller objects as the parameter vectors of the compiled steering laws.

The frozen controller dataclasses validate their parameters and lay them out for
:func:`utpp.kernels.control.steer` (their ``pack``, collected by :func:`controller_vector`
for every registered controller: one layout for all of them, so one compiled loop serves
all of them), and :func:`steer_batch` runs that kernel over a batch of
poses for the public ``steer`` methods.
"""

from __future__ import annotations

import numpy as np
from numba import prange
from numpy.typing import ArrayLike, NDArray

from utpp.controllers import registry
from utpp.kernels import codes
from utpp.kernels import control as kc
from utpp.kernels.jit import BatchKernel
from utpp.kernels.road import RoadTable, project

__all__ = ["controller_vector", "lookahead_batch", "steer_batch"]


def controller_vector(controller: object) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The kernel parameters ``(ctrl, factor)`` of a registered controller: ``ctrl`` the
    ``C_SIZE`` vector of :mod:`utpp.kernels.codes` as the controller's ``pack`` fills it,
    ``factor`` (3, 3) the controller's own covariance factor (zeros when ``pack`` returns
    None: PP and Stanley).

    Raises
    ------
    ConfigError
        ``not a utpp controller``: the controller's class is not registered (and, for an
        object with a ``steer`` method, what its class lacks; :func:`registry.lookup`).
    """
    registry.lookup(controller)
    v = np.zeros(codes.C_SIZE)
    factor = controller.pack(v)  # type: ignore[attr-defined]  # typed object; UTPP/MC-PP/CI-PP
    if factor is None:
        factor = np.zeros((3, 3))
    return v, np.ascontiguousarray(factor, dtype=np.float64)


def _steer_loop(tab, ctrl, poses, stations, speed, factors, has_factor, normals, angle, fb):
    for i in prange(poses.shape[0]):
        s0 = stations[i]
        if np.isnan(s0):
            s0 = project(tab, poses[i, 0], poses[i, 1], np.nan)
        a, f = kc.steer(
            tab, ctrl, poses[i, 0], poses[i, 1], poses[i, 2], s0, speed, factors[i],
            has_factor, normals[i],
        )  # fmt: skip
        angle[i] = a
        fb[i] = f


_steer_many = BatchKernel(_steer_loop)


def _flat_batch(
    poses: NDArray[np.float64],
    stations: NDArray[np.float64] | None,
    factors: NDArray[np.float64],
) -> tuple[tuple[int, ...], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The batch shape and writeable flat copies of poses ``(n, 3)``, stations ``(n,)`` (NaN:
    none) and factors ``(n, 3, 3)``: one compiled specialization for every caller."""
    shape = poses.shape[:-1]
    flat = np.array(poses.reshape(-1, 3), dtype=np.float64)
    n = flat.shape[0]
    if stations is None:
        st = np.full(n, np.nan)
    else:
        st = np.array(np.broadcast_to(stations, shape).reshape(-1), dtype=np.float64)
    f = np.array(np.broadcast_to(factors, (*shape, 3, 3)).reshape(n, 3, 3), dtype=np.float64)
    return shape, flat, st, f


def steer_batch(
    table: RoadTable,
    ctrl: NDArray[np.float64],
    poses: NDArray[np.float64],
    speed: float,
    stations: NDArray[np.float64] | None,
    factors: NDArray[np.float64],
    has_factor: bool,
    normals: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Steering of a batch of poses ``(..., 3)``: angles and fallback flags ``(...)``.

    ``stations`` (broadcast against the batch; NaN or None: projected globally),
    ``factors`` (3, 3) or (..., 3, 3), ``normals`` (..., K, 3) MC-PP's draws.
    """
    shape, flat, st, f = _flat_batch(poses, stations, factors)
    n = flat.shape[0]
    samples = max(int(ctrl[kc.C_SAMPLES]), 1)
    if normals is None:
        z = np.zeros((n, samples, 3))
    else:
        z = np.array(np.asarray(normals, dtype=np.float64).reshape(n, samples, 3))
    angle = np.empty(n)
    fb = np.empty(n, dtype=np.bool_)
    _steer_many(n, table, ctrl, flat, st, float(speed), f, bool(has_factor), z, angle, fb)
    return angle.reshape(shape), fb.reshape(shape)


def _distances_loop(tab, ctrl, poses, stations, speed, factors, has_factor, out):
    for i in prange(poses.shape[0]):
        s0 = stations[i]
        if np.isnan(s0):
            s0 = project(tab, poses[i, 0], poses[i, 1], np.nan)
        else:
            s0 = project(tab, poses[i, 0], poses[i, 1], s0)
        out[i] = kc.lookahead_distance(
            tab, ctrl, poses[i, 0], poses[i, 1], s0, speed, factors[i], has_factor
        )


_distances_many = BatchKernel(_distances_loop)


def lookahead_batch(
    table: RoadTable,
    ctrl: NDArray[np.float64],
    poses: NDArray[np.float64],
    speed: float,
    stations: NDArray[np.float64] | None,
    factors: NDArray[np.float64],
    has_factor: bool,
) -> NDArray[np.float64]:
    """Look-ahead distances ``d_l`` [m] of a batch of poses ``(..., 3)`` by the compiled law
    (:func:`utpp.kernels.control.lookahead_distance`); each pose projected from its station
    (None or NaN: a global search)."""
    shape, flat, st, f = _flat_batch(poses, stations, factors)
    n = flat.shape[0]
    out = np.empty(n)
    _distances_many(n, table, ctrl, flat, st, float(speed), f, bool(has_factor), out)
    return out.reshape(shape)
