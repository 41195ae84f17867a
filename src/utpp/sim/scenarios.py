"""The paper's simulation scenarios (section 3.1), as experiment configurations."""

from __future__ import annotations

from typing import Any

from utpp.errors import ParameterError
from utpp.sim.config import ExperimentConfig, parse_config

__all__ = ["PAPER_CASES", "PAPER_ROADS", "paper_config"]

PAPER_ROADS: dict[str, dict[str, Any]] = {
    "straight": {"type": "line", "slope": 0.0, "intercept": 0.0},
    "circle": {
        "type": "circle",
        "center_x": 0.0,
        "center_y": 5.0,
        "radius": 5.0,
        "direction": "ccw",
    },
}
"""Section 3.1: the straight road ``y = 0``; the circle of radius 5 m centred at (0, 5)."""

PAPER_CASES: dict[str, dict[str, Any]] = {
    "pp_without_noise": {"controller": "pp", "noise": False, "label": "PP w/o noise"},
    "pp_with_noise": {"controller": "pp", "noise": True, "label": "PP w/ noise"},
    "utpp_with_noise": {"controller": "utpp", "noise": True, "label": "UTPP w/ noise"},
}
"""The three cases of Figures 9 and 10."""


def paper_config(
    road: str, case: str, *, steps: int = 300, runs: int = 1, seed: int = 0
) -> ExperimentConfig:
    """The configuration of one road and case of the paper.

    Section 3.1 fixes: start (0, 0.5) m at yaw 0; L_UT = 3, alpha = 0.001, kappa = 0;
    K_d = 1 s; v = 1 m/s; L_V = 1 m; sigma = (0 m, 0.1 m, 10 deg) for the summed uncertainty;
    T = 0.1 s. It does not give the duration (``steps``) nor the lateral bound of the noise
    (0.5 m here, see :class:`utpp.uncertainty.noise.PaperNoise`). The whole uncertainty is put in
    ``[uncertainty.vehicle]``; the paper only gives the sum ``Sigma_V + Sigma_R``.
    """
    if road not in PAPER_ROADS:
        raise ParameterError(f"road must be one of {sorted(PAPER_ROADS)}, got {road!r}")
    if case not in PAPER_CASES:
        raise ParameterError(f"case must be one of {sorted(PAPER_CASES)}, got {case!r}")
    spec = PAPER_CASES[case]
    return parse_config(
        {
            "road": PAPER_ROADS[road],
            "vehicle": {"wheelbase": 1.0, "speed": 1.0, "model": "paper"},
            "controller": {"type": spec["controller"], "lookahead_gain": 1.0},
            "ut": {"alpha": 1e-3, "kappa": 0.0, "beta": 2.0},
            "uncertainty": {
                "vehicle": {"sigma_x": 0.0, "sigma_y": 0.1, "sigma_yaw_deg": 10.0},
                "road": {"sigma_x": 0.0, "sigma_y": 0.0, "sigma_yaw_deg": 0.0},
            },
            "noise": {"enabled": spec["noise"], "lateral_limit": 0.5},
            "simulation": {
                "dt": 0.1,
                "steps": steps,
                "runs": runs,
                "seed": seed,
                "start_x": 0.0,
                "start_y": 0.5,
                "start_yaw_deg": 0.0,
            },
        }
    )
