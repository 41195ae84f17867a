"""Steering controllers: pure pursuit and the unscented-transform pure pursuit."""

from utpp.controllers.pure_pursuit import (
    PHYSICAL_STEER_LIMIT,
    PurePursuit,
    Steering,
    pursuit_angle,
)
from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit

__all__ = [
    "PHYSICAL_STEER_LIMIT",
    "PurePursuit",
    "Steering",
    "UnscentedPurePursuit",
    "pursuit_angle",
]
