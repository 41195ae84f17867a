"""A speed profile along the road: how fast the vehicle is commanded to drive at each station.

The profile is computed once per simulation from the road's curvature
(:mod:`utpp.kernels.profile`: the curvature cap and the forward-backward pass of Lipp and
Boyd 2014), and the closed loop commands the profile's speed at the station the controller
sees, through the speed actuator when one is configured
(:class:`~utpp.vehicles.kinematic.Actuator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from utpp.errors import ParameterError
from utpp.kernels import profile as kp
from utpp.kernels.road import RoadTable

__all__ = ["MAX_PROFILE_STATIONS", "SpeedProfile"]

MAX_PROFILE_STATIONS = 2_000_000
"""Most stations of a profile (16 MB of speeds): a longer road needs a longer station step."""


@dataclass(frozen=True)
class SpeedProfile:
    """The limits of a speed profile ``v(s)`` along a road.

    ``v(s)`` is the largest speed profile with ``v <= max_speed``, lateral acceleration
    ``v^2 |kappa(s)| <= max_lateral_accel``, and ``d(v^2)/ds`` within ``[-2 max_brake,
    2 max_accel]`` along the arc length, at the stations ``0, ds, 2 ds, ..`` with ``ds <=
    station_step`` (:func:`utpp.kernels.profile.forward_backward`).

    Parameters
    ----------
    max_lateral_accel : float
        ``a_lat`` [m/s^2], > 0.
    max_accel, max_brake : float
        ``a``, ``b`` [m/s^2], > 0.
    max_speed : float
        ``v_max`` [m/s], > 0.
    station_step : float
        Largest distance ``ds`` [m] between the stations of the profile, > 0.

    References
    ----------
    T. Lipp, S. Boyd, "Minimum-time speed optimisation over a fixed path", International
    Journal of Control 87(6), 2014.
    """

    max_lateral_accel: float
    max_accel: float
    max_brake: float
    max_speed: float
    station_step: float = 0.5

    def __post_init__(self) -> None:
        for name in ("max_lateral_accel", "max_accel", "max_brake", "max_speed", "station_step"):
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0.0):
                raise ParameterError(
                    f"SpeedProfile.{name} must be a finite number > 0, got {value!r}"
                )

    def stations(self, table: RoadTable) -> tuple[float, int]:
        """The step ``ds`` [m] and the number ``n`` of the profile's stations on the road of
        ``table``: ``n - 1`` equal steps from 0 to the road's length (one station on a line,
        where the profile is ``max_speed``)."""
        length = float(table.length)
        if not math.isfinite(length):
            return 0.0, 1
        n = math.ceil(length / self.station_step) + 1
        if n > MAX_PROFILE_STATIONS:
            raise ParameterError(
                f"SpeedProfile.station_step = {self.station_step!r}: gives {n} stations on a "
                f"{length:.6g} m road, more than {MAX_PROFILE_STATIONS} (take a longer step)"
            )
        return length / (n - 1), n

    def speeds(self, table: RoadTable) -> tuple[float, NDArray[np.float64]]:
        """The step ``ds`` [m] and the speeds ``v(i ds)`` [m/s] of the profile on the road of
        ``table`` (a loop's last station is its first)."""
        ds, n = self.stations(table)
        out = np.empty(n)
        if n == 1:
            out[0] = self.max_speed
            return ds, out
        kappa, arc = np.empty(n), np.empty(n - 1)
        kp.sample_road(table, ds, kappa, arc)
        kp.forward_backward(
            kappa, arc, bool(table.closed), float(self.max_lateral_accel), float(self.max_accel),
            float(self.max_brake), float(self.max_speed), np.empty(n), out,
        )  # fmt: skip
        return ds, out
