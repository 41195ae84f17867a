"""Per-run tracking metrics as compiled code: the one implementation behind
:func:`utpp.sim.metrics.run_metrics` and the closed loop's streaming metrics.

The formulas are those documented in :class:`utpp.sim.metrics.RunMetrics`; the columns are in
the order of :data:`utpp.sim.metrics.METRIC_NAMES`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from utpp.kernels.angles import wrap_angle
from utpp.kernels.jit import KERNEL

__all__ = ["N_METRICS", "run_metrics_into"]

N_METRICS = 11
(M_RMS_E, M_MAX_E, M_P95, M_MEAN_PSI, M_MAX_PSI, M_RMS_D, M_RMS_RATE, M_SETTLE, M_SETTLED,
 M_OUTSIDE, M_FALLBACK) = range(N_METRICS)  # fmt: skip


@njit(**KERNEL)
def _neumaier(total, compensation, value):
    """One step of Neumaier's compensated sum: ``(total, compensation)``."""
    t = total + value
    if abs(total) >= abs(value):
        compensation += (total - t) + value
    else:
        compensation += (value - t) + total
    return t, compensation


@njit(**KERNEL)
def _select(a, k):
    """The ``k``-th smallest value of ``a`` (0-based; NaN sorts last, as in numpy), with
    ``a`` reordered in place so that ``a[:k] <= a[k] <= a[k + 1:]`` (Hoare's selection
    with a median-of-three pivot, linear expected time; numpy's ``partition`` took seconds
    to compile, this a fraction of one)."""
    n = a.shape[0]
    m = 0  # the NaNs to the end: a[:m] is the ordered part
    for j in range(n):
        v = a[j]
        if v == v:
            a[j] = a[m]
            a[m] = v
            m += 1
    if k >= m:
        return math.nan
    lo = 0
    hi = m - 1
    while lo < hi:
        mid = (lo + hi) // 2  # the pivot: the median of a[lo], a[mid], a[hi]
        x, y, z = a[lo], a[mid], a[hi]
        pivot = max(min(x, y), min(max(x, y), z))
        i = lo
        j = hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while pivot < a[j]:
                j -= 1
            if i <= j:
                t = a[i]
                a[i] = a[j]
                a[j] = t
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return a[k]


@njit(**KERNEL)
def _select_above(a, k):
    """The ``k + 1``-th smallest value of ``a`` (NaN last) after :func:`_select` of ``k``:
    the least of ``a[k + 1:]``."""
    upper = math.inf
    found = False
    for j in range(k + 1, a.shape[0]):
        if a[j] <= upper:  # False for NaN
            upper = a[j]
            found = True
    return upper if found else math.nan


@njit(cache=True)
def run_metrics_into(e, psi, steer, fallback, dt, settle_band, lane_half_width, out):
    """Metrics of one run from its ``n`` rows of lateral offset ``e`` [m], heading error
    ``psi`` [rad] (wrapped here), applied steering [rad] and fallback flags (0/1), written
    into ``out`` (``N_METRICS``). Sums are compensated (Neumaier); the 95th percentile is
    numpy's ``"linear"`` rule on the order statistics of ``|e|``."""
    n = e.shape[0]
    abs_e = np.empty(n)
    s_e = c_e = s_psi = c_psi = s_d = c_d = s_r = c_r = 0.0
    max_e = max_psi = 0.0
    outside = 0
    last_out = -1
    fb = 0.0
    for k in range(n):
        ae = abs(e[k])
        abs_e[k] = ae
        ap = abs(wrap_angle(psi[k]))
        s_e, c_e = _neumaier(s_e, c_e, e[k] * e[k])
        s_psi, c_psi = _neumaier(s_psi, c_psi, ap)
        s_d, c_d = _neumaier(s_d, c_d, steer[k] * steer[k])
        if k > 0:
            rate = (steer[k] - steer[k - 1]) / dt
            s_r, c_r = _neumaier(s_r, c_r, rate * rate)
        max_e = max(max_e, ae)
        max_psi = max(max_psi, ap)
        if ae > lane_half_width:
            outside += 1
        if ae >= settle_band:
            last_out = k
        fb += fallback[k]
    out[M_RMS_E] = math.sqrt((s_e + c_e) / n)
    out[M_MAX_E] = max_e
    # the two order statistics of the percentile by selection (linear time), not a sort
    q = 0.95 * (n - 1)
    i = math.floor(q)
    f = q - i
    lower = _select(abs_e, i)
    if i + 1 < n:
        upper = _select_above(abs_e, i)
        out[M_P95] = lower + f * (upper - lower)
    else:
        out[M_P95] = lower
    out[M_MEAN_PSI] = (s_psi + c_psi) / n
    out[M_MAX_PSI] = max_psi
    out[M_RMS_D] = math.sqrt((s_d + c_d) / n)
    out[M_RMS_RATE] = math.sqrt((s_r + c_r) / (n - 1)) if n > 1 else np.nan
    settled = last_out < n - 1
    out[M_SETTLE] = (last_out + 1) * dt if settled else (n - 1) * dt
    out[M_SETTLED] = 1.0 if settled else 0.0
    out[M_OUTSIDE] = outside / n
    out[M_FALLBACK] = fb
