"""CommonRoad's vehicle parameters (vehicles 1, 2, 3) for the ``ks``, ``st`` and ``std``
models, read from the package's data file ``utpp/data/vehicles/commonroad.toml``.

The values are those of the vehiclemodels package (commonroad-vehicle-models 3.0.2,
BSD 3-Clause, Technical University of Munich; the licence is beside the data file). This
module imports no compiled code: the experiment schema checks ``[vehicle] parameters`` and
``[vehicle.overrides]`` with it.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from utpp.errors import ParameterError
from utpp.kernels.codes import VEHICLE_PARAMETERS

__all__ = ["DATA_FILE", "PARAMETER_SETS", "VehicleParameters", "parameter_problem"]

DATA_FILE = Path(__file__).resolve().parent.parent / "data" / "vehicles" / "commonroad.toml"
"""The data file of the three parameter sets and the shared tyre coefficients."""

PARAMETER_SETS = ("ford_escort", "bmw_320i", "vw_vanagon")
"""``[vehicle] parameters``: CommonRoad's vehicles 1, 2 and 3."""

_POSITIVE: tuple[str, ...] = (
    "a",
    "b",
    "m",
    "I_z",
    "R_w",
    "I_y_w",
    "steering_max",
    "steering_v_max",
)
_POSITIVE += ("a_max", "v_switch", "v_max", "mu", "h_s")
_NEGATIVE = ("steering_min", "steering_v_min")
_UNIT = ("T_sb", "T_se")


@functools.cache
def _sets() -> dict[str, dict[str, float]]:
    data = tomllib.loads(DATA_FILE.read_text(encoding="utf-8"))
    tire = data["tire"]
    out = {}
    for name in PARAMETER_SETS:
        values = {**data[name], **tire}
        values["mu"] = tire["p_dy1"]  # CommonRoad's st: mu = p_dy1
        out[name] = {key: float(values[key]) for key in VEHICLE_PARAMETERS}
    return out


def parameter_problem(key: str, value: Any) -> str | None:
    """Why ``value`` cannot be the parameter ``key`` (None if it can)."""
    if key not in VEHICLE_PARAMETERS:
        return f"unknown parameter (allowed: {', '.join(sorted(VEHICLE_PARAMETERS))})"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "must be a number"
    v = float(value)
    if not math.isfinite(v):
        return "must be finite"
    if key in _POSITIVE and not v > 0.0:
        return "must be > 0"
    if key in _NEGATIVE and not v < 0.0:
        return "must be < 0"
    if key in _UNIT and not 0.0 <= v <= 1.0:
        return "must be in [0, 1] (a share of the torque)"
    if key == "v_min" and v > 0.0:
        return "must be <= 0 m/s"
    if key in ("steering_max", "steering_min") and abs(v) >= math.pi / 2:
        return "must be within (-pi/2, pi/2) rad"
    if key in ("p_dx1", "p_dy1", "p_cx1", "p_cy1") and v == 0.0:
        return "must not be 0 (the magic formula divides by it)"
    return None


@dataclass(frozen=True)
class VehicleParameters:
    """One CommonRoad parameter set, with overrides applied.

    Parameters
    ----------
    name : str
        One of :data:`PARAMETER_SETS`.
    overrides : Mapping[str, float]
        Values replacing the set's, by the names of
        :data:`utpp.kernels.codes.VEHICLE_PARAMETERS` (``a``, ``b`` [m], ``m`` [kg], ``I_z``
        [kg m^2], ``mu`` [-], ``steering_max`` [rad], ``steering_v_max`` [rad/s], ``a_max``
        [m/s^2], the tyre coefficients ``p_*``, ``r_*``, ...).
    """

    name: str = "bmw_320i"
    overrides: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in PARAMETER_SETS:
            raise ParameterError(
                f"VehicleParameters.name must be one of {list(PARAMETER_SETS)}, got {self.name!r}"
            )
        for key, value in self.overrides.items():
            problem = parameter_problem(key, value)
            if problem is not None:
                raise ParameterError(f"VehicleParameters.overrides[{key!r}] = {value!r}: {problem}")
        frozen = MappingProxyType({k: float(v) for k, v in self.overrides.items()})
        object.__setattr__(self, "overrides", frozen)
        values = self.values
        if values["steering_min"] >= values["steering_max"]:
            raise ParameterError("VehicleParameters: steering_min must be < steering_max")

    @property
    def values(self) -> dict[str, float]:
        """Every parameter by name, overrides applied."""
        return {**_sets()[self.name], **self.overrides}

    @property
    def wheelbase(self) -> float:
        """``a + b`` [m]."""
        v = self.values
        return v["a"] + v["b"]

    def vector(self) -> NDArray[np.float64]:
        """The kernels' parameter vector (:data:`utpp.kernels.codes.VEHICLE_PARAMETERS`)."""
        v = self.values
        return np.array([v[key] for key in VEHICLE_PARAMETERS], dtype=np.float64)
