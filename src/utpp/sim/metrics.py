"""Per-run path-tracking metrics, vectorized over a leading run axis.

The functions here are pure and know nothing about roads: the caller supplies,
for every Monte Carlo run and every sample time :math:`t_k = k\\,\\Delta t`
(:math:`k = 0, \\dots, n-1`),

* the signed lateral offset :math:`e_k` [m] of the true pose from the road
  (left positive),
* the heading error :math:`\\psi_k` [rad] (vehicle yaw minus road heading; it
  may be unwrapped, it is wrapped to :math:`[-\\pi, \\pi)` here by
  :func:`utpp.frames.wrap_angle`),
* the applied steering angle :math:`\\delta_k` [rad].

The formulas are computed once, in compiled code
(:func:`utpp.kernels.metrics.run_metrics_into`): :func:`run_metrics` calls it on arrays of
shape ``(runs, n)``, and the closed loop (:func:`utpp.sim.simulate`) calls it on each run as the
run finishes, so metrics-only simulations need no trajectory memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError
from utpp.kernels.metrics import N_METRICS, run_metrics_into

__all__ = [
    "LANE_HALF_WIDTH",
    "METRIC_DISPLAY",
    "METRIC_NAMES",
    "METRIC_UNITS",
    "SETTLE_BAND",
    "RunMetrics",
    "metrics_from_columns",
    "run_metrics",
]

#: Names of the per-run scalar metrics, in column order (see :meth:`RunMetrics.as_columns`).
SETTLE_BAND = 0.1
"""[m]: a run has settled from the first step after which ``|e| <`` this band for good."""
LANE_HALF_WIDTH = 1.75
"""[m]: half the width of the lane of the time-outside-lane metric (a 3.5 m lane)."""

METRIC_NAMES: tuple[str, ...] = (
    "rms_lateral",
    "max_lateral",
    "p95_lateral",
    "mean_heading_error",
    "max_heading_error",
    "rms_steer",
    "rms_steer_rate",
    "settling_time",
    "settled",
    "time_outside_lane",
    "fallback_count",
)

#: Unit of every entry of :data:`METRIC_NAMES` (``"-"`` = dimensionless).
METRIC_UNITS: dict[str, str] = {
    "rms_lateral": "m",
    "max_lateral": "m",
    "p95_lateral": "m",
    "mean_heading_error": "rad",
    "max_heading_error": "rad",
    "rms_steer": "rad",
    "rms_steer_rate": "rad/s",
    "settling_time": "s",
    "settled": "-",
    "time_outside_lane": "-",
    "fallback_count": "-",
}

_DEG = 180.0 / np.pi

#: How tables and the report show each entry of :data:`METRIC_NAMES`: ``(label, unit, factor
#: from the stored unit of :data:`METRIC_UNITS`, decimals)``, e.g. rad -> deg; ``settled`` is
#: shown as the fraction of runs that settled.
METRIC_DISPLAY: dict[str, tuple[str, str, float, int]] = {
    "rms_lateral": ("RMS lateral offset", "m", 1.0, 4),
    "max_lateral": ("max abs lateral offset", "m", 1.0, 4),
    "p95_lateral": ("95th percentile abs lateral offset", "m", 1.0, 4),
    "mean_heading_error": ("mean abs heading error", "deg", _DEG, 3),
    "max_heading_error": ("max abs heading error", "deg", _DEG, 2),
    "rms_steer": ("RMS steering angle", "deg", _DEG, 3),
    "rms_steer_rate": ("RMS steering rate", "deg/s", _DEG, 2),
    "settling_time": ("settling time (censored)", "s", 1.0, 2),
    "settled": ("settled fraction", "-", 1.0, 3),
    "time_outside_lane": ("fraction of time outside lane", "-", 1.0, 4),
    "fallback_count": ("look-ahead fallback steps", "steps", 1.0, 2),
}
assert set(METRIC_DISPLAY) == set(METRIC_NAMES) == set(METRIC_UNITS)
assert all(
    (METRIC_DISPLAY[n][1] in ("deg", "deg/s")) == METRIC_UNITS[n].startswith("rad")
    for n in METRIC_NAMES
)

# --------------------------------------------------------------------------- helpers


def _check_positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a finite number > 0; got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise ParameterError(f"{name} must be a finite number > 0; got {value!r}")
    return v


def _check_finite(name: str, arr: NDArray[np.float64]) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ParameterError(
            f"{name} (shape {arr.shape}) contains {int(bad.sum())} NaN or inf value(s); "
            "expected finite values only"
        )


def _as_float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} must be a real numeric array; got {value!r} ({exc})"
        ) from None


def _check_fallback(fallback: ArrayLike | None, runs: int) -> NDArray[np.int64]:
    if fallback is None:
        return np.zeros(runs, dtype=np.int64)
    arr = np.asarray(fallback)
    if arr.shape != (runs,):
        raise ParameterError(
            f"fallback has shape {arr.shape}; expected ({runs},), one count per run"
        )
    is_int = np.issubdtype(arr.dtype, np.integer)
    if not (is_int or np.issubdtype(arr.dtype, np.floating)):
        raise ParameterError(
            f"fallback must hold non-negative integer counts; got dtype {arr.dtype}"
        )
    if not is_int and (not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr))):
        raise ParameterError("fallback must hold non-negative integer counts; got non-integers")
    if np.any(arr < 0):
        raise ParameterError(f"fallback must hold non-negative integer counts; got min {arr.min()}")
    return arr.astype(np.int64)


def _readonly(arr: ArrayLike, dtype: type) -> NDArray:
    out: NDArray = np.array(arr, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


# --------------------------------------------------------------------------- result type


@dataclass(frozen=True, eq=False)
class RunMetrics:
    """Tracking metrics of a batch of runs, one value per run.

    Every array attribute has shape ``(runs,)`` and is read-only. With
    :math:`e_k` the lateral offset [m], :math:`\\psi_k` the heading error
    wrapped to :math:`[-\\pi, \\pi)` (:func:`utpp.frames.wrap_angle`) [rad],
    :math:`\\delta_k` the steering angle [rad], :math:`k = 0, \\dots, n-1` and
    :math:`t_k = k\\,\\Delta t`:

    Attributes
    ----------
    rms_lateral : ndarray of float, [m]
        :math:`\\sqrt{\\tfrac1n \\sum_k e_k^2}`.
    max_lateral : ndarray of float, [m]
        :math:`\\max_k |e_k|`.
    p95_lateral : ndarray of float, [m]
        95th percentile of :math:`|e_k|` with numpy's default ``"linear"``
        method: with :math:`x_{(0)} \\le \\dots \\le x_{(n-1)}` the sorted
        :math:`|e_k|`, :math:`q = 0.95\\,(n-1)`, :math:`i = \\lfloor q \\rfloor`,
        :math:`f = q - i`, it is :math:`x_{(i)} + f\\,(x_{(i+1)} - x_{(i)})`.
    mean_heading_error : ndarray of float, [rad]
        :math:`\\tfrac1n \\sum_k |\\psi_k|`.
    max_heading_error : ndarray of float, [rad]
        :math:`\\max_k |\\psi_k|`.
    rms_steer : ndarray of float, [rad]
        :math:`\\sqrt{\\tfrac1n \\sum_k \\delta_k^2}`.
    rms_steer_rate : ndarray of float, [rad/s]
        :math:`\\sqrt{\\tfrac1{n-1} \\sum_{k=1}^{n-1}
        ((\\delta_k - \\delta_{k-1})/\\Delta t)^2}`.
    settling_time : ndarray of float, [s]
        For settled runs, the first :math:`t_k` such that
        :math:`|e_j| <` ``settle_band`` for every :math:`j \\ge k` (0 if the run
        starts and stays inside the band). For runs that never settle (the last
        sample is outside the band) it is the total duration
        :math:`(n-1)\\,\\Delta t`, so that the array is always finite and can be
        averaged; it is then a lower bound ("censored" value). Use ``settled``
        to tell the two cases apart. A settled run always has
        ``settling_time <= (n-2) * dt``.
    settled : ndarray of bool
        ``True`` where :math:`|e_{n-1}| <` ``settle_band``.
    time_outside_lane : ndarray of float, [-]
        Fraction of samples with :math:`|e_k| >` ``lane_half_width``:
        :math:`\\tfrac1n\\,\\#\\{k : |e_k| > w\\}`.
    fallback_count : ndarray of int64, [-]
        Number of look-ahead fallbacks of each run (supplied by the caller).
    dt : float, [s]
        Sample period used.
    n_samples : int
        Number of samples :math:`n` per run.
    settle_band : float, [m]
        Settling band used.
    lane_half_width : float, [m]
        Lane half width used.
    """

    rms_lateral: NDArray[np.float64]
    max_lateral: NDArray[np.float64]
    p95_lateral: NDArray[np.float64]
    mean_heading_error: NDArray[np.float64]
    max_heading_error: NDArray[np.float64]
    rms_steer: NDArray[np.float64]
    rms_steer_rate: NDArray[np.float64]
    settling_time: NDArray[np.float64]
    settled: NDArray[np.bool_]
    time_outside_lane: NDArray[np.float64]
    fallback_count: NDArray[np.int64]
    dt: float = field(kw_only=True)
    n_samples: int = field(kw_only=True)
    settle_band: float = field(kw_only=True)
    lane_half_width: float = field(kw_only=True)

    def __post_init__(self) -> None:
        runs = np.shape(self.rms_lateral)
        if len(runs) != 1:
            raise ParameterError(f"rms_lateral must be 1-D (one value per run); got shape {runs}")
        for name in METRIC_NAMES:
            dtype: type = np.float64
            if name == "settled":
                dtype = np.bool_
            elif name == "fallback_count":
                dtype = np.int64
            arr = _readonly(getattr(self, name), dtype)
            if arr.shape != runs:
                raise ParameterError(
                    f"{name} has shape {arr.shape}; expected {runs} like rms_lateral"
                )
            object.__setattr__(self, name, arr)

    @property
    def runs(self) -> int:
        """Number of runs."""
        return int(self.rms_lateral.shape[0])

    @property
    def settled_fraction(self) -> float:
        """Fraction of runs that settled, in [0, 1] (see :func:`utpp.study.stats.proportion_ci`)."""
        return float(np.mean(self.settled))

    def as_columns(self) -> dict[str, np.ndarray]:
        """Per-run metrics as ordered columns for CSV writing.

        Returns
        -------
        dict of str to ndarray
            Keys are exactly :data:`METRIC_NAMES`, in that order; ``settled`` is
            converted to ``int64`` (0/1), ``fallback_count`` is ``int64``, the
            rest are ``float64``. No run-index column is included.
        """
        cols: dict[str, np.ndarray] = {}
        for name in METRIC_NAMES:
            arr = getattr(self, name)
            cols[name] = arr.astype(np.int64) if name == "settled" else arr.copy()
        return cols


# --------------------------------------------------------------------------- batch form


def run_metrics(
    lateral: ArrayLike,
    heading_error: ArrayLike,
    steer: ArrayLike,
    dt: float,
    *,
    fallback: ArrayLike | None = None,
    settle_band: float = SETTLE_BAND,
    lane_half_width: float = LANE_HALF_WIDTH,
    rows: ArrayLike | None = None,
) -> RunMetrics:
    """Compute per-run tracking metrics from sampled trajectories.

    Parameters
    ----------
    lateral : array_like, shape (runs, n)
        Signed lateral offset :math:`e_k` [m] of the true pose from the road
        (left positive) at :math:`t_k = k\\,\\Delta t`.
    heading_error : array_like, shape (runs, n)
        Vehicle yaw minus road heading [rad]; may be unwrapped, it is wrapped
        to :math:`[-\\pi, \\pi)` (:func:`utpp.frames.wrap_angle`) before taking magnitudes.
    steer : array_like, shape (runs, n)
        Steering angle :math:`\\delta_k` [rad] applied at each sample.
    dt : float
        Sample period :math:`\\Delta t` [s], > 0.
    fallback : array_like of int, shape (runs,), optional
        Number of look-ahead fallbacks per run; zeros if omitted.
    settle_band : float, default 0.1
        Settling band [m], > 0. A sample is inside the band if
        :math:`|e_k| <` ``settle_band`` (strict).
    lane_half_width : float, default 1.75
        Lane half width [m], > 0. A sample is outside the lane if
        :math:`|e_k| >` ``lane_half_width`` (strict).
    rows : array_like of int, shape (runs,), optional
        Valid samples of each run (>= 2); later samples are ignored (they may be NaN, as
        after the end of a run on an open road). Default: all ``n``.

    Returns
    -------
    RunMetrics
        One value per run of each metric; the formulas are given in
        :class:`RunMetrics`.

    Raises
    ------
    ValueError
        If an array is not 2-D with ``n >= 2`` and ``runs >= 1``, shapes
        disagree, an input contains NaN/inf, ``dt``/``settle_band``/
        ``lane_half_width`` is not a finite positive number, or ``fallback``
        is not a non-negative integer array of shape ``(runs,)``.
    """
    e = _as_float_array("lateral", lateral)
    if e.ndim != 2:
        raise ParameterError(f"lateral must be a 2-D array of shape (runs, n); got shape {e.shape}")
    runs, n = e.shape
    if runs < 1 or n < 2:
        raise ParameterError(
            f"lateral has shape {e.shape}; expected (runs, n) with runs >= 1 and n >= 2 samples"
        )
    psi = _as_float_array("heading_error", heading_error)
    delta = _as_float_array("steer", steer)
    for name, arr in (("heading_error", psi), ("steer", delta)):
        if arr.shape != e.shape:
            raise ParameterError(
                f"{name} has shape {arr.shape}; expected {e.shape} to match lateral"
            )
    dt = _check_positive("dt", dt)
    settle_band = _check_positive("settle_band", settle_band)
    lane_half_width = _check_positive("lane_half_width", lane_half_width)
    if rows is None:
        lengths = np.full(runs, n, dtype=np.int64)
    else:
        lengths = np.asarray(rows)
        if lengths.shape != (runs,) or not np.issubdtype(lengths.dtype, np.integer):
            raise ParameterError(f"rows must be integers of shape ({runs},), got {lengths!r}")
        if np.any(lengths < 2) or np.any(lengths > n):
            raise ParameterError(f"rows must lie in [2, {n}], got {lengths.min()}..{lengths.max()}")
        lengths = lengths.astype(np.int64)
    valid = np.arange(n)[None, :] < lengths[:, None]
    for name, arr in (("lateral", e), ("heading_error", psi), ("steer", delta)):
        _check_finite(name, np.where(valid, arr, 0.0))
    fb = _check_fallback(fallback, runs)

    return _compiled_metrics(e, psi, delta, lengths, fb, dt, settle_band, lane_half_width)


def _compiled_metrics(
    e: NDArray[np.float64],
    psi: NDArray[np.float64],
    delta: NDArray[np.float64],
    lengths: NDArray[np.int64],
    fallback: NDArray[np.int64],
    dt: float,
    settle_band: float,
    lane_half_width: float,
) -> RunMetrics:
    out = np.empty((e.shape[0], N_METRICS))
    fb = np.zeros(e.shape)
    _metrics_rows(
        np.ascontiguousarray(e),
        np.ascontiguousarray(psi),
        np.ascontiguousarray(delta),
        fb,
        lengths,
        dt,
        settle_band,
        lane_half_width,
        out,
    )
    out[:, -1] = fallback
    return metrics_from_columns(out, lengths, dt, settle_band, lane_half_width)


@njit(cache=True, parallel=True)
def _metrics_rows(e, psi, delta, fb, lengths, dt, band, lane, out):  # pragma: no cover - compiled
    for i in prange(e.shape[0]):
        n = lengths[i]
        run_metrics_into(e[i, :n], psi[i, :n], delta[i, :n], fb[i, :n], dt, band, lane, out[i])


def metrics_from_columns(
    columns: NDArray[np.float64],
    lengths: NDArray[np.int64],
    dt: float,
    settle_band: float,
    lane_half_width: float,
) -> RunMetrics:
    """:class:`RunMetrics` from the ``(runs, N_METRICS)`` output of
    :func:`utpp.kernels.metrics.run_metrics_into` (``lengths``: rows of each run;
    ``n_samples`` is the longest)."""
    cols: dict[str, NDArray[Any]] = {name: columns[:, j] for j, name in enumerate(METRIC_NAMES)}
    cols["settled"] = cols["settled"] == 1.0
    cols["fallback_count"] = cols["fallback_count"].astype(np.int64)
    return RunMetrics(
        **cols,
        dt=float(dt),
        n_samples=int(np.max(lengths)),
        settle_band=float(settle_band),
        lane_half_width=float(lane_half_width),
    )
