"""Confidence intervals for Monte Carlo comparisons of path trackers.

All functions return an :class:`Interval`. They never return NaN or inf:
invalid input (too few runs, NaN/inf values, a level outside (0, 1)) raises
:class:`ValueError` instead, and zero-spread samples give the degenerate
interval ``[mean, mean]``.

* :func:`mean_ci` -- Student-t interval for a mean;
* :func:`paired_difference_ci` -- paired t-interval for the mean of ``a - b``
  (both controllers run on the same random scenarios);
* :func:`bootstrap_mean_ci` -- bootstrap interval (BCa by default) for a mean,
  for skewed metrics such as maxima or settling times;
* :func:`proportion_ci` -- Wilson score interval for a proportion such as the
  settled fraction.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.errors import ParameterError

__all__ = [
    "Interval",
    "bootstrap_mean_ci",
    "mean_ci",
    "paired_difference_ci",
    "proportion_ci",
]

_MIN_RUNS_MESSAGE = "need at least 2 runs for an interval"


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval.

    Attributes
    ----------
    mean : float or ndarray
        Point estimate (sample mean, mean difference, or observed proportion).
    low, high : float or ndarray
        Interval bounds, ``low <= mean <= high`` for the t and Wilson
        intervals (bootstrap intervals need not contain the mean).
    n : int
        Number of observations (runs) used.
    level : float
        Nominal coverage in (0, 1), e.g. 0.95.
    method : str
        Human-readable description of the method (and of any degenerate case).

    Notes
    -----
    The numeric fields are arrays when :func:`mean_ci` or
    :func:`paired_difference_ci` was applied to multi-dimensional data.
    """

    mean: float | NDArray[np.float64]
    low: float | NDArray[np.float64]
    high: float | NDArray[np.float64]
    n: int
    level: float
    method: str

    @property
    def half_width(self) -> float | NDArray[np.float64]:
        """Half of ``high - low``."""
        return (self.high - self.low) / 2.0

    def contains(self, value: float) -> bool | NDArray[np.bool_]:
        """Whether ``low <= value <= high``."""
        result = np.logical_and(self.low <= value, value <= self.high)
        return bool(result) if np.ndim(result) == 0 else result

    def format(self, precision: int = 3) -> str:
        """Format as ``"mean [low, high]"`` with ``precision`` decimals.

        Examples
        --------
        >>> Interval(0.123, 0.11, 0.136, 10, 0.95, "t").format(3)
        '0.123 [0.110, 0.136]'
        """
        if np.ndim(self.mean) != 0:
            raise ParameterError(
                f"format() needs a scalar interval; this one has shape {np.shape(self.mean)}"
            )
        p = int(precision)
        if p < 0:
            raise ParameterError(f"precision must be >= 0; got {precision!r}")
        return f"{float(self.mean):.{p}f} [{float(self.low):.{p}f}, {float(self.high):.{p}f}]"

    def __str__(self) -> str:
        return f"{self.format()} ({self.level:.0%} {self.method}, n={self.n})"


# --------------------------------------------------------------------------- helpers


def _check_level(level: float) -> float:
    try:
        lv = float(level)
    except (TypeError, ValueError):
        raise ParameterError(f"level must be a number in (0, 1); got {level!r}") from None
    if not 0.0 < lv < 1.0:
        raise ParameterError(f"level must be a number in (0, 1); got {level!r}")
    return lv


def _as_sample(name: str, x: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a real numeric array; got {x!r} ({exc})") from None
    if arr.ndim == 0:
        raise ParameterError(f"{name} must be an array of runs; got the scalar {x!r}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ParameterError(
            f"{name} (shape {arr.shape}) contains {int(bad.sum())} NaN or inf value(s); "
            "expected finite values only"
        )
    return arr


def _scalar_or_array(a: NDArray[np.float64]) -> float | NDArray[np.float64]:
    return float(a) if a.ndim == 0 else a


def _t_interval(d: NDArray[np.float64], level: float, axis: int, method: str) -> Interval:
    # the t quantile by scipy.special (what scipy.stats.t.ppf calls, the same bits): the
    # light module the controllers already import, not scipy.stats (0.5 s and 30 MB)
    from scipy.special import stdtrit

    try:
        d = np.moveaxis(d, axis, 0)
    except np.exceptions.AxisError:
        raise ParameterError(f"axis {axis} is out of range for data of shape {d.shape}") from None
    n = d.shape[0]
    if n < 2:
        raise ParameterError(f"{_MIN_RUNS_MESSAGE}; got n = {n} along axis {axis}")
    zero_spread = np.all(d == d[0], axis=0)
    # With zero spread report the common value exactly (np.mean may round it).
    mean = np.where(zero_spread, d[0], np.mean(d, axis=0))
    s = np.where(zero_spread, 0.0, np.std(d, axis=0, ddof=1))
    t = stdtrit(n - 1, 0.5 + level / 2.0)
    half = t * s / math.sqrt(n)
    if np.ndim(zero_spread) == 0 and zero_spread:
        method = f"{method} (zero spread: degenerate)"
    return Interval(
        mean=_scalar_or_array(mean),
        low=_scalar_or_array(mean - half),
        high=_scalar_or_array(mean + half),
        n=int(n),
        level=level,
        method=method,
    )


# --------------------------------------------------------------------------- intervals


def mean_ci(x: ArrayLike, level: float = 0.95, axis: int = 0) -> Interval:
    """Student-t confidence interval for the mean.

    .. math::
        \\bar x \\pm t_{(1+\\text{level})/2,\\,n-1}\\; s / \\sqrt{n},
        \\qquad s^2 = \\tfrac{1}{n-1} \\sum_i (x_i - \\bar x)^2 .

    Parameters
    ----------
    x : array_like
        Observations (one per run) along ``axis``; other axes are independent
        samples, giving array-valued interval fields.
    level : float, default 0.95
        Confidence level in (0, 1).
    axis : int, default 0
        Axis holding the runs.

    Returns
    -------
    Interval
        ``method`` is ``"Student t"``. Samples with zero spread give exactly
        ``[x_0, x_0]`` (no NaN).

    Raises
    ------
    ValueError
        If fewer than 2 runs (``"need at least 2 runs for an interval"``): a
        single run carries no information on the spread, so no finite interval
        is honest. Also for NaN/inf values or a level outside (0, 1).
    """
    lv = _check_level(level)
    return _t_interval(_as_sample("x", x), lv, axis, "Student t")


def paired_difference_ci(
    a: ArrayLike, b: ArrayLike, level: float = 0.95, axis: int = 0
) -> Interval:
    """Paired t-interval for the mean of ``a - b``.

    Use it when ``a[i]`` and ``b[i]`` come from the same random scenario
    (common random numbers): the interval is :func:`mean_ci` of
    :math:`d_i = a_i - b_i`, much narrower than comparing two independent
    intervals when the runs are positively correlated.

    Parameters
    ----------
    a, b : array_like, same shape
        Paired observations, runs along ``axis``.
    level : float, default 0.95
        Confidence level in (0, 1).
    axis : int, default 0
        Axis holding the runs.

    Returns
    -------
    Interval
        For the mean difference; ``a`` paired with itself gives exactly
        ``0 [0, 0]``.

    Raises
    ------
    ValueError
        If the shapes differ, fewer than 2 pairs, NaN/inf values, or a level
        outside (0, 1).
    """
    lv = _check_level(level)
    aa = _as_sample("a", a)
    bb = _as_sample("b", b)
    if aa.shape != bb.shape:
        raise ParameterError(f"a has shape {aa.shape} but b has shape {bb.shape}; expected equal")
    return _t_interval(aa - bb, lv, axis, "paired Student t")


def bootstrap_mean_ci(
    x: ArrayLike,
    level: float = 0.95,
    n_resamples: int = 10000,
    *,
    rng: np.random.Generator,
    method: str = "BCa",
) -> Interval:
    """Bootstrap confidence interval for the mean of a 1-D sample.

    Uses :func:`scipy.stats.bootstrap` (bias-corrected and accelerated, BCa,
    by default; ``"percentile"`` and ``"basic"`` are also accepted), which is
    better than the t-interval for skewed metrics (maxima, settling times).

    Parameters
    ----------
    x : array_like, shape (n,)
        Observations, one per run.
    level : float, default 0.95
        Confidence level in (0, 1).
    n_resamples : int, default 10000
        Number of bootstrap resamples (>= 1).
    rng : numpy.random.Generator
        Source of randomness (required; no global RNG is used).
    method : {"BCa", "percentile", "basic"}, default "BCa"
        Bootstrap interval method.

    Returns
    -------
    Interval
        ``mean`` is the sample mean. Degenerate cases are handled without NaN
        and recorded in ``method``: a zero-spread sample gives
        ``[x_0, x_0]``; if BCa cannot be computed (scipy returns NaN, e.g.
        almost all resamples equal), the percentile interval of the same
        resamples is returned.

    Raises
    ------
    ValueError
        For fewer than 2 runs, NaN/inf values, a non-1-D sample, a bad level,
        ``n_resamples`` or ``method``.
    TypeError
        If ``rng`` is not a :class:`numpy.random.Generator`.
    """
    lv = _check_level(level)
    arr = _as_sample("x", x)
    if arr.ndim != 1:
        raise ParameterError(f"x must be 1-D (one value per run); got shape {arr.shape}")
    n = arr.size
    if n < 2:
        raise ParameterError(f"{_MIN_RUNS_MESSAGE}; got n = {n}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, int | np.integer):
        raise ParameterError(f"n_resamples must be an integer >= 1; got {n_resamples!r}")
    if n_resamples < 1:
        raise ParameterError(f"n_resamples must be an integer >= 1; got {n_resamples!r}")
    methods = {"bca": "BCa", "percentile": "percentile", "basic": "basic"}
    if not isinstance(method, str) or method.lower() not in methods:
        raise ParameterError(f"method must be one of 'BCa', 'percentile', 'basic'; got {method!r}")
    method = methods[method.lower()]
    label = f"bootstrap {method} ({int(n_resamples)} resamples)"

    if np.all(arr == arr[0]):
        c = float(arr[0])
        return Interval(c, c, c, n, lv, f"{label} (zero spread: degenerate)")

    import scipy.stats

    kwargs = {
        "statistic": np.mean,
        "vectorized": True,
        "axis": -1,
        "confidence_level": lv,
        "batch": max(1, 2**22 // n),  # bound memory to ~32 MB per batch
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", scipy.stats.DegenerateDataWarning)
        res = scipy.stats.bootstrap(
            (arr,), n_resamples=int(n_resamples), method=method, rng=rng, **kwargs
        )
        low, high = res.confidence_interval
        if not (np.isfinite(low) and np.isfinite(high)):
            res = scipy.stats.bootstrap(
                (arr,), n_resamples=0, bootstrap_result=res, method="percentile", **kwargs
            )
            low, high = res.confidence_interval
            label = f"{label} (BCa failed: percentile fallback)"
    return Interval(float(np.mean(arr)), float(low), float(high), n, lv, label)


def proportion_ci(successes: int, n: int, level: float = 0.95) -> Interval:
    """Wilson score interval for a binomial proportion.

    With :math:`\\hat p = k/n` and :math:`z = \\Phi^{-1}((1+\\text{level})/2)`:

    .. math::
        \\frac{\\hat p + \\frac{z^2}{2n}}{1 + \\frac{z^2}{n}}
        \\pm \\frac{z}{1 + \\frac{z^2}{n}}
        \\sqrt{\\frac{\\hat p(1-\\hat p)}{n} + \\frac{z^2}{4n^2}} .

    Unlike the Wald interval it stays inside [0, 1] and is informative for
    ``k = 0`` or ``k = n``.

    Parameters
    ----------
    successes : int
        Number of successes :math:`k`, ``0 <= k <= n`` (e.g.
        ``RunMetrics.settled.sum()``).
    n : int
        Number of trials (runs), >= 1.
    level : float, default 0.95
        Confidence level in (0, 1).

    Returns
    -------
    Interval
        ``mean`` is the observed proportion :math:`\\hat p` (not the Wilson
        centre); ``method`` is ``"Wilson score"``.

    Raises
    ------
    ValueError
        If ``successes`` or ``n`` is not an integer, ``n < 1``, ``successes``
        is outside ``[0, n]``, or the level is outside (0, 1).
    """
    import scipy.stats

    lv = _check_level(level)
    k = _as_count("successes", successes)
    nn = _as_count("n", n)
    if nn < 1:
        raise ParameterError(f"n must be >= 1; got {n!r}")
    if not 0 <= k <= nn:
        raise ParameterError(f"successes must be in [0, n] = [0, {nn}]; got {successes!r}")
    z = float(scipy.stats.norm.ppf(0.5 + lv / 2.0))
    p = k / nn
    z2n = z * z / nn
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / nn + z2n / (4.0 * nn))
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == nn else min(1.0, centre + half)
    return Interval(p, low, high, nn, lv, "Wilson score")


def _as_count(name: str, value: object) -> int:
    if isinstance(value, bool | np.bool_):
        raise ParameterError(f"{name} must be an integer count; got the bool {value!r}")
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating) and math.isfinite(value) and value == int(value):
        return int(value)
    raise ParameterError(f"{name} must be an integer count; got {value!r}")
