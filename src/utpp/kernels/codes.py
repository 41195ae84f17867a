"""The integer codes the kernels branch on, one :class:`~enum.IntEnum` per kind of choice,
and the layout of the controller parameter vector.

Python and the compiled kernels read the same members: numba takes an ``IntEnum`` member
named in a compiled function as a compile-time constant (``kind == ControlLaw.STANLEY``);
where a code is passed on to another compiled function, pass ``.value`` (an ``int64``, so
that the callee keeps one compiled specialization). Codes stored in float arrays (the
controller vector's :data:`C_TYPE` slot, the vehicle vector's model slot) are written as
``float(member)`` and read back with ``int(...)``. Where a branch should not even be
compiled for a case (the dispatch of :func:`utpp.kernels.control.steer_law` in a case's
block, :func:`utpp.kernels.loop.case_block`), compare with a plain ``int`` copy of the
member: numba prunes branches on constants it sees before typing, and an enum attribute is
not one of them.

This module imports nothing heavy: the controller classes pack their parameters with it
without loading the compiled kernels.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "C_ADAPTIVE",
    "C_DMAX",
    "C_DMIN",
    "C_GAIN",
    "C_KE",
    "C_KKAPPA",
    "C_KSIGMA",
    "C_LIMIT",
    "C_LQR_K",
    "C_QUANTILE",
    "C_RW_HEADING",
    "C_RW_LATERAL",
    "C_SAMPLES",
    "C_SIZE",
    "C_ST_GAIN",
    "C_ST_SOFT",
    "C_TYPE",
    "C_UT_SCALE",
    "C_WHEELBASE",
    "NO_LOOKAHEAD",
    "VEHICLE_PARAMETERS",
    "ControlLaw",
    "LookaheadPoint",
    "RoadKind",
    "VehicleModel",
]


class ControlLaw(IntEnum):
    """Steering law of :func:`utpp.kernels.control.steer` (the controller vector's
    :data:`C_TYPE` slot)."""

    PP = 0
    """Pure pursuit (paper eq. 18-23)."""
    UTPP = 1
    """The paper's 7-sigma-point UT mean of the pure-pursuit angle (eq. 3-5, 38-39)."""
    MCPP = 2
    """Monte Carlo mean of the pure-pursuit angle over ``K`` pose samples."""
    CIPP = 3
    """Confidence-band pure pursuit (Kim et al. 2023)."""
    STANLEY = 4
    """Stanley (Thrun et al. 2006) on the front axle."""
    UTPP_SECOND_ORDER = 5
    """UTPP's ``alpha -> 0`` limit, ``delta + 1/2 tr(Sigma H)``."""
    REAR_WHEEL = 6
    """Rear-wheel feedback (Samson 1992) on the road's curvature, heading and lateral error."""
    LQR = 7
    """LQR steering on the kinematic error model with curvature feed-forward."""


NO_LOOKAHEAD = frozenset({ControlLaw.STANLEY, ControlLaw.REAR_WHEEL, ControlLaw.LQR})
"""The laws without a look-ahead point (no look-ahead distance to check or draw)."""


class LookaheadPoint(IntEnum):
    """How a curve road finds the look-ahead point (``RoadTable.mode``)."""

    EXACT = 0
    """The intersection of the look-ahead circle with the road's polynomials."""
    OSCULATING = 1
    """The paper's reduction to the osculating circle of three waypoints."""


class VehicleModel(IntEnum):
    """Pose update of :func:`utpp.kernels.vehicle.step`."""

    PAPER = 0
    """The paper's first-order update (eq. 30-33, :func:`~utpp.kernels.vehicle.paper_update`)."""
    EXACT = 1
    """The exact kinematic-bicycle arc (:func:`~utpp.kernels.vehicle.exact_arc_update`)."""
    KS = 2
    """CommonRoad's kinematic single track at the rear axle (:mod:`utpp.kernels.dynamics`)."""
    ST = 3
    """CommonRoad's single track with linear tyres and load transfer (centre of gravity)."""
    STD = 4
    """CommonRoad's single-track drift model: Pacejka tyres and wheel speeds."""


class RoadKind(IntEnum):
    """Geometry of a :class:`utpp.kernels.road.RoadTable` (``RoadTable.kind``)."""

    LINE = 0
    CIRCLE = 1
    CURVE = 2


# The controller parameter vector: one float64 vector of C_SIZE slots for every law, so that
# one compiled loop serves every controller (filled by each class's ``pack``).
C_TYPE = 0  # ControlLaw
C_WHEELBASE = 1  # L_V [m]
C_GAIN = 2  # K_d [s]
C_DMIN = 3  # d_min [m]
C_DMAX = 4  # d_max [m]
C_KE = 5  # k_e [-]
C_KSIGMA = 6  # k_sigma [-]
C_KKAPPA = 7  # k_kappa [m^2]
C_LIMIT = 8  # steering limit [rad]
C_UT_SCALE = 9  # L + lambda = alpha^2 (L + kappa) [-]
C_SAMPLES = 10  # MC-PP's K [-]
C_QUANTILE = 11  # CI-PP's z_{(1+c)/2} [-]
C_ST_GAIN = 12  # Stanley's k [1/s]
C_ST_SOFT = 13  # Stanley's k_s [m/s]
C_ADAPTIVE = 14  # 1.0: the adaptive look-ahead law, 0.0: the paper's
C_RW_HEADING = 15  # rear-wheel feedback's k_theta [1/m]
C_RW_LATERAL = 16  # rear-wheel feedback's k_e [1/m^2]
C_LQR_K = 17  # LQR's gains K (4 slots: e [rad/m], e' [rad s/m], theta_e [-], theta_e' [s])
C_SIZE = 21

# The parameter vector of the CommonRoad models (KS, ST, STD): slot i holds the parameter
# VEHICLE_PARAMETERS[i] (utpp.vehicles.parameters fills it; utpp.kernels.dynamics reads it).
VEHICLE_PARAMETERS = (
    "a", "b", "m", "I_z", "h_s", "R_w", "I_y_w", "T_sb", "T_se",
    "steering_min", "steering_max", "steering_v_min", "steering_v_max",
    "a_max", "v_switch", "v_min", "v_max", "mu",
    "p_cx1", "p_dx1", "p_dx3", "p_ex1", "p_kx1", "p_hx1", "p_vx1",
    "r_bx1", "r_bx2", "r_cx1", "r_ex1", "r_hx1",
    "p_cy1", "p_dy1", "p_dy3", "p_ey1", "p_ky1", "p_hy1", "p_hy3", "p_vy1", "p_vy3",
    "r_by1", "r_by2", "r_by3", "r_cy1", "r_ey1", "r_hy1",
    "r_vy1", "r_vy3", "r_vy4", "r_vy5", "r_vy6",
)  # fmt: skip
"""Names of the CommonRoad parameter vector's slots (units as the vehiclemodels package: m,
kg, kg m^2, rad, rad/s, m/s, m/s^2; tyre coefficients dimensionless); ``mu`` is the
friction coefficient of the ``st`` model (CommonRoad's ``p_dy1`` by default)."""
