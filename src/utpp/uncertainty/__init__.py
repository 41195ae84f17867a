"""Pose uncertainty: covariances and the scaled unscented transform (paper, sections A and D),
the noise models of a simulation (eq. 46 and a measurement model) and the pose UKF.

The names below load lazily (PEP 562): the noise models and the UKF need the compiled kernels
(numba), the covariances of :mod:`utpp.uncertainty.unscented`, which the experiment schema
checks with, do not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from utpp import lazy_exports

if TYPE_CHECKING:
    from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
    from utpp.uncertainty.ukf import UkfParameters, UkfState, nees, ukf_predict, ukf_update
    from utpp.uncertainty.unscented import (
        POSE_DIM,
        PoseCovariance,
        SigmaPoints,
        sqrt_covariance,
        symmetric_matrix,
    )

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    "MeasurementNoise": "utpp.uncertainty.noise",
    "POSE_DIM": "utpp.uncertainty.unscented",
    "PaperNoise": "utpp.uncertainty.noise",
    "PoseCovariance": "utpp.uncertainty.unscented",
    "SigmaPoints": "utpp.uncertainty.unscented",
    "UkfParameters": "utpp.uncertainty.ukf",
    "UkfState": "utpp.uncertainty.ukf",
    "nees": "utpp.uncertainty.ukf",
    "sqrt_covariance": "utpp.uncertainty.unscented",
    "symmetric_matrix": "utpp.uncertainty.unscented",
    "ukf_predict": "utpp.uncertainty.ukf",
    "ukf_update": "utpp.uncertainty.ukf",
}

__all__ = [
    "POSE_DIM",
    "MeasurementNoise",
    "PaperNoise",
    "PoseCovariance",
    "SigmaPoints",
    "UkfParameters",
    "UkfState",
    "nees",
    "sqrt_covariance",
    "symmetric_matrix",
    "ukf_predict",
    "ukf_update",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
