"""The experiment-file keys of the built-in controllers, by controller type and section.

They are declared here, apart from the controller classes, so that the experiment schema
(:mod:`utpp.sim.config`) reads them without importing the compiled controllers (numba): the
registry (:mod:`utpp.controllers.registry`) declares each built-in type with its keys and the
entry point of its class, and each class declares the same mapping as its ``keys``
(``keys = CONTROLLER_KEYS["pp"]``), which :func:`~utpp.controllers.registry.register` checks
when the class's module is imported.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from utpp.roads.keys import Key, at_least, non_negative, one_of, positive, with_schema, within

__all__ = ["CONTROLLER_KEYS", "PURSUIT_KEYS", "USER_TYPE", "UT_KEYS", "UT_METHODS", "resolve_entry"]

USER_TYPE = "python"
"""The ``[controller] type`` of a user's own controller (:mod:`utpp.controllers.python`),
whose ``[controller]`` table may hold keys of its own besides ``entry``."""


def resolve_entry(entry: str, base_dir: Path | None) -> str:
    """``entry`` with a ``FILE.py`` part made absolute (relative to ``base_dir``, default the
    working directory); a ``package.module`` entry unchanged."""
    where, _, name = entry.rpartition(":")
    if not where.endswith(".py"):
        return entry
    path = Path(where).expanduser()
    if not path.is_absolute():
        path = (base_dir if base_dir is not None else Path.cwd()) / path
    return f"{path.resolve()}:{name}"


PURSUIT_KEYS: Mapping[str, Key] = {
    "lookahead_gain": Key(float, 1.0, non_negative),
    "min_lookahead": Key(float, 0.0, non_negative),
    "lateral_gain": Key(float, 0.0, non_negative),
    "sigma_gain": Key(float, 0.0, non_negative),
    "curvature_gain": Key(float, 0.0, non_negative),
    "max_lookahead": Key(float, 1e9, positive),
}
"""The ``[controller]`` keys of the look-ahead law
(:class:`~utpp.controllers.pure_pursuit.PurePursuit`), shared by every controller built on it:
``lookahead_gain`` ``K_d`` [s], ``min_lookahead`` ``d_min`` [m], ``lateral_gain`` ``k_e``
[-], ``sigma_gain`` ``k_sigma`` [-], ``curvature_gain`` ``k_kappa`` [m^2], ``max_lookahead``
``d_max`` [m]."""

UT_METHODS = ("sigma_points", "second_order")
"""How UTPP computes its mean: the paper's sigma points, or their ``alpha -> 0`` limit."""

UT_KEYS: Mapping[str, Key] = {
    "alpha": Key(
        float,
        1e-3,
        within(
            1e-4,
            1e4,
            "",
            "the UT weights 1/(2 alpha^2 (3 + kappa)) must stay finite and amplify rounding by "
            "at most ~1e7, and the spread alpha sqrt(3 + kappa) sigma must be representable",
        ),
    ),
    "kappa": Key(
        float,
        0.0,
        with_schema(
            lambda v: None if v > -3 else "must be > -3 (L + kappa > 0)", exclusiveMinimum=-3
        ),
    ),
    "beta": Key(float, 2.0),
    "method": Key(str, "sigma_points", one_of(*UT_METHODS)),
}
"""The ``[ut]`` keys: the scaled UT's ``alpha``, ``kappa``, ``beta`` [-] and the ``method``
(:data:`UT_METHODS`)."""


def _entry_problem(value: str) -> str | None:
    """Why ``[controller] entry`` is not ``"FILE.py:Class"`` or ``"package.module:Class"``."""
    where, sep, name = value.rpartition(":")
    if not (sep and where.strip() and name.strip().isidentifier()):
        return "must be 'FILE.py:Class' or 'package.module:Class'"
    return None


MAX_WEIGHT = 1e12
"""The largest weight of the LQR's and the MPC's costs [-]: their Riccati solve and QP
work in float64 on sums of weighted squares, and at 1e300 those overflow (scipy and OSQP then
fail); a ratio of 1e12 between two weights is still solved."""

WEIGHT_REASON = "a larger weight overflows the float64 solve; weights act by their ratios"
weight = within(0.0, MAX_WEIGHT, "", WEIGHT_REASON)
positive_weight = within(0.0, MAX_WEIGHT, "", WEIGHT_REASON, open_low=True)

MAX_HORIZON = 500
"""The longest MPC horizon [periods]: its QP is dense, an ``N x N`` Hessian from a ``2N x N``
prediction per run and period (about 0.1 s per run and period at 500)."""


CONTROLLER_KEYS: Mapping[str, Mapping[str, Mapping[str, Key]]] = {
    "pp": {"controller": PURSUIT_KEYS},
    "utpp": {"controller": PURSUIT_KEYS, "ut": UT_KEYS},
    "mc-pp": {"controller": {**PURSUIT_KEYS, "samples": Key(int, 1000, at_least(1))}},
    "ci-pp": {
        "controller": {
            **PURSUIT_KEYS,
            "confidence": Key(
                float,
                0.95,
                with_schema(
                    lambda v: None if 0 <= v < 1 else "must be in [0, 1)",
                    minimum=0,
                    exclusiveMaximum=1,
                ),
            ),
        }
    },
    "stanley": {
        "controller": {
            "gain": Key(float, 0.5, non_negative),
            "softening": Key(float, 1.0, non_negative),
        }
    },
    "rear-wheel": {
        "controller": {
            "rw_heading_gain": Key(float, 1.0, non_negative),
            "rw_lateral_gain": Key(float, 0.5, non_negative),
        }
    },
    "lqr": {
        "controller": {
            "q_lateral": Key(float, 1.0, weight),
            "q_lateral_rate": Key(float, 1.0, weight),
            "q_heading": Key(float, 1.0, weight),
            "q_heading_rate": Key(float, 1.0, weight),
            "r_steer": Key(float, 1.0, positive_weight),
        }
    },
    "mpc": {
        "controller": {
            "mpc_horizon": Key(
                int,
                10,
                within(1, MAX_HORIZON, "periods", "the QP is dense: N x N per run and period"),
            ),
            "mpc_q_lateral": Key(float, 1.0, weight),
            "mpc_q_heading": Key(float, 0.5, weight),
            "mpc_r_steer": Key(float, 0.01, weight),
            "mpc_r_rate": Key(float, 1.0, positive_weight),
        }
    },
    USER_TYPE: {"controller": {"entry": Key(str, None, lambda v: _entry_problem(v))}},
}
"""The keys each built-in controller type reads, by section (``"controller"``, ``"ut"``):
PP and UTPP the look-ahead law's, UTPP also :data:`UT_KEYS`; MC-PP its ``samples`` ``K``
[-], CI-PP its ``confidence`` ``c`` [-]; Stanley its ``gain`` ``k`` [1/s] and ``softening``
``k_s`` [m/s]; rear-wheel feedback its ``rw_heading_gain`` ``k_theta`` [1/m] and
``rw_lateral_gain`` ``k_e`` [1/m^2] (PythonRobotics' ``KTH = 1``, ``KE = 0.5``); LQR the
diagonal of ``Q`` on ``(e, e', theta_e, theta_e')`` (``q_lateral`` [1/m^2],
``q_lateral_rate`` [s^2/m^2], ``q_heading`` [1/rad^2], ``q_heading_rate`` [s^2/rad^2]) and
``R`` (``r_steer`` [1/rad^2]), PythonRobotics' ``Q = I``, ``R = I``; MPC
(:mod:`utpp.controllers.mpc`) its ``mpc_horizon`` ``N`` [periods], the weights
``mpc_q_lateral`` [1/m^2], ``mpc_q_heading`` [1/rad^2], ``mpc_r_steer`` and ``mpc_r_rate``
[1/rad^2]; a user's controller (``type = "python"``) its ``entry``
(:mod:`utpp.controllers.python`) and any keys of its own."""
