"""Steering controllers: pure pursuit, the unscented-transform pure pursuit and the
baselines (Monte Carlo PP, confidence-band PP, Stanley), each registered under its
``[controller] type`` (:mod:`utpp.controllers.registry`)."""

# Importing a controller module registers its classes; this order is the order of the
# registered types (pp, utpp, mc-pp, ci-pp, stanley), which error messages list.
from utpp.controllers.pure_pursuit import (
    PHYSICAL_STEER_LIMIT,
    PurePursuit,
    Steering,
    pursuit_angle,
)
from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit  # isort: split

from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
from utpp.controllers.registry import ExperimentSettings, controller_types, register

__all__ = [
    "PHYSICAL_STEER_LIMIT",
    "ConfidencePurePursuit",
    "ExperimentSettings",
    "MonteCarloPurePursuit",
    "PurePursuit",
    "Stanley",
    "Steering",
    "UnscentedPurePursuit",
    "controller_types",
    "pursuit_angle",
    "register",
]
