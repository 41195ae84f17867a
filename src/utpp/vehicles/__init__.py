"""Vehicle models: the kinematic bicycle at the rear axle, CommonRoad's ks, st and std
(:mod:`utpp.vehicles.dynamics`, parameters in :mod:`utpp.vehicles.parameters`) and the
actuators.

The names below load lazily (PEP 562): the vehicle models need the compiled kernels (numba).
:data:`REGULATED_MIN_SPEED`, a default of the experiment schema, is defined here so that the
schema reads it without them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from utpp import lazy_exports

if TYPE_CHECKING:
    from utpp.vehicles.kinematic import Actuator, Vehicle, exact_arc_update, paper_update
    from utpp.vehicles.parameters import VehicleParameters
    from utpp.vehicles.speed_profile import SpeedProfile

REGULATED_MIN_SPEED = 0.5
"""Default ``v_min`` [m/s] of the curvature-regulated speed
(:class:`~utpp.vehicles.kinematic.Actuator`)."""

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    "Actuator": "utpp.vehicles.kinematic",
    "Vehicle": "utpp.vehicles.kinematic",
    "exact_arc_update": "utpp.vehicles.kinematic",
    "paper_update": "utpp.vehicles.kinematic",
    "VehicleParameters": "utpp.vehicles.parameters",
    "SpeedProfile": "utpp.vehicles.speed_profile",
}

__all__ = [
    "REGULATED_MIN_SPEED",
    "Actuator",
    "SpeedProfile",
    "Vehicle",
    "VehicleParameters",
    "exact_arc_update",
    "paper_update",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
