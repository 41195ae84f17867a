"""Pose uncertainty: covariances and the scaled unscented transform (paper, sections A and D),
the noise models of a simulation (eq. 46 and a measurement model) and the pose UKF."""

from utpp.uncertainty.noise import MeasurementNoise, PaperNoise
from utpp.uncertainty.ukf import UkfParameters, UkfState, nees, ukf_predict, ukf_update
from utpp.uncertainty.unscented import (
    POSE_DIM,
    PoseCovariance,
    SigmaPoints,
    sqrt_covariance,
    symmetric_matrix,
)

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
