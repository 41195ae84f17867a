"""Steering controllers: pure pursuit, the unscented-transform pure pursuit and the
baselines (Monte Carlo PP, confidence-band PP, Stanley), each registered under its
``[controller] type`` (:mod:`utpp.controllers.registry`).

The names below load lazily (PEP 562), each from the module the table names: the
controllers need the compiled code (numba), which the experiment schema, reading the
registry and the keys of :mod:`utpp.controllers.keys` only, does not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from utpp import lazy_exports

if TYPE_CHECKING:
    from utpp.controllers.baselines import ConfidencePurePursuit, MonteCarloPurePursuit, Stanley
    from utpp.controllers.pure_pursuit import (
        PHYSICAL_STEER_LIMIT,
        PurePursuit,
        Steering,
        pursuit_angle,
    )
    from utpp.controllers.registry import ExperimentSettings, controller_types, register
    from utpp.controllers.trackers import LqrSteering, RearWheelFeedback
    from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    "PHYSICAL_STEER_LIMIT": "utpp.controllers.pure_pursuit",
    "ConfidencePurePursuit": "utpp.controllers.baselines",
    "ExperimentSettings": "utpp.controllers.registry",
    "LqrSteering": "utpp.controllers.trackers",
    "RearWheelFeedback": "utpp.controllers.trackers",
    "MonteCarloPurePursuit": "utpp.controllers.baselines",
    "PurePursuit": "utpp.controllers.pure_pursuit",
    "Stanley": "utpp.controllers.baselines",
    "Steering": "utpp.controllers.pure_pursuit",
    "UnscentedPurePursuit": "utpp.controllers.ut_pure_pursuit",
    "controller_types": "utpp.controllers.registry",
    "pursuit_angle": "utpp.controllers.pure_pursuit",
    "register": "utpp.controllers.registry",
}

__all__ = [
    "PHYSICAL_STEER_LIMIT",
    "ConfidencePurePursuit",
    "ExperimentSettings",
    "LqrSteering",
    "MonteCarloPurePursuit",
    "PurePursuit",
    "RearWheelFeedback",
    "Stanley",
    "Steering",
    "UnscentedPurePursuit",
    "controller_types",
    "pursuit_angle",
    "register",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
