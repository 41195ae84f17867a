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

Two equivalent entry points are provided:

* :func:`run_metrics` -- batch form on arrays of shape ``(runs, n)``;
* :class:`MetricsAccumulator` -- streaming form fed one time step at a time,
  using memory independent of the number of steps. It reproduces every metric
  of the batch form to rounding error, except the 95th percentile of the
  lateral offset, which cannot be streamed exactly and is estimated from a
  log-spaced histogram with a guaranteed error bound (see the class).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.frames import wrap_angle

__all__ = [
    "METRIC_NAMES",
    "METRIC_UNITS",
    "MetricsAccumulator",
    "RunMetrics",
    "run_metrics",
]

#: Names of the per-run scalar metrics, in column order (see :meth:`RunMetrics.as_columns`).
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

# --------------------------------------------------------------------------- helpers


def _check_positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return v


def _check_finite(name: str, arr: NDArray[np.float64]) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(
            f"{name} (shape {arr.shape}) contains {int(bad.sum())} NaN or inf value(s); "
            "expected finite values only"
        )


def _as_float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real numeric array; got {value!r} ({exc})") from None


def _check_fallback(fallback: ArrayLike | None, runs: int) -> NDArray[np.int64]:
    if fallback is None:
        return np.zeros(runs, dtype=np.int64)
    arr = np.asarray(fallback)
    if arr.shape != (runs,):
        raise ValueError(f"fallback has shape {arr.shape}; expected ({runs},), one count per run")
    is_int = np.issubdtype(arr.dtype, np.integer)
    if not (is_int or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"fallback must hold non-negative integer counts; got dtype {arr.dtype}")
    if not is_int and (not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr))):
        raise ValueError("fallback must hold non-negative integer counts; got non-integers")
    if np.any(arr < 0):
        raise ValueError(f"fallback must hold non-negative integer counts; got min {arr.min()}")
    return arr.astype(np.int64)


def _readonly(arr: ArrayLike, dtype: type) -> NDArray:
    out = np.array(arr, dtype=dtype, copy=True)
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
        (Approximate, with a stated bound, when produced by
        :class:`MetricsAccumulator`.)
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
            raise ValueError(f"rms_lateral must be 1-D (one value per run); got shape {runs}")
        for name in METRIC_NAMES:
            dtype: type = np.float64
            if name == "settled":
                dtype = np.bool_
            elif name == "fallback_count":
                dtype = np.int64
            arr = _readonly(getattr(self, name), dtype)
            if arr.shape != runs:
                raise ValueError(f"{name} has shape {arr.shape}; expected {runs} like rms_lateral")
            object.__setattr__(self, name, arr)

    @property
    def runs(self) -> int:
        """Number of runs."""
        return int(self.rms_lateral.shape[0])

    @property
    def settled_fraction(self) -> float:
        """Fraction of runs that settled, in [0, 1] (see :func:`utpp.stats.proportion_ci`)."""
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
    settle_band: float = 0.1,
    lane_half_width: float = 1.75,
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
        raise ValueError(f"lateral must be a 2-D array of shape (runs, n); got shape {e.shape}")
    runs, n = e.shape
    if runs < 1 or n < 2:
        raise ValueError(
            f"lateral has shape {e.shape}; expected (runs, n) with runs >= 1 and n >= 2 samples"
        )
    psi = _as_float_array("heading_error", heading_error)
    delta = _as_float_array("steer", steer)
    for name, arr in (("heading_error", psi), ("steer", delta)):
        if arr.shape != e.shape:
            raise ValueError(f"{name} has shape {arr.shape}; expected {e.shape} to match lateral")
    dt = _check_positive("dt", dt)
    settle_band = _check_positive("settle_band", settle_band)
    lane_half_width = _check_positive("lane_half_width", lane_half_width)
    for name, arr in (("lateral", e), ("heading_error", psi), ("steer", delta)):
        _check_finite(name, arr)
    fb = _check_fallback(fallback, runs)

    abs_e = np.abs(e)
    abs_psi = np.abs(wrap_angle(psi))
    rate = (delta[:, 1:] - delta[:, :-1]) / dt

    # Settling: index of the last sample outside the band (-1 if none).
    outside_band = abs_e >= settle_band
    any_out = outside_band.any(axis=1)
    last_out = np.where(any_out, n - 1 - np.argmax(outside_band[:, ::-1], axis=1), -1)
    settled = last_out < n - 1
    settle_index = np.where(settled, last_out + 1, n - 1)

    return RunMetrics(
        rms_lateral=np.sqrt(np.mean(e * e, axis=1)),
        max_lateral=abs_e.max(axis=1),
        p95_lateral=np.percentile(abs_e, 95.0, axis=1, method="linear"),
        mean_heading_error=np.mean(abs_psi, axis=1),
        max_heading_error=abs_psi.max(axis=1),
        rms_steer=np.sqrt(np.mean(delta * delta, axis=1)),
        rms_steer_rate=np.sqrt(np.mean(rate * rate, axis=1)),
        settling_time=settle_index * dt,
        settled=settled,
        time_outside_lane=np.count_nonzero(abs_e > lane_half_width, axis=1) / n,
        fallback_count=fb,
        dt=dt,
        n_samples=n,
        settle_band=settle_band,
        lane_half_width=lane_half_width,
    )


# --------------------------------------------------------------------------- streaming form


class _CompensatedSum:
    """Vectorized Neumaier (improved Kahan) running sum: error ~ 1 ulp, independent of n."""

    def __init__(self, size: int) -> None:
        self.s = np.zeros(size)
        self.c = np.zeros(size)

    def add(self, x: NDArray[np.float64]) -> None:
        t = self.s + x
        self.c += np.where(np.abs(self.s) >= np.abs(x), (self.s - t) + x, (x - t) + self.s)
        self.s = t

    @property
    def value(self) -> NDArray[np.float64]:
        return self.s + self.c


class MetricsAccumulator:
    """Streaming computation of :class:`RunMetrics`, one time step at a time.

    Memory is independent of the number of steps: running (compensated) sums,
    running maxima, the previous steering angle, the index of the last sample
    outside the settling band, a lane-exit counter, and a fixed log-spaced
    histogram of :math:`|e_k|` per run for the 95th percentile, i.e.
    ``O(runs * n_bins)`` with ``n_bins`` a constant (~810 with the defaults,
    about 3.2 kB per run; see :attr:`memory_bytes`).

    All metrics except ``p95_lateral`` agree with :func:`run_metrics` on the
    same data to rounding error (sums are compensated, so the agreement does
    not degrade with the number of steps).

    **95th percentile.** The histogram has a zero bin ``[0, p95_floor)``,
    geometric bins ``[a_j, a_j*g)`` with ``a_0 = p95_floor``,
    ``g = (1 + r) / (1 - r)`` and ``r = p95_relative_accuracy``, up to at
    least ``p95_ceiling``, and one overflow bin above. Each of the two order
    statistics :math:`x_{(i)}, x_{(i+1)}` used by the linear-interpolation
    percentile is located exactly in its bin and replaced by the bin's
    representative (harmonic mean of its edges, ``p95_floor/2`` for the zero
    bin, the exact running maximum for rank ``n-1``); the estimate is then
    interpolated with the exact weight. Hence, whenever :math:`x_{(i+1)}` lies
    below the top geometric edge (which is :math:`\\ge` ``p95_ceiling``):

    .. math:: |\\hat p_{95} - p_{95}| \\le r\\,p_{95} + \\text{p95\\_floor}/2 .

    With the defaults (``r = 0.01``, floor 0.1 mm, ceiling 1 km) this is 1 %
    relative plus 0.05 mm. Without that condition the estimate is still
    within the certified bracket returned by :meth:`p95_bounds`, which always
    contains the exact value.

    Parameters
    ----------
    runs : int
        Number of runs (>= 1).
    dt : float
        Sample period [s], > 0.
    settle_band : float, default 0.1
        Settling band [m], > 0.
    lane_half_width : float, default 1.75
        Lane half width [m], > 0.
    p95_relative_accuracy : float, default 0.01
        Relative error bound ``r`` of the percentile histogram, in (0, 0.5].
    p95_floor : float, default 1e-4
        Smallest resolved :math:`|e|` [m], > 0.
    p95_ceiling : float, default 1e3
        Largest :math:`|e|` [m] resolved with relative accuracy, > ``p95_floor``.
    """

    def __init__(
        self,
        runs: int,
        dt: float,
        settle_band: float = 0.1,
        lane_half_width: float = 1.75,
        *,
        p95_relative_accuracy: float = 0.01,
        p95_floor: float = 1e-4,
        p95_ceiling: float = 1e3,
    ) -> None:
        if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
            raise ValueError(f"runs must be an integer >= 1; got {runs!r}")
        self._runs = int(runs)
        self._dt = _check_positive("dt", dt)
        self._settle_band = _check_positive("settle_band", settle_band)
        self._lane_half_width = _check_positive("lane_half_width", lane_half_width)
        r = _check_positive("p95_relative_accuracy", p95_relative_accuracy)
        if r > 0.5:
            raise ValueError(f"p95_relative_accuracy must be in (0, 0.5]; got {r!r}")
        floor = _check_positive("p95_floor", p95_floor)
        ceiling = _check_positive("p95_ceiling", p95_ceiling)
        if ceiling <= floor:
            raise ValueError(f"p95_ceiling ({ceiling!r}) must exceed p95_floor ({floor!r})")
        self._p95_r = r
        self._p95_floor = floor

        growth = (1.0 + r) / (1.0 - r)
        m = int(np.ceil(np.log(ceiling / floor) / np.log(growth)))
        geometric = floor * growth ** np.arange(m + 1)  # a_0 .. a_m, a_m >= ceiling
        # edges[j] is the lower edge of bin j; the last bin [edges[-1], inf) is overflow.
        self._edges = np.concatenate(([0.0], geometric))
        lo, hi = geometric[:-1], geometric[1:]
        # Representatives: zero bin, harmonic means of geometric bins, overflow (per run).
        self._reps = np.concatenate(([floor / 2.0], 2.0 * lo * hi / (lo + hi), [np.nan]))
        n_bins = self._edges.size
        self._hist = np.zeros((self._runs, n_bins), dtype=np.uint32)
        self._row_offset = np.arange(self._runs, dtype=np.intp) * n_bins

        self._n = 0
        self._sum_e2 = _CompensatedSum(self._runs)
        self._sum_psi = _CompensatedSum(self._runs)
        self._sum_d2 = _CompensatedSum(self._runs)
        self._sum_rate2 = _CompensatedSum(self._runs)
        self._max_e = np.zeros(self._runs)
        self._max_psi = np.zeros(self._runs)
        self._prev_steer = np.zeros(self._runs)
        self._last_out = np.full(self._runs, -1, dtype=np.int64)
        self._n_outside_lane = np.zeros(self._runs, dtype=np.int64)

    @property
    def runs(self) -> int:
        """Number of runs."""
        return self._runs

    @property
    def n_samples(self) -> int:
        """Number of time steps received so far."""
        return self._n

    @property
    def n_bins(self) -> int:
        """Number of histogram bins per run used for the 95th percentile."""
        return int(self._edges.size)

    @property
    def memory_bytes(self) -> int:
        """Bytes held in numpy arrays by this accumulator (independent of the step count)."""
        total = 0
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                total += value.nbytes
            elif isinstance(value, _CompensatedSum):
                total += value.s.nbytes + value.c.nbytes
        return total

    def p95_error_bound(self, p95: ArrayLike) -> NDArray[np.float64]:
        """Guaranteed bound [m] on ``|estimate - exact|`` for a p95 value ``p95`` [m].

        Equals ``p95_relative_accuracy * p95 + p95_floor / 2``; valid when the
        samples at the 95th percentile lie below the histogram ceiling (see
        the class docstring).
        """
        return self._p95_r * np.asarray(p95, dtype=np.float64) + self._p95_floor / 2.0

    def _check_step(self, name: str, value: ArrayLike) -> NDArray[np.float64]:
        arr = _as_float_array(name, value)
        if arr.shape != (self._runs,):
            raise ValueError(
                f"{name} has shape {arr.shape}; expected ({self._runs},), one value per run"
            )
        _check_finite(name, arr)
        return arr

    def update(self, lateral_k: ArrayLike, heading_error_k: ArrayLike, steer_k: ArrayLike) -> None:
        """Add one time step.

        Parameters
        ----------
        lateral_k : array_like, shape (runs,)
            Signed lateral offset [m] at this step.
        heading_error_k : array_like, shape (runs,)
            Heading error [rad] at this step (wrapped internally).
        steer_k : array_like, shape (runs,)
            Steering angle [rad] applied at this step.

        Raises
        ------
        ValueError
            On a wrong shape or a NaN/inf value (the accumulator is unchanged).
        """
        e = self._check_step("lateral_k", lateral_k)
        psi = self._check_step("heading_error_k", heading_error_k)
        delta = self._check_step("steer_k", steer_k)
        if self._n >= np.iinfo(np.uint32).max:
            raise ValueError("too many steps for the p95 histogram counters (2**32 - 1)")

        k = self._n
        abs_e = np.abs(e)
        abs_psi = np.abs(wrap_angle(psi))
        self._sum_e2.add(e * e)
        self._sum_psi.add(abs_psi)
        self._sum_d2.add(delta * delta)
        if k > 0:
            rate = (delta - self._prev_steer) / self._dt
            self._sum_rate2.add(rate * rate)
        self._prev_steer = delta.copy()
        np.maximum(self._max_e, abs_e, out=self._max_e)
        np.maximum(self._max_psi, abs_psi, out=self._max_psi)
        self._last_out[abs_e >= self._settle_band] = k
        self._n_outside_lane += abs_e > self._lane_half_width
        bins = np.searchsorted(self._edges, abs_e, side="right") - 1
        self._hist.reshape(-1)[self._row_offset + bins] += np.uint32(1)
        self._n = k + 1

    def _p95_ranks(self) -> tuple[NDArray[np.intp], NDArray[np.intp], int, float]:
        """Bins of the order statistics of rank i and i+1 (0-based), and i, f."""
        n = self._n
        num = 95 * (n - 1)  # q = 0.95 (n-1) = num / 100, split exactly
        i, f = num // 100, (num % 100) / 100.0
        j = min(i + 1, n - 1)
        bin_i = np.empty(self._runs, dtype=np.intp)
        bin_j = np.empty(self._runs, dtype=np.intp)
        chunk = max(1, 2**22 // self.n_bins)  # bound the temporary cumsum memory
        for start in range(0, self._runs, chunk):
            cum = np.cumsum(self._hist[start : start + chunk], axis=1, dtype=np.int64)
            # first bin whose cumulative count exceeds the rank
            bin_i[start : start + chunk] = np.count_nonzero(cum <= i, axis=1)
            bin_j[start : start + chunk] = np.count_nonzero(cum <= j, axis=1)
        return bin_i, bin_j, i, f

    def _order_stat(self, bins: NDArray[np.intp], rank: int, kind: str) -> NDArray[np.float64]:
        """Representative, lower or upper bound of the order statistic of `rank`."""
        n_bins = self.n_bins
        if rank == self._n - 1:
            return self._max_e.copy()  # the top order statistic is known exactly
        if kind == "rep":
            top_lo = self._edges[-1]
            over = 2.0 * top_lo * self._max_e / (top_lo + self._max_e)
            value = np.where(bins == n_bins - 1, over, self._reps[np.minimum(bins, n_bins - 2)])
        elif kind == "low":
            value = self._edges[bins]
        else:
            upper = np.append(self._edges[1:], np.inf)
            value = upper[bins]
        return np.minimum(value, self._max_e)

    def p95_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Certified bracket ``(low, high)`` [m] containing the exact 95th percentile of |e|.

        Always valid (also when samples exceed ``p95_ceiling``).
        """
        self._require_two_steps()
        bin_i, bin_j, i, f = self._p95_ranks()
        j = min(i + 1, self._n - 1)
        out = []
        for kind in ("low", "high"):
            xi = self._order_stat(bin_i, i, kind)
            xj = self._order_stat(bin_j, j, kind)
            out.append(xi + f * (xj - xi))
        return out[0], out[1]

    def _require_two_steps(self) -> None:
        if self._n < 2:
            raise ValueError(f"need at least 2 time steps; got {self._n}")

    def result(self, fallback: ArrayLike | None = None) -> RunMetrics:
        """Metrics of the steps received so far.

        Parameters
        ----------
        fallback : array_like of int, shape (runs,), optional
            Number of look-ahead fallbacks per run; zeros if omitted.

        Returns
        -------
        RunMetrics
            Same definitions as :func:`run_metrics`; ``p95_lateral`` is the
            histogram estimate described in the class docstring.

        Raises
        ------
        ValueError
            If fewer than 2 steps were received or ``fallback`` is invalid.
        """
        self._require_two_steps()
        fb = _check_fallback(fallback, self._runs)
        n = self._n
        bin_i, bin_j, i, f = self._p95_ranks()
        j = min(i + 1, n - 1)
        xi = self._order_stat(bin_i, i, "rep")
        xj = self._order_stat(bin_j, j, "rep")
        settled = self._last_out < n - 1
        settle_index = np.where(settled, self._last_out + 1, n - 1)
        return RunMetrics(
            rms_lateral=np.sqrt(self._sum_e2.value / n),
            max_lateral=self._max_e,
            p95_lateral=np.minimum(xi + f * (xj - xi), self._max_e),
            mean_heading_error=self._sum_psi.value / n,
            max_heading_error=self._max_psi,
            rms_steer=np.sqrt(self._sum_d2.value / n),
            rms_steer_rate=np.sqrt(self._sum_rate2.value / (n - 1)),
            settling_time=settle_index * self._dt,
            settled=settled,
            time_outside_lane=self._n_outside_lane / n,
            fallback_count=fb,
            dt=self._dt,
            n_samples=n,
            settle_band=self._settle_band,
            lane_half_width=self._lane_half_width,
        )
