"""Vehicle models: the kinematic bicycle at the rear axle and its actuator limits."""

from utpp.vehicles.kinematic import Actuator, Vehicle, exact_arc_update, paper_update

__all__ = ["Actuator", "Vehicle", "exact_arc_update", "paper_update"]
