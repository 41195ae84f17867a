"""Where does using the pose uncertainty pay? ``utpp study --regimes --out DIR``.

The UT correction ``1/2 sum Sigma_ij d2delta/dx_i dx_j`` matters where the steering law is
curved in the pose. This study runs every controller on common random numbers in a designed
set of *cells* (:data:`REGIMES`), each one regime the correction should be sensitive to,
moved away from the paper's anchors one or two factors at a time:

* the anchors: the paper's straight road and circle (R = 5 m, d_l = 1 m), its noise;
* tight curves with ``R`` comparable to ``d_l`` (a circle of R = 1.5 m, an S-curve path of
  R = 3 m given as a curve road), large heading uncertainty (30 deg, on the anchor circle
  and the tight one), the look-ahead fallback (lateral noise of 0.5 m with a 2 m bound, so
  the vehicle is often farther than ``d_l`` from the road), the steering limit (15 deg on
  the anchor circle, which needs 11 deg; 35 deg on the tight circle, which needs 34 deg),
  high speed with the exact bicycle (10 m/s, L = 2.7 m, d_l = 10 m on circles of 30 m and
  12 m);
* the measurement model with a pose UKF in the loop: on the anchors, the tight circle, with
  a biased road detection (``Sigma_R``: 0.2 m, 3 deg, held 5 s) and with a large
  measurement noise (0.3 m, 20 deg: the UKF's covariance is large);
* a real lane: esmini's ``curves.xodr`` lane -1 through its S-bend, under both noise models;
* vehicles as they are (:data:`VEHICLE_CELLS`), moved from a dynamic anchor (``st``:
  CommonRoad's single-track model with the BMW 320i's parameters at 15 m/s on ``curves.xodr``
  lane -1 from s = 330 m, K_d = 1 s with d_min = 3 m, the paper's noise with sigma = (0,
  0.1 m, 2 deg): a heading redrawn with 10 deg at 15 m/s would move the car 0.26 m sideways
  every period) along the axes that decide path tracking on real roads: the vehicle model
  (the exact kinematic bicycle with the same wheelbase and steering limit; ``std``, the
  single-track drift model with wheel dynamics, which costs two to three orders of magnitude
  more per step and so runs at most :data:`STD_RUNS` runs of :data:`STD_STEPS` steps; the
  other vehicle cells at most :data:`VEHICLE_RUNS`), the speed (5 to 30 m/s on
  ``curves.xodr`` and on a route of CARLA's Town03 with arcs of R = 51 m and 101 m), the
  friction ``mu`` (0.5, 0.3; and 0.5 at 25 m/s, past the limit on the R = 98 m arc), the
  steering's lag and dead time (0.1 and 0.3 s), and the anchor with the measurement model
  and a UKF. A cell is one entry of :data:`REGIMES` (its overrides of the anchor's
  experiment, its axis, and, where a run is dear, fewer runs or steps).

A full factorial design over the paper-side factors alone would be 2^8 cells of 10^4 runs; one- and
two-factor moves from the anchors answer "is there *any* regime where it wins" at a cost
that runs in about a quarter of an hour on two cores. The regime "UKF covariance growing
between measurements" is the cell whose filter is corrected every tenth period only
(``[estimator] measurement_every = 10``): in between it predicts, and the controller steers
from the predicted mean and covariance.

Statistics
----------
Every cell runs :data:`CONTROLLERS` with the same seed (run ``k`` of every controller draws
the same noise; MC-PP's samples come from their own stream). Per cell and controller: the
mean RMS lateral offset and RMS steering rate over the runs, and the paired difference
against PP (:func:`utpp.study.stats.paired_difference_ci`). Multiple comparisons: Holm's step-down
procedure over all (cell, controller) differences of one metric at family-wise level 0.05,
carried out with intervals: the comparison of rank ``i`` (by p-value, from 0) is tested with
its paired t-interval at level ``1 - 0.05 / (m - i)`` (:func:`holm_levels`), and its verdict
(``smaller``, ``larger``, ``not distinguishable``) is read from that interval, in rank order,
stopping at the first interval that contains 0, as Holm does.

Files: ``DIR/regimes.md``; under ``DIR/regimes/``: ``cells.csv`` (every cell, controller and
metric: mean, paired difference, Holm level, Holm interval, verdict), the two frontier sweeps
(:mod:`utpp.study.frontier`), ``parting.csv`` (where the second-order limit and UTPP at
alpha = 0.001 differ along closed-loop paths) and ``tangency.csv`` (:func:`tangency_probe`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sstats

from utpp import PoseCovariance, PurePursuit, SigmaPoints, UnscentedPurePursuit
from utpp.controllers.compiled import controller_vector, steer_batch
from utpp.errors import ParameterError
from utpp.kernels import lookahead as ka
from utpp.kernels import road as kr
from utpp.roads import Line
from utpp.roads.table import build_table
from utpp.sim.config import ExperimentConfig, apply_overrides, parse_config
from utpp.sim.examples import MAPS
from utpp.sim.experiment import build_experiment
from utpp.sim.metrics import RunMetrics
from utpp.sim.progress import expect_runs
from utpp.sim.scenarios import paper_config
from utpp.sim.simulate import simulate
from utpp.study.compare import parse_specs
from utpp.study.frontier import frontier_table, write_frontier
from utpp.study.stats import Interval, paired_difference_ci
from utpp.study.sweep import TABLE, parse_params, plan_sweep, read_table, run_sweep
from utpp.vehicles.parameters import VehicleParameters

__all__ = [
    "CONTROLLERS",
    "QUICK",
    "REGIMES",
    "VEHICLE_ANCHOR",
    "VEHICLE_CELLS",
    "Regime",
    "holm_levels",
    "holm_verdicts",
    "regime_config",
    "regime_frontier",
    "with_extra",
]

ALPHA = 0.05
"""Family-wise error rate of each Holm family."""

CURVES_FILE = MAPS / "opendrive" / "esmini" / "curves.xodr"
TOWN03_FILE = MAPS / "opendrive" / "carla" / "Town03.xodr"
TOWN03_ROUTE = ("76", "104", "77")
"""Town03's route through junction 94 (386 m; lane -1 of road 76 has arcs of R = 51 m and
101 m between s = 66 m and 181 m); the cells start at s = :data:`TOWN03_START`."""
TOWN03_START = 40.0

CONTROLLERS: tuple[tuple[str, str], ...] = (
    ("pp", "PP"),
    ("utpp", "UTPP alpha 0.001"),
    ("utpp:ut.alpha=1", "UTPP alpha 1"),
    ("utpp:ut.method=second_order", "UTPP second order"),
    ("mc-pp", "MC-PP"),
    ("ci-pp", "CI-PP"),
    ("stanley", "Stanley"),
)
"""(spec, name); PP first: the reference of every paired difference. MC-PP's sample count is
set per cell (:attr:`Regime.samples`)."""

_MEASUREMENT = {"noise.model": "measurement", "estimator.type": "ukf"}
_FAST = {
    "vehicle.wheelbase": 2.7,
    "vehicle.speed": 10.0,
    "vehicle.model": "exact",
}


STEPS = 150
"""Steps per run (15 s at dt = 0.1 s: the start transient of about 5 s and 10 s on track)."""

VEHICLE_RUNS = 1000
"""The most runs of a vehicle cell (:attr:`Regime.runs`): a run-step of st on a lane costs
several times one of the paper's bicycle on a circle, and the paired differences of runs on
common random numbers are narrow (the document shows each interval)."""

STD_RUNS = 100
"""The most runs of the cell with the ``std`` model, of :data:`STD_STEPS` steps: a step of
it costs two to three orders of magnitude more than one of ``exact``
(``bench/vehicle_models.py``)."""
STD_STEPS = 100


@dataclass(frozen=True)
class Regime:
    """One cell of the design: a base road, the overrides that move it, and why.

    ``axis`` groups the vehicle cells in the document (empty for the paper-side cells);
    ``runs`` caps the study's runs for the cell (None: the study's); ``steps`` is the cell's
    steps per run."""

    key: str
    road: str  # "straight" | "circle" | "path" | "curves" | "town03"
    noise: str  # "paper" | "measurement"
    what: str
    why: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    samples: int = 32
    axis: str = ""
    runs: int | None = None
    steps: int = STEPS

    def cell_runs(self, runs: int) -> int:
        """The runs of this cell in a study of ``runs`` runs per cell."""
        return runs if self.runs is None else min(runs, self.runs)


def _circle(radius: float) -> dict[str, Any]:
    return {"road.radius": radius, "road.center_y": radius}


VEHICLE_ANCHOR: dict[str, Any] = {
    "vehicle.model": "st",
    "vehicle.parameters": "bmw_320i",
    "vehicle.speed": 15.0,
    "controller.lookahead_gain": 1.0,
    "controller.min_lookahead": 3.0,
    "uncertainty.vehicle.sigma_yaw_deg": 2.0,
}
"""The dynamic anchor's overrides of a lane's base experiment (module docstring)."""


def _car(what: str, axis: str, **keys: Any) -> dict[str, Any]:
    """The keyword arguments of a vehicle cell: the anchor moved by ``keys`` (dotted keys
    with ``__`` for ``.``)."""
    moved = {k.replace("__", "."): v for k, v in keys.items()}
    return {"what": what, "axis": axis, "overrides": {**VEHICLE_ANCHOR, **moved}, "samples": 16,
            "runs": VEHICLE_RUNS}  # fmt: skip


_BMW = VehicleParameters("bmw_320i")
_KINEMATIC_BMW = {
    "vehicle.model": "exact",
    "vehicle.wheelbase": _BMW.wheelbase,
    "vehicle.max_steer_deg": math.degrees(_BMW.values["steering_max"]),
    "vehicle.max_steer_rate_deg": math.degrees(_BMW.values["steering_v_max"]),
}
"""The exact bicycle with the BMW 320i's wheelbase ``a + b``, steering limit and steering
rate limit (the limits st keeps as CommonRoad's constraints)."""
_ST = "st, BMW 320i"
_CURVES = "curves.xodr lane -1"
_TOWN = "Town03 route 76-104-77"


REGIMES: tuple[Regime, ...] = (
    Regime("straight", "straight", "paper", "the paper's straight road", "anchor"),
    Regime("circle", "circle", "paper", "the paper's circle, R = 5 m", "anchor"),
    Regime(
        "circle-yaw30", "circle", "paper", "circle R = 5 m, sigma_yaw = 30 deg",
        "large heading uncertainty", {"uncertainty.vehicle.sigma_yaw_deg": 30.0},
    ),
    Regime(
        "tight", "circle", "paper", "circle R = 1.5 m (d_l = 1 m)",
        "tight curve, R comparable to d_l", _circle(1.5),
    ),
    Regime(
        "tight-yaw30", "circle", "paper", "circle R = 1.5 m, sigma_yaw = 30 deg",
        "tight curve and large heading uncertainty",
        {**_circle(1.5), "uncertainty.vehicle.sigma_yaw_deg": 30.0},
    ),
    Regime(
        "s-curve", "path", "paper", "S-curve path, R = 3 m arcs joined by clothoids",
        "tight curves on a curve road (local road model, joints)", samples=16,
    ),
    Regime(
        "far", "circle", "paper", "circle R = 5 m, sigma_y = 0.5 m, lateral bound 2 m",
        "often farther than d_l from the road: the look-ahead fallback",
        {"uncertainty.vehicle.sigma_y": 0.5, "noise.lateral_limit": 2.0},
    ),
    Regime(
        "limit", "circle", "paper", "circle R = 5 m, steering limit 15 deg (needs 11)",
        "at the steering limit", {"vehicle.max_steer_deg": 15.0},
    ),
    Regime(
        "tight-limit", "circle", "paper", "circle R = 1.5 m, steering limit 35 deg (needs 34)",
        "tight curve at the steering limit", {**_circle(1.5), "vehicle.max_steer_deg": 35.0},
    ),
    Regime(
        "fast", "circle", "paper", "10 m/s, exact bicycle, L = 2.7 m, d_l = 10 m, R = 30 m",
        "high speed with the exact bicycle", {**_FAST, **_circle(30.0)},
    ),
    Regime(
        "fast-tight", "circle", "paper", "10 m/s, exact bicycle, d_l = 10 m, R = 12 m",
        "high speed, R comparable to d_l", {**_FAST, **_circle(12.0)},
    ),
    Regime(
        "curves", "curves", "paper", "curves.xodr lane -1 from s = 330 m (S-bend, R ~ 100 m)",
        "a real lane", samples=16,
    ),
    Regime("straight-ukf", "straight", "measurement", "straight road", "anchor, UKF"),
    Regime("circle-ukf", "circle", "measurement", "circle R = 5 m", "anchor, UKF"),
    Regime(
        "tight-ukf", "circle", "measurement", "circle R = 1.5 m", "tight curve, UKF",
        _circle(1.5),
    ),
    Regime(
        "bias-ukf", "circle", "measurement",
        "circle R = 5 m, road detection error 0.2 m / 3 deg held 5 s",
        "biased road detection",
        {
            "uncertainty.road.sigma_y": 0.2,
            "uncertainty.road.sigma_yaw_deg": 3.0,
            "noise.road_correlation_time": 5.0,
        },
    ),
    Regime(
        "noisy-ukf", "circle", "measurement", "circle R = 5 m, measurement noise 0.3 m / 20 deg",
        "large measurement noise: a large UKF covariance",
        {"uncertainty.vehicle.sigma_y": 0.3, "uncertainty.vehicle.sigma_yaw_deg": 20.0},
    ),
    Regime(
        "sparse-ukf", "circle", "measurement",
        "circle R = 5 m, the UKF corrected every 10th period (1 s)",
        "the UKF's covariance growing between measurements",
        {"estimator.measurement_every": 10},
    ),
    Regime(
        "curves-ukf", "curves", "measurement", "curves.xodr lane -1 from s = 330 m",
        "a real lane, UKF", samples=16,
    ),
    # vehicles as they are: the dynamic anchor and its one- and two-factor moves
    Regime("st", "curves", "paper", why="dynamic anchor",
           **_car(f"{_ST}, 15 m/s, {_CURVES}", "anchor")),
    Regime("st-exact", "curves", "paper", why="the kinematic bicycle the UT's model assumes",
           **_car(f"exact bicycle (the BMW's L = a + b and steering limits), 15 m/s, "
                  f"{_CURVES}", "vehicle model",
                  **{k.replace(".", "__"): v for k, v in _KINEMATIC_BMW.items()})),
    Regime("st-std", "curves", "paper", why="tyre slip and wheel dynamics (a dear model: "
           f"at most {STD_RUNS} runs of {STD_STEPS} steps)",
           **{**_car(f"std, BMW 320i, 15 m/s, {_CURVES}", "vehicle model",
                     vehicle__model="std"), "runs": STD_RUNS, "steps": STD_STEPS}),
    Regime("st-5", "curves", "paper", why="low speed",
           **_car(f"{_ST}, 5 m/s, {_CURVES}", "speed", vehicle__speed=5.0)),
    Regime("st-25", "curves", "paper", why="high speed, 0.65 g on the R = 98 m arc",
           **_car(f"{_ST}, 25 m/s, {_CURVES}", "speed", vehicle__speed=25.0)),
    Regime("st-30", "curves", "paper", why="highway speed, 0.94 g on the R = 98 m arc",
           **_car(f"{_ST}, 30 m/s, {_CURVES}", "speed", vehicle__speed=30.0)),
    Regime("town-5", "town03", "paper", why="a town's tight arcs at low speed",
           **_car(f"{_ST}, 5 m/s, {_TOWN}", "speed", vehicle__speed=5.0)),
    Regime("town-15", "town03", "paper", why="a town's arcs at the anchor's speed",
           **_car(f"{_ST}, 15 m/s, {_TOWN}", "speed")),
    Regime("town-30", "town03", "paper", steps=110,
           why="past the friction limit on the R = 51 m arc (110 steps: the route's end)",
           **_car(f"{_ST}, 30 m/s, {_TOWN}", "speed", vehicle__speed=30.0)),
    Regime("st-mu0.5", "curves", "paper", why="wet road",
           **_car(f"{_ST}, 15 m/s, mu = 0.5, {_CURVES}", "friction",
                  vehicle__overrides__mu=0.5)),
    Regime("st-mu0.3", "curves", "paper", why="near the friction limit (0.78 mu g on R = 98 m)",
           **_car(f"{_ST}, 15 m/s, mu = 0.3, {_CURVES}", "friction",
                  vehicle__overrides__mu=0.3)),
    Regime("st-25-mu0.5", "curves", "paper", why="past the friction limit (1.3 mu g)",
           **_car(f"{_ST}, 25 m/s, mu = 0.5, {_CURVES}", "friction", vehicle__speed=25.0,
                  vehicle__overrides__mu=0.5)),
    Regime("st-lag0.1", "curves", "paper", why="a steering lag",
           **_car(f"{_ST}, 15 m/s, steering lag 0.1 s, {_CURVES}", "steering actuator",
                  vehicle__steer_time_constant=0.1)),
    Regime("st-lag0.3", "curves", "paper", why="a slow steering",
           **_car(f"{_ST}, 15 m/s, steering lag 0.3 s, {_CURVES}", "steering actuator",
                  vehicle__steer_time_constant=0.3)),
    Regime("st-delay0.1", "curves", "paper", why="a steering dead time",
           **_car(f"{_ST}, 15 m/s, steering dead time 0.1 s, {_CURVES}",
                  "steering actuator", vehicle__steer_delay=0.1)),
    Regime("st-delay0.3", "curves", "paper", why="a long steering dead time",
           **_car(f"{_ST}, 15 m/s, steering dead time 0.3 s, {_CURVES}",
                  "steering actuator", vehicle__steer_delay=0.3)),
    Regime("st-ukf", "curves", "measurement", why="the dynamic anchor, UKF",
           **_car(f"{_ST}, 15 m/s, {_CURVES}", "localization")),
    Regime("st-loc0.1", "curves", "paper", why="a late pose (a localization's latency)",
           **_car(f"{_ST}, 15 m/s, localization delay 0.1 s, {_CURVES}", "localization",
                  noise__localization_delay=0.1)),
    Regime("st-loc0.3", "curves", "paper", why="a long-delayed pose",
           **_car(f"{_ST}, 15 m/s, localization delay 0.3 s, {_CURVES}", "localization",
                  noise__localization_delay=0.3)),
)  # fmt: skip
"""The designed cells (module docstring)."""

VEHICLE_CELLS = tuple(r.key for r in REGIMES if r.axis)
"""The cells of vehicles as they are (an ``axis``; the module docstring)."""

QUICK = ("circle", "tight", "circle-ukf", "st-exact")
"""The cells of ``--quick``: one vehicle cell, the kinematic one, whose compiled loops (a lane,
the exact bicycle, the paper's noise) the quick parting analysis and ``utpp baselines`` share,
so that ``--quick`` compiles no more cases than it did without it."""


def _path_config(runs: int, steps: int, seed: int) -> ExperimentConfig:
    k = 1.0 / 3.0
    segments = [
        {"type": "line", "length": 4.0},
        {"type": "spiral", "length": 2.0, "curv_start": 0.0, "curv_end": k},
        {"type": "arc", "length": 4.0, "curvature": k},
        {"type": "spiral", "length": 4.0, "curv_start": k, "curv_end": -k},
        {"type": "arc", "length": 4.0, "curvature": -k},
        {"type": "spiral", "length": 2.0, "curv_start": -k, "curv_end": 0.0},
        {"type": "line", "length": 30.0},
    ]
    return parse_config(
        {
            "road": {"type": "path", "point_x": 0.0, "point_y": 0.0, "heading_deg": 0.0,
                     "segments": segments},
            "vehicle": {"wheelbase": 1.0, "speed": 1.0, "model": "paper"},
            "controller": {"type": "pp", "lookahead_gain": 1.0},
            "uncertainty": {"vehicle": {"sigma_x": 0.0, "sigma_y": 0.1, "sigma_yaw_deg": 10.0}},
            "noise": {"enabled": True, "lateral_limit": 0.5},
            "simulation": {"dt": 0.1, "steps": steps, "runs": runs, "seed": seed,
                           "start_lateral": 0.5, "start_heading_deg": 0.0},
        }
    )  # fmt: skip


def _curves_config(runs: int, steps: int, seed: int) -> ExperimentConfig:
    road = {"type": "opendrive", "file": str(CURVES_FILE), "road_id": "1", "lane_id": -1,
            "s_start": 330.0}  # fmt: skip
    return _lane_config(road, runs, steps, seed)


def _town03_config(runs: int, steps: int, seed: int) -> ExperimentConfig:
    road = {"type": "opendrive", "file": str(TOWN03_FILE), "route": list(TOWN03_ROUTE),
            "lane_id": -1, "s_start": TOWN03_START}  # fmt: skip
    return _lane_config(road, runs, steps, seed)


def _lane_config(road: Mapping[str, Any], runs: int, steps: int, seed: int) -> ExperimentConfig:
    """A lane's base experiment: the exact bicycle at 5 m/s, PP with K_d = 1 s and d_min =
    3 m, the paper's noise with sigma = (0, 0.1 m, 10 deg)."""
    return parse_config(
        {
            "road": dict(road),
            "vehicle": {"wheelbase": 2.7, "speed": 5.0, "model": "exact"},
            "controller": {"type": "pp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "uncertainty": {"vehicle": {"sigma_x": 0.0, "sigma_y": 0.1, "sigma_yaw_deg": 10.0}},
            "noise": {"enabled": True, "lateral_limit": 0.5},
            "simulation": {"dt": 0.1, "steps": steps, "runs": runs, "seed": seed,
                           "start_lateral": 0.5, "start_heading_deg": 0.0},
        }
    )  # fmt: skip


_ROADS = {"path": _path_config, "curves": _curves_config, "town03": _town03_config}


def regime_config(regime: Regime, *, runs: int, steps: int, seed: int) -> ExperimentConfig:
    """The base experiment of a cell (the controller type is set by each spec)."""
    if regime.road in ("straight", "circle"):
        base = paper_config(regime.road, "pp_with_noise", steps=steps, runs=runs, seed=seed)
    elif regime.road in _ROADS:
        base = _ROADS[regime.road](runs, steps, seed)
    else:
        raise ParameterError(
            f"Regime.road must be straight, circle, {', '.join(_ROADS)}: {regime.road!r}"
        )
    overrides = dict(regime.overrides)
    if regime.noise == "measurement":
        overrides.update(_MEASUREMENT)
    return apply_overrides(base, overrides) if overrides else base


def _regime(key: str) -> Regime:
    return next(r for r in REGIMES if r.key == key)


def _specs(regime: Regime, controllers: Sequence[tuple[str, str]]) -> list[str]:
    return [
        f"mc-pp:controller.samples={regime.samples}" if s == "mc-pp" else s for s, _ in controllers
    ]


def with_extra(extra: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """:data:`CONTROLLERS` and the ``extra`` specs (``utpp compare``'s, e.g. a user's
    controller, ``python:controller.entry=mine.py:Mine``), each named by its spec.

    Raises
    ------
    ParameterError
        An extra spec that is empty or already one of the study's.
    """
    out = list(CONTROLLERS)
    for spec in extra:
        spec = spec.strip()
        if not spec or spec in {s for s, _ in out} or spec in {n for _, n in out}:
            raise ParameterError(
                f"extra controller {spec!r}: a spec that is not one of the study's "
                f"({', '.join(s for s, _ in out)}) was expected"
            )
        out.append((spec, spec))
    return tuple(out)


# --- multiple comparisons -------------------------------------------------------------------


def _p_value(d: NDArray[np.float64]) -> float:
    """Two-sided paired t-test p-value of the differences ``d`` (1 when all are 0)."""
    n = d.size
    se = float(np.std(d, ddof=1)) / math.sqrt(n)
    mean = float(np.mean(d))
    if se == 0.0:
        return 1.0 if mean == 0.0 else 0.0
    return float(2.0 * sstats.t.sf(abs(mean) / se, n - 1))


def holm_levels(
    p_values: ArrayLike, alpha: float = ALPHA
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Holm's step-down levels: the comparison of rank ``i`` (ascending p-value, from 0) of
    ``m`` is tested at ``alpha / (m - i)``; returns each comparison's interval level
    ``1 - alpha / (m - rank)`` and its rank."""
    p = np.asarray(p_values, dtype=np.float64).reshape(-1)
    m = p.size
    order = np.argsort(p, kind="stable")
    rank = np.empty(m, dtype=np.int64)
    rank[order] = np.arange(m)
    return 1.0 - alpha / (m - rank), rank


def holm_verdicts(intervals: Sequence[Interval], ranks: ArrayLike) -> list[str]:
    """Verdicts from the Holm-level intervals, in rank order: ``smaller`` / ``larger`` while
    intervals exclude 0; from the first one that contains 0 on, ``not distinguishable``."""
    r = np.asarray(ranks, dtype=np.int64)
    out = ["not distinguishable"] * len(intervals)
    for i in np.argsort(r, kind="stable"):
        ci = intervals[int(i)]
        if ci.low > 0.0:
            out[int(i)] = "larger"
        elif ci.high < 0.0:
            out[int(i)] = "smaller"
        else:
            break
    return out


# --- running --------------------------------------------------------------------------------


@dataclass(frozen=True)
class CellResult:
    """The per-run metrics of every controller of one cell, and the cell's wall time."""

    regime: Regime
    metrics: dict[str, RunMetrics]
    seconds: float


def run_cell(
    regime: Regime,
    *,
    runs: int,
    steps: int,
    seed: int,
    controllers: Sequence[tuple[str, str]] = CONTROLLERS,
) -> CellResult:
    """Simulate every controller of ``regime`` on common random numbers (metrics only);
    ``controllers``: (spec, name) pairs, PP first (:func:`with_extra`)."""
    t0 = time.perf_counter()
    base = regime_config(regime, runs=runs, steps=steps, seed=seed)
    out: dict[str, RunMetrics] = {}
    specs = parse_specs(base, _specs(regime, controllers), runs=runs)
    for (_, name), spec in zip(controllers, specs, strict=True):
        kwargs = spec.built().simulate_kwargs()  # built once, by parse_specs
        out[name] = simulate(**kwargs, trajectories=False)
    return CellResult(regime, out, time.perf_counter() - t0)


@dataclass(frozen=True)
class _Comparison:
    cell: str
    controller: str
    metric: str
    mean: float
    reference: float
    d: NDArray[np.float64]
    p: float


def _comparisons(cells: Sequence[CellResult], metric: str) -> list[_Comparison]:
    out = []
    for c in cells:
        ref = getattr(c.metrics["PP"], metric)
        for name in list(c.metrics)[1:]:  # the cell's controllers after PP, in order
            x = getattr(c.metrics[name], metric)
            d = x - ref
            out.append(_Comparison(c.regime.key, name, metric, float(np.mean(x)),
                                   float(np.mean(ref)), d, _p_value(d)))  # fmt: skip
    return out


@dataclass(frozen=True)
class Judged:
    """One comparison against PP with its Holm level, interval and verdict."""

    cell: str
    controller: str
    metric: str
    mean: float
    reference: float
    plain: Interval
    level: float
    holm: Interval
    verdict: str


def judge(cells: Sequence[CellResult], metric: str) -> list[Judged]:
    """Every (cell, controller) difference against PP of ``metric``, Holm-corrected."""
    comps = _comparisons(cells, metric)
    levels, ranks = holm_levels([c.p for c in comps])
    zeros = [np.zeros_like(c.d) for c in comps]
    holm = [
        paired_difference_ci(c.d, z, level=float(lv))
        for c, z, lv in zip(comps, zeros, levels, strict=True)
    ]
    plain = [paired_difference_ci(c.d, z) for c, z in zip(comps, zeros, strict=True)]
    verdicts = holm_verdicts(holm, ranks)
    return [
        Judged(c.cell, c.controller, c.metric, c.mean, c.reference, pl, float(lv), h, v)
        for c, pl, lv, h, v in zip(comps, plain, levels, holm, verdicts, strict=True)
    ]


# --- second order against UTPP: where they part ---------------------------------------------


def parting(*, runs: int, seed: int, quick: bool) -> list[dict[str, Any]]:
    """Open loop along UTPP's own closed-loop paths: the steering of UTPP at alpha = 0.001
    and of its second-order limit at every visited pose, classified by where the mean
    pose's target lies (module :mod:`utpp.kernels` semantics): on the fallback branch; on
    the intersection branch within 1 cm of a curvature jump of the road (a joint) or of the
    road's end; near tangency of the look-ahead circle (the target's direction within 10 deg
    of the road normal, where the fallback switch is); elsewhere."""

    far = _regime("far")
    cases = [
        ("paper circle", regime_config(_regime("circle"), runs=runs, steps=150, seed=seed)),
        ("circle, far (fallback)", regime_config(far, runs=runs, steps=150, seed=seed)),
        ("S-curve path", _path_config(runs, 400, seed)),
        ("curves.xodr to its end", apply_overrides(
            _curves_config(runs, 400, seed), {"road.s_start": 1080.0})),
    ]  # fmt: skip
    if quick:  # the cases of the quick cells' compiled loops
        cases = cases[::3]
    expect_runs(len(cases) * runs)
    rows = []
    for name, base in cases:
        ut_cfg = apply_overrides(base, {"controller.type": "utpp"})
        exp = build_experiment(ut_cfg)
        so = build_experiment(apply_overrides(ut_cfg, {"ut.method": "second_order"}))
        result = simulate(**exp.simulate_kwargs())
        table = build_table(exp.road)
        ok = np.arange(result.poses.shape[1])[None, :] < result.row_counts[:, None]
        poses = result.poses[ok]
        stations = result.station[ok]
        speed = exp.vehicle.speed
        ctrl_u, factor = controller_vector(exp.controller)
        ctrl_s, _ = controller_vector(so.controller)
        a_u, _ = steer_batch(table, ctrl_u, poses, speed, stations, factor, True)
        a_s, _ = steer_batch(table, ctrl_s, poses, speed, stations, factor, True)
        utpp: Any = exp.controller  # controller.type = "utpp" above
        d = utpp.pursuit.lookahead_distance(speed)
        joints = _curvature_jumps(table)
        classes = []
        for (x, y, yaw), s0 in zip(poses, stations, strict=True):
            tx, ty, fbm, model = ka.local_model(table, x, y, yaw, d, s0)
            if fbm:
                classes.append("fallback branch")
                continue
            if table.kind == kr.RoadKind.CURVE:
                st = model[1]
                if not table.closed and abs(st - table.length) < 0.01:
                    classes.append("road end")
                    continue
                if joints.size and np.min(np.abs(joints - st)) < 0.01:
                    classes.append("joint")
                    continue
            else:  # the target's station on a line or circle
                c, s = math.cos(yaw), math.sin(yaw)
                st = kr.project(table, x + c * tx - s * ty, y + s * tx + c * ty, s0)
            px, py, tdx, tdy, _ = kr.frame_at(table, st)
            qx, qy = px - x, py - y
            cos = abs(qx * tdx + qy * tdy) / max(math.hypot(qx, qy), 1e-300)
            classes.append("near tangency" if cos < math.sin(math.radians(10.0)) else "elsewhere")
        gap = np.degrees(np.abs(a_u - a_s))
        cls = np.asarray(classes)
        for where in ("elsewhere", "near tangency", "joint", "road end", "fallback branch"):
            sel = cls == where
            if not np.any(sel):
                continue
            g = gap[sel]
            rows.append({"case": name, "where": where, "poses": int(sel.sum()),
                         "median_deg": float(np.median(g)), "p99_deg": float(np.quantile(g, 0.99)),
                         "max_deg": float(np.max(g))})  # fmt: skip
    return rows


TANGENCY_GAPS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5)
"""``d - e`` [m] of the tangency probe (:func:`tangency_probe`)."""
PROBE_ALPHA = 1e-3
"""The UT's alpha of the tangency probe (the paper's)."""
PROBE_SIGMA = (0.0, 0.1, 10.0)
"""The pose's standard deviations (x [m], y [m], yaw [deg]) of the tangency probe."""


def tangency_probe() -> list[dict[str, float]]:
    """UTPP (alpha = 0.001) and its second-order limit as the look-ahead circle nears
    tangency: on the paper's straight road, heading along it, at offset ``e = d - gap`` from
    it (d = 1 m, the paper's sigma). The exact Hessian grows like ``(d^2 - e^2)^(-3/2)``;
    the sigma points (``+-sqrt(3) 0.001 sigma_y = +-1.7e-4 m`` in y) cross tangency once the
    gap is smaller, and fall back there."""

    road = Line(0.0, 0.0, 0.0)
    sx, sy, syaw = PROBE_SIGMA
    cov = PoseCovariance.from_std(sx, sy, math.radians(syaw))
    pursuit = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    ut = UnscentedPurePursuit(pursuit, cov, SigmaPoints(PROBE_ALPHA))
    so = UnscentedPurePursuit(pursuit, cov, SigmaPoints(PROBE_ALPHA), "second_order")
    poses = np.array([[0.0, 1.0 - g, 0.0] for g in TANGENCY_GAPS])
    a_pp = pursuit.steer(road, poses, 1.0).angle
    a_ut = ut.steer(road, poses, 1.0).angle
    a_so = so.steer(road, poses, 1.0).angle
    return [
        {"gap_m": g, "pp_deg": math.degrees(p), "utpp_deg": math.degrees(u),
         "second_order_deg": math.degrees(s), "difference_deg": math.degrees(u - s)}
        for g, p, u, s in zip(TANGENCY_GAPS, a_pp, a_ut, a_so, strict=True)
    ]  # fmt: skip


def _curvature_jumps(table: Any) -> NDArray[np.float64]:
    """Stations [m] of the knots of a curve road where the curvature jumps by more than
    1e-6 1/m (joints of records without a clothoid between them); none for lines/circles."""

    if table.kind != kr.RoadKind.CURVE:
        return np.zeros(0)
    out = []
    knots = table.knots
    for i in range(1, table.n):
        h_prev = 1.0 / table.inv_h[i - 1]
        a = kr.piece_eval(table, i - 1, h_prev)
        b = kr.piece_eval(table, i, 0.0)
        ka = (a[2] * a[5] - a[3] * a[4]) / math.hypot(a[2], a[3]) ** 3
        kb = (b[2] * b[5] - b[3] * b[4]) / math.hypot(b[2], b[3]) ** 3
        if abs(ka - kb) > 1e-6:
            out.append(float(knots[i]))
    return np.asarray(out)


# --- frontier -------------------------------------------------------------------------------

FRONTIER_GAINS = "controller.lookahead_gain=0.7,0.85,1,1.15,1.3,1.5,1.8"
"""PP's and UTPP's look-ahead gains [s] of the frontier sweeps (the paper's is 1)."""


def regime_frontier(road: str, folder: Path, *, runs: int, seed: int) -> Any:
    """The Pareto sweep of PP and UTPP over the look-ahead gain on one of the paper's roads
    (:data:`FRONTIER_GAINS`), written to ``folder``: its frontier table and matched-gain
    check (:mod:`utpp.study.frontier`)."""
    base = paper_config(road, "utpp_with_noise", steps=STEPS, runs=runs, seed=seed)
    plan = plan_sweep(base, parse_params([FRONTIER_GAINS]), "pp,utpp", runs=runs)
    run_sweep(plan, folder, workers=1, progress=False)
    _, checks = write_frontier(folder, plan, "rms_lateral", "rms_steer_rate")
    table = frontier_table(
        read_table(folder / TABLE), list(plan.keys), list(plan.labels), "rms_lateral",
        "rms_steer_rate",
    )  # fmt: skip
    return table, checks[0]
