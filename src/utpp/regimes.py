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
* a real lane: esmini's ``curves.xodr`` lane -1 through its S-bend, under both noise models.

A full factorial design over these factors would be 2^8 cells of 10^4 runs; one- and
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
against PP (:func:`utpp.stats.paired_difference_ci`). Multiple comparisons: Holm's step-down
procedure over all (cell, controller) differences of one metric at family-wise level 0.05,
carried out with intervals: the comparison of rank ``i`` (by p-value, from 0) is tested with
its paired t-interval at level ``1 - 0.05 / (m - i)`` (:func:`holm_levels`), and its verdict
(``smaller``, ``larger``, ``not distinguishable``) is read from that interval, in rank order,
stopping at the first interval that contains 0, as Holm does.

Files: ``DIR/regimes.md``; under ``DIR/regimes/``: ``cells.csv`` (every cell, controller and
metric: mean, paired difference, Holm level, Holm interval, verdict), the two frontier sweeps
(:mod:`utpp.frontier`), ``parting.csv`` (where the second-order limit and UTPP at
alpha = 0.001 differ along closed-loop paths) and ``tangency.csv`` (:func:`tangency_probe`).
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sstats

from utpp import __version__
from utpp.compare import parse_specs
from utpp.config import ExperimentConfig, apply_overrides, build_experiment, parse_config
from utpp.metrics import RunMetrics
from utpp.output import atomic_file, write_table
from utpp.scenarios import paper_config
from utpp.simulate import simulate
from utpp.stats import Interval, paired_difference_ci

__all__ = [
    "CONTROLLERS",
    "REGIMES",
    "Regime",
    "holm_levels",
    "holm_verdicts",
    "regime_config",
    "run_regimes",
]

ALPHA = 0.05
"""Family-wise error rate of each Holm family."""

CURVES_FILE = Path(__file__).resolve().parents[2] / "data" / "opendrive" / "esmini" / "curves.xodr"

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


@dataclass(frozen=True)
class Regime:
    """One cell of the design: a base road, the overrides that move it, and why."""

    key: str
    road: str  # "straight" | "circle" | "path" | "curves"
    noise: str  # "paper" | "measurement"
    what: str
    why: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    samples: int = 32


def _circle(radius: float) -> dict[str, Any]:
    return {"road.radius": radius, "road.center_y": radius}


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
)  # fmt: skip
"""The designed cells (module docstring)."""

QUICK = ("circle", "tight", "s-curve", "circle-ukf")
"""The cells of ``--quick``."""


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
    return parse_config(
        {
            "road": {"type": "opendrive", "file": str(CURVES_FILE), "road_id": "1",
                     "lane_id": -1, "s_start": 330.0},
            "vehicle": {"wheelbase": 2.7, "speed": 5.0, "model": "exact"},
            "controller": {"type": "pp", "lookahead_gain": 1.0, "min_lookahead": 3.0},
            "uncertainty": {"vehicle": {"sigma_x": 0.0, "sigma_y": 0.1, "sigma_yaw_deg": 10.0}},
            "noise": {"enabled": True, "lateral_limit": 0.5},
            "simulation": {"dt": 0.1, "steps": steps, "runs": runs, "seed": seed,
                           "start_lateral": 0.5, "start_heading_deg": 0.0},
        }
    )  # fmt: skip


def regime_config(regime: Regime, *, runs: int, steps: int, seed: int) -> ExperimentConfig:
    """The base experiment of a cell (the controller type is set by each spec)."""
    if regime.road in ("straight", "circle"):
        base = paper_config(regime.road, "pp_with_noise", steps=steps, runs=runs, seed=seed)
    elif regime.road == "path":
        base = _path_config(runs, steps, seed)
    elif regime.road == "curves":
        base = _curves_config(runs, steps, seed)
    else:
        raise ValueError(f"Regime.road must be straight, circle, path or curves: {regime.road!r}")
    overrides = dict(regime.overrides)
    if regime.noise == "measurement":
        overrides.update(_MEASUREMENT)
    return apply_overrides(base, overrides) if overrides else base


def _specs(regime: Regime) -> list[str]:
    return [
        f"mc-pp:controller.samples={regime.samples}" if s == "mc-pp" else s for s, _ in CONTROLLERS
    ]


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


def run_cell(regime: Regime, *, runs: int, steps: int, seed: int) -> CellResult:
    """Simulate every controller of ``regime`` on common random numbers (metrics only)."""
    t0 = time.perf_counter()
    base = regime_config(regime, runs=runs, steps=steps, seed=seed)
    out: dict[str, RunMetrics] = {}
    for (_, name), spec in zip(CONTROLLERS, parse_specs(base, _specs(regime), runs=runs),
                               strict=True):  # fmt: skip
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
        for _, name in CONTROLLERS[1:]:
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
    from utpp.controllers.compiled import controller_vector, steer_batch
    from utpp.kernels import road as kr
    from utpp.roads.table import build_table

    far = next(r for r in REGIMES if r.key == "far")
    cases = [
        ("paper circle", regime_config(REGIMES[1], runs=runs, steps=150, seed=seed)),
        ("circle, far (fallback)", regime_config(far, runs=runs, steps=150, seed=seed)),
        ("S-curve path", _path_config(runs, 400, seed)),
        ("curves.xodr to its end", apply_overrides(
            _curves_config(runs, 400, seed), {"road.s_start": 1080.0})),
    ]  # fmt: skip
    if quick:
        cases = cases[:3:2]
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
        d = exp.controller.pursuit.lookahead_distance(speed)
        joints = _curvature_jumps(table)
        classes = []
        for (x, y, yaw), s0 in zip(poses, stations, strict=True):
            tx, ty, fbm, model = kr.local_model(table, x, y, yaw, d, s0)
            if fbm:
                classes.append("fallback branch")
                continue
            if table.kind == kr.CURVE:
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
        for c in ("elsewhere", "near tangency", "joint", "road end", "fallback branch"):
            sel = cls == c
            if not np.any(sel):
                continue
            g = gap[sel]
            rows.append({"case": name, "where": c, "poses": int(sel.sum()),
                         "median_deg": float(np.median(g)), "p99_deg": float(np.quantile(g, 0.99)),
                         "max_deg": float(np.max(g))})  # fmt: skip
    return rows


TANGENCY_GAPS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5)
"""``d - e`` [m] of the tangency probe (:func:`tangency_probe`)."""


def tangency_probe() -> list[dict[str, float]]:
    """UTPP (alpha = 0.001) and its second-order limit as the look-ahead circle nears
    tangency: on the paper's straight road, heading along it, at offset ``e = d - gap`` from
    it (d = 1 m, the paper's sigma). The exact Hessian grows like ``(d^2 - e^2)^(-3/2)``;
    the sigma points (``+-sqrt(3) 0.001 sigma_y = +-1.7e-4 m`` in y) cross tangency once the
    gap is smaller, and fall back there."""
    from utpp import PoseCovariance, PurePursuit, SigmaPoints, UnscentedPurePursuit
    from utpp.roads import Line

    road = Line(0.0, 0.0, 0.0)
    cov = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
    pursuit = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
    ut = UnscentedPurePursuit(pursuit, cov, SigmaPoints(1e-3))
    so = UnscentedPurePursuit(pursuit, cov, SigmaPoints(1e-3), "second_order")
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
    from utpp.kernels import road as kr

    if table.kind != kr.CURVE:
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


def _frontier(road: str, folder: Path, *, runs: int, seed: int) -> Any:
    from utpp.frontier import frontier_table, write_frontier
    from utpp.sweep import TABLE, parse_params, plan_sweep, read_table, run_sweep

    base = paper_config(road, "utpp_with_noise", steps=STEPS, runs=runs, seed=seed)
    plan = plan_sweep(base, parse_params([FRONTIER_GAINS]), "pp,utpp", runs=runs)
    run_sweep(plan, folder, workers=1, progress=False)
    _, checks = write_frontier(folder, plan, "rms_lateral", "rms_steer_rate")
    table = frontier_table(
        read_table(folder / TABLE), list(plan.keys), list(plan.labels), "rms_lateral",
        "rms_steer_rate",
    )  # fmt: skip
    return table, checks[0]


# --- the document ---------------------------------------------------------------------------

STEPS = 150
"""Steps per run (15 s at dt = 0.1 s: the start transient of about 5 s and 10 s on track)."""


def _sig(x: float) -> str:
    """Signed, 3 significant digits (at least 2 decimals for values above 1)."""
    return f"{x:+.2f}" if abs(x) >= 1.0 else f"{x:+.3g}"


def _mm(x: float) -> str:
    return _sig(1000.0 * x)


def _ci_mm(ci: Interval) -> str:
    return f"{_mm(float(ci.mean))} [{_mm(float(ci.low))}, {_mm(float(ci.high))}]"


def _deg(x: float) -> str:
    return _sig(math.degrees(x))


def _ci_deg(ci: Interval) -> str:
    return f"{_deg(float(ci.mean))} [{_deg(float(ci.low))}, {_deg(float(ci.high))}]"


def _short_answer(lat: list[Judged], rate: list[Judged], cells: Sequence[CellResult],
                  frontier: Mapping[str, Any]) -> list[str]:  # fmt: skip
    wins = [j for j in lat if j.verdict == "smaller"]
    losses = [j for j in lat if j.verdict == "larger"]
    aware = {"UTPP alpha 0.001", "UTPP alpha 1", "UTPP second order", "MC-PP", "CI-PP"}
    aware_wins = [j for j in wins if j.controller in aware]
    n = len(cells)
    lines = ["## Short answer", ""]
    if aware_wins:
        where: dict[str, list[Judged]] = {}
        for j in aware_wins:
            where.setdefault(j.cell, []).append(j)
        parts = []
        for cell, js in where.items():
            best = min(js, key=lambda j: float(j.holm.mean))
            parts.append(
                f"`{cell}` ({best.controller}: {_mm(float(best.holm.mean))} mm, "
                f"{100.0 * float(best.holm.mean) / best.reference:+.1f}% of PP's "
                f"{1000.0 * best.reference:.1f} mm)"
            )
        lines.append(
            f"Using the pose uncertainty lowers the RMS lateral offset significantly (Holm, "
            f"family-wise 5% over {len(lat)} comparisons) in {len(where)} of {n} regimes: "
            + "; ".join(parts)
            + "."
        )
    else:
        lines.append(
            f"In none of the {n} regimes does a controller that uses the pose uncertainty "
            f"have a significantly smaller RMS lateral offset than PP (Holm, family-wise 5% "
            f"over {len(lat)} comparisons)."
        )
    others = [j for j in wins if j.controller not in aware]
    if others:
        cells_o = sorted({j.cell for j in others})
        lines.append(
            "A controller that ignores the uncertainty beats PP in "
            + ", ".join(f"`{c}`" for c in cells_o)
            + " ("
            + "; ".join(
                f"{j.controller} in `{j.cell}`: {_mm(float(j.holm.mean))} mm" for j in others
            )
            + ")."
        )
    ut_loss = [j for j in losses if j.controller == "UTPP alpha 0.001"]
    ut_win = [j for j in wins if j.controller == "UTPP alpha 0.001"]
    lines.append(
        f"UTPP at the paper's alpha = 0.001 is significantly worse than PP in "
        f"{len(ut_loss)} regimes and better in {len(ut_win)}"
        + (f" ({', '.join('`' + j.cell + '`' for j in ut_win)})" if ut_win else "")
        + "; its steering rate is lower in "
        f"{sum(1 for j in rate if j.controller == 'UTPP alpha 0.001' and j.verdict == 'smaller')}"
        f" of {n}."
    )
    gap = max(
        abs(float(np.mean(c.metrics["UTPP alpha 0.001"].rms_lateral))
            - float(np.mean(c.metrics["UTPP second order"].rms_lateral)))
        for c in cells
    )  # fmt: skip
    lines.append(
        'The second-order limit `[ut] method = "second_order"` and UTPP at alpha = 0.001 '
        f"have mean RMS lateral offsets within {1000.0 * gap:.2g} mm of each other in every "
        "regime: on these roads the paper's alpha is its second-order limit, and its "
        "numerical hazard sits next to the look-ahead fallback switch (below)."
    )
    for road, (_, check) in frontier.items():
        if check.lateral is None:
            lines.append(f"On the paper's {road} PP's swept steering rates do not reach UTPP's.")
            continue
        lines.append(
            f"Is UTPP just a smoother PP? On the paper's {road}, PP at K_d = "
            f"{check.pp_gain:.3f} s has UTPP's steering rate (paired difference "
            f"{_ci_deg(check.rate)} deg/s); there UTPP's RMS lateral offset minus PP's is "
            f"{_ci_mm(check.lateral)} mm: {_check_words(check)}."
        )
    lines.append("")
    return lines


def _check_words(check: Any) -> str:
    if check.lateral.high < 0:
        return "UTPP lies below PP's front, so it buys something a longer look-ahead does not"
    if check.lateral.low > 0:
        return "UTPP lies above PP's front: a longer look-ahead buys the same smoothness for less"
    return "UTPP lies on PP's front: it buys nothing a longer look-ahead does not"


def _samples_text(cells: Sequence[CellResult]) -> str:
    """``"32 samples in `a`, `b`; 16 samples in `c`"``: MC-PP's sample counts by cell."""
    parts = []
    for k in sorted({c.regime.samples for c in cells}, reverse=True):
        keys = ", ".join(f"`{c.regime.key}`" for c in cells if c.regime.samples == k)
        parts.append(f"{k} samples in {keys}")
    return "; ".join(parts)


def _table(head: list[str], body: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in body]
    return out


def _document(
    cells: Sequence[CellResult],
    lat: list[Judged],
    rate: list[Judged],
    frontier: Mapping[str, Any],
    parts: list[dict[str, Any]],
    probe: list[dict[str, float]],
    *,
    runs: int,
    seed: int,
    seconds: float,
    quick: bool,
) -> str:
    by_lat = {(j.cell, j.controller): j for j in lat}
    by_rate = {(j.cell, j.controller): j for j in rate}
    names = [n for _, n in CONTROLLERS]
    lines = ["# Where does uncertainty-aware steering pay?", ""]
    if quick:
        lines += ["**Quick mode** (`--quick`): a few cells and runs, for tests; not the study.", ""]
    lines += _short_answer(lat, rate, cells, frontier)
    lines += [
        "## Design",
        "",
        f"{len(cells)} cells, each one regime where the UT correction "
        "`1/2 sum Sigma_ij d2delta/dx_i dx_j` should matter, reached from the paper's anchors "
        "(straight road, circle of R = 5 m, d_l = K_d v = 1 m, sigma = (0, 0.1 m, 10 deg), "
        "the paper's noise) by moving one or two factors (see `utpp.regimes` for the "
        "reasons: a full factorial over the eight factors would be 256 cells). "
        f"Every cell: {runs} runs of {STEPS} steps (dt = 0.1 s) per controller, seed {seed}, "
        "all controllers on common random numbers (run k of every controller draws the same "
        "noise). Controllers: "
        + ", ".join(f"`{s}` ({n})" for s, n in CONTROLLERS)
        + "; MC-PP with "
        + _samples_text(cells)
        + " (a cheap MC-PP: its own sampling noise is part of its result). The UKF's "
        "covariance grows between measurements in `sparse-ukf` (corrected every 10th period).",
        "",
    ]
    lines += _table(
        ["cell", "noise", "what", "why"],
        [[f"`{c.regime.key}`", "paper (eq. 46)" if c.regime.noise == "paper"
          else "measurement + UKF", c.regime.what, c.regime.why] for c in cells],
    )  # fmt: skip
    lines += [
        "",
        "**Statistics.** For each cell and controller the paired difference against PP of the "
        "per-run RMS lateral offset (and, separately, of the RMS steering rate). Multiple "
        f"comparisons: Holm's step-down procedure at family-wise level {ALPHA} over all "
        f"{len(lat)} lateral-offset differences (and over the {len(rate)} steering-rate "
        "differences), applied to intervals: the difference with the i-th smallest p-value "
        "(i from 0) is shown with its paired t-interval at level 1 - 0.05/(m - i), and the "
        "verdict is read from that interval: *smaller* or *larger* when it excludes 0, "
        "*not distinguishable* from the first interval in p-value order that contains 0 on.",
        "",
        "## Per regime: the best controller",
        "",
    ]
    body = []
    for c in cells:
        means = {n: float(np.mean(c.metrics[n].rms_lateral)) for n in names}
        best = min(means, key=means.__getitem__)
        if best == "PP":
            second = min((n for n in names if n != "PP"), key=means.__getitem__)
            j = by_lat[(c.regime.key, second)]
            what = f"PP; next {second}: {_ci_mm(j.holm)} mm, {j.verdict}"
        else:
            j = by_lat[(c.regime.key, best)]
            what = f"{best}: {_ci_mm(j.holm)} mm vs PP, {j.verdict}"
        u = by_lat[(c.regime.key, "UTPP alpha 0.001")]
        ur = by_rate[(c.regime.key, "UTPP alpha 0.001")]
        body.append([
            f"`{c.regime.key}`", f"{1000.0 * means['PP']:.1f}", what,
            f"{_ci_mm(u.holm)}, {u.verdict}", f"{_ci_deg(ur.holm)}, {ur.verdict}",
        ])  # fmt: skip
    lines += _table(
        ["cell", "PP RMS lateral [mm]", "smallest mean RMS lateral (difference vs PP [mm], "
         "Holm interval)", "UTPP (alpha 0.001) - PP, RMS lateral [mm]",
         "UTPP (alpha 0.001) - PP, RMS steering rate [deg/s]"],
        body,
    )  # fmt: skip
    lines += ["", "## Every controller, every cell", ""]
    lines.append(
        "RMS lateral offset: mean [mm], and the difference against PP [mm] with its Holm-level "
        "interval and verdict; the RMS steering rate's difference [deg/s] likewise; mean "
        "look-ahead fallback steps per run."
    )
    lines.append("")
    for c in cells:
        lines += [f"### `{c.regime.key}`: {c.regime.what}", ""]
        body = []
        for n in names:
            m = c.metrics[n]
            fb = f"{float(np.mean(m.fallback_count)):.2f}"
            if n == "PP":
                pp_rate = math.degrees(float(np.mean(m.rms_steer_rate)))
                pp_lat = 1000.0 * float(np.mean(m.rms_lateral))
                body.append([n, f"{pp_lat:.2f}", "", "", f"{pp_rate:.2f}", "", fb])
                continue
            jl, jr = by_lat[(c.regime.key, n)], by_rate[(c.regime.key, n)]
            body.append([n, f"{1000.0 * jl.mean:.2f}", f"{_ci_mm(jl.holm)} ({jl.level:.5f})",
                         jl.verdict, f"{math.degrees(jr.mean):.2f}",
                         f"{_ci_deg(jr.holm)}, {jr.verdict}", fb])  # fmt: skip
        lines += _table(
            ["controller", "RMS lateral [mm]", "- PP [mm] (Holm level)", "verdict",
             "RMS steering rate [deg/s]", "- PP [deg/s], verdict", "fallback steps"],
            body,
        )  # fmt: skip
        lines += ["", f"({c.seconds:.0f} s)", ""]
    lines += ["## Is UTPP just a smoother PP?", ""]
    lines.append(
        "PP and UTPP (alpha = 0.001) over the look-ahead gain "
        f"`{FRONTIER_GAINS.split('=')[1]}` s on the paper's roads and noise, {runs} runs per "
        "cell (`utpp sweep ... --frontier rms_lateral,rms_steer_rate`; files under "
        "`regimes/frontier-*`). The physics check: PP's mean steering rate "
        "falls strictly with its look-ahead gain ("
        + ", ".join(
            f"{road}: {'yes' if ch.pp_rate_falls else 'NO'}" for road, (_, ch) in frontier.items()
        )
        + "). The matched-gain check: PP at the gain K* whose steering rate equals UTPP's at "
        "K_d = 1 s (interpolated, then refined on paired runs until the paired rate "
        "difference's 95% interval contains 0), and there the paired difference of the RMS "
        "lateral offset, UTPP - PP(K*)."
    )
    lines.append("")
    body = []
    for road, (_, ch) in frontier.items():
        if ch.lateral is None:
            body.append([road, "-", "-", "-", ch.verdict])
            continue
        body.append([road, f"{ch.pp_gain:.3f}", _ci_deg(ch.rate), _ci_mm(ch.lateral),
                     _check_words(ch)])  # fmt: skip
    lines += _table(["road", "K* [s]", "UTPP - PP(K*), steering rate [deg/s]",
                     "UTPP - PP(K*), RMS lateral [mm]", "reading"], body)  # fmt: skip
    lines.append("")
    for road, (table, _) in frontier.items():
        lines += [f"{road}: points (mean RMS lateral [mm], mean RMS steering rate [deg/s]); "
                  "`*` dominated by another point of either controller.", ""]  # fmt: skip
        rows = []
        for i in range(len(table["controller"])):
            rows.append([
                table["controller"][i], table["controller.lookahead_gain"][i],
                f"{1000.0 * table['rms_lateral_mean'][i]:.2f}",
                f"{math.degrees(table['rms_steer_rate_mean'][i]):.2f}",
                "*" if table["dominated"][i] == "yes" else "",
            ])  # fmt: skip
        lines += _table(["controller", "K_d [s]", "RMS lateral [mm]", "RMS steering rate [deg/s]",
                         "dominated"], rows)  # fmt: skip
        lines.append("")
    tangent = [r for r in parts if r["where"] == "near tangency"]
    near = (
        (sum(r["poses"] for r in tangent), max(r["max_deg"] for r in tangent)) if tangent else None
    )
    lines += ["## Second order against UTPP at alpha = 0.001: where they part", ""]
    lines.append(
        '`[ut] method = "second_order"` computes UTPP\'s alpha -> 0 limit '
        "`delta + 1/2 tr(Sigma H)` with the exact Hessian (implicit differentiation of the "
        "look-ahead intersection, or of the foot point on the fallback branch, on the mean "
        "pose's local road model). Along UTPP's own closed-loop paths (the paper's noise), "
        "both laws evaluated at every visited pose; the absolute difference [deg] by where the "
        "mean pose's target lies: the fallback branch; within 1 cm of a curvature jump of the "
        "road (a joint) or of an open road's end; near tangency of the look-ahead circle "
        "(the target within 10 deg of the road normal: next to the fallback switch, where the "
        "Hessian grows without bound); elsewhere."
    )
    lines.append("")
    lines += _table(
        ["road", "where", "poses", "median [deg]", "99th percentile [deg]", "max [deg]"],
        [[r["case"], r["where"], str(r["poses"]), f"{r['median_deg']:.2e}",
          f"{r['p99_deg']:.2e}", f"{r['max_deg']:.2e}"] for r in parts],
    )  # fmt: skip
    lines += [
        "",
        "Next to the fallback switch the two part. On the paper's straight road, heading "
        "along it, d = 1 m, the paper's sigma, at lateral offset e = d - gap (`utpp.regimes."
        "tangency_probe`): once the gap is smaller than the sigma points' spread in y "
        "(sqrt(3) 0.001 sigma_y = 1.7e-4 m), one sigma point has no intersection and falls "
        "back to the nearest road point; the steering is continuous there but has a kink, and "
        "the weights of about 1.7e5 turn the kink into a command at the +-89 degree guard, "
        "while the second-order limit differentiates the mean pose's own branch and stays "
        "next to PP. That holds in this probe because, heading along the road, the terms of "
        "the Hessian that diverge at tangency (like 1/D^3, D = q.c' -> 0) meet the zero "
        "covariance between y and yaw. With a heading error they do not vanish, so near "
        "tangency neither law is reliable"
        + (
            f": along the closed-loop paths above, the {near[0]} 'near tangency' poses differ "
            f"by up to {near[1]:.0f} degrees (the two at the guard, on opposite sides, when "
            "that is near 178)."
            if near is not None
            else "."
        ),
        "",
    ]
    lines += _table(
        ["gap [m]", "PP [deg]", "UTPP alpha 0.001 [deg]", "second order [deg]",
         "difference [deg]"],
        [[f"{r['gap_m']:.0e}", f"{r['pp_deg']:.4f}", f"{r['utpp_deg']:.4f}",
          f"{r['second_order_deg']:.4f}", f"{r['difference_deg']:.3g}"] for r in probe],
    )  # fmt: skip
    lines += [
        "",
        "## Reproduce",
        "",
        "```sh",
        "utpp study --regimes --out docs" + (" --quick" if quick else ""),
        "```",
        "",
        f"utpp {__version__}; {seconds / 60.0:.1f} min on this machine (2 cores); per-cell "
        "tables with every metric in `regimes/cells.csv`.",
        "",
    ]
    return "\n".join(lines)


def _cells_table(lat: list[Judged], rate: list[Judged]) -> dict[str, np.ndarray]:
    rows = lat + rate
    return {
        "cell": np.asarray([j.cell for j in rows], dtype=str),
        "controller": np.asarray([j.controller for j in rows], dtype=str),
        "metric": np.asarray([j.metric for j in rows], dtype=str),
        "mean": np.asarray([j.mean for j in rows]),
        "pp_mean": np.asarray([j.reference for j in rows]),
        "difference": np.asarray([float(j.plain.mean) for j in rows]),
        "low95": np.asarray([float(j.plain.low) for j in rows]),
        "high95": np.asarray([float(j.plain.high) for j in rows]),
        "holm_level": np.asarray([j.level for j in rows]),
        "holm_low": np.asarray([float(j.holm.low) for j in rows]),
        "holm_high": np.asarray([float(j.holm.high) for j in rows]),
        "verdict": np.asarray([j.verdict for j in rows], dtype=str),
    }


def run_regimes(
    out_dir: str | Path,
    *,
    runs: int | None = None,
    seed: int = 0,
    quick: bool = False,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Run the regime search and write ``out_dir/regimes.md`` (module docstring).

    Parameters
    ----------
    out_dir : path
    runs : int, optional
        Runs per controller and cell (default 10000; ``quick``: 200).
    seed : int
    quick : bool
        Only the cells :data:`QUICK`, one frontier, a short parting analysis.
    log : callable, optional
        Receives one progress line per cell (default: stderr).
    """
    import sys

    say = log if log is not None else (lambda s: print(s, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    runs = (200 if quick else 10_000) if runs is None else int(runs)
    out = Path(out_dir)
    folder = out / "regimes"
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    regimes = [r for r in REGIMES if r.key in QUICK] if quick else list(REGIMES)
    cells = []
    for r in regimes:
        cells.append(run_cell(r, runs=runs, steps=STEPS, seed=seed))
        say(f"regimes: {r.key} done in {cells[-1].seconds:.1f} s")
    lat = judge(cells, "rms_lateral")
    rate = judge(cells, "rms_steer_rate")
    frontier = {}
    for road in ("circle",) if quick else ("circle", "straight"):
        frontier[road] = _frontier(road, folder / f"frontier-{road}", runs=runs, seed=seed)
        say(f"regimes: frontier on the {road} done")
    parts = parting(runs=10 if quick else 40, seed=seed, quick=quick)
    path = folder / "cells.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, _cells_table(lat, rate))
    path = folder / "parting.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, {k: np.asarray([p[k] for p in parts]) for k in parts[0]})
    probe = tangency_probe()
    path = folder / "tangency.csv"
    with atomic_file(path, out=folder) as tmp:
        write_table(tmp, {k: np.asarray([p[k] for p in probe]) for k in probe[0]})
    text = _document(cells, lat, rate, frontier, parts, probe, runs=runs, seed=seed,
                     seconds=time.perf_counter() - t0, quick=quick)  # fmt: skip
    target = out / "regimes.md"
    with atomic_file(target, out=out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target
