"""The speed profile along a road, compiled: the curvature cap, the forward-backward pass
and the station-speed table the closed loop reads.

The profile is the fastest speed ``v(s)`` along the road's stations ``s_i = i ds`` that keeps
the lateral acceleration ``v^2 |kappa|`` within ``a_lat``, the speed within ``v_max``, and
the change of ``v^2`` between neighbouring stations within ``2 a ds_i`` (accelerating) and
``2 b ds_i`` (braking), ``ds_i`` the arc length between them: the curvature cap
``v_i <= min(v_max, sqrt(a_lat / |kappa_i|))``, then a forward pass
``v_{i+1}^2 <= v_i^2 + 2 a ds_i`` and a backward pass ``v_i^2 <= v_{i+1}^2 + 2 b ds_i``. The
result is the largest profile that meets every constraint (each pass only lowers speeds to
the largest value its constraint allows, and neither undoes the other's).

On a loop the passes run once round from the station of the lowest cap, where the profile
equals the cap (the constant profile at the lowest cap is feasible, so the largest one is at
least that everywhere), and so the loop's two ends agree.

Between stations the loop interpolates ``v^2`` linearly in ``s`` (:func:`profile_speed`):
constant acceleration, exact for the passes' parabolas.

References
----------
T. Lipp, S. Boyd, "Minimum-time speed optimisation over a fixed path", International
Journal of Control 87(6), 2014 (the forward-backward pass, section 3); the same pass as
e.g. E. Velenis, P. Tsiotras, "Minimum-time travel for a vehicle with acceleration limits",
Journal of Optimization Theory and Applications 138, 2008.
"""

from __future__ import annotations

import math

from numba import njit
from numba.extending import overload

from utpp.kernels.angles import floor_mod
from utpp.kernels.jit import KERNEL
from utpp.kernels.road import OVERLOAD, curve_eval, for_kind, frame_at

__all__ = ["forward_backward", "profile_speed", "sample_road"]


@njit(**KERNEL)
def _line_sample(tab, s):
    return 0.0, 1.0


@njit(**KERNEL)
def _circle_sample(tab, s):
    return frame_at(tab, s)[4], 1.0


@njit(**KERNEL)
def _curve_sample(tab, s):
    _, _, dx, dy, ddx, ddy = curve_eval(tab, s)
    v = math.sqrt(dx * dx + dy * dy)
    return (dx * ddy - dy * ddx) / (v * v * v), v


def _sample_for(tab, s):
    """Curvature [1/m] and arc length per station ``|dc/ds|`` (compiled code only)."""
    raise TypeError("_sample_for is resolved by numba")


@overload(_sample_for, jit_options=OVERLOAD)
def _sample_overload(tab, s):
    return for_kind(tab, _line_sample, _circle_sample, _curve_sample)


@njit(**KERNEL)
def sample_road(tab, ds, kappa, arc):
    """The road's curvature ``kappa[i]`` [1/m] at stations ``s_i = i ds`` [m] and the arc
    length ``arc[i]`` [m] from ``s_i`` to ``s_{i+1}`` (Simpson's rule on ``|dc/ds|``; exact
    on lines and circles, where the station is the arc length). ``kappa`` ``(n,)``,
    ``arc`` ``(n - 1,)``."""
    n = kappa.shape[0]
    for i in range(n):
        kappa[i], _ = _sample_for(tab, i * ds)
    for i in range(n - 1):
        _, r0 = _sample_for(tab, i * ds)
        _, rm = _sample_for(tab, (i + 0.5) * ds)
        _, r1 = _sample_for(tab, (i + 1) * ds)
        arc[i] = ds * (r0 + 4.0 * rm + r1) / 6.0


@njit(**KERNEL)
def forward_backward(kappa, arc, closed, a_lat, a_acc, a_brake, v_max, work, out):
    """The speed profile ``out[i]`` [m/s] at the stations of ``kappa`` ``(n,)`` [1/m]
    (module docstring), ``arc`` ``(n - 1,)`` [m] the arc lengths between them; ``a_lat``,
    ``a_acc``, ``a_brake`` [m/s^2] > 0, ``v_max`` [m/s] > 0. ``closed``: the last station is
    the first one again (a loop; ``kappa[n - 1]`` is not read). ``work``: scratch ``(n,)``."""
    n = kappa.shape[0]
    for i in range(n):
        k = abs(kappa[i])
        out[i] = v_max if k * v_max * v_max <= a_lat else math.sqrt(a_lat / k)
    if not closed:
        for i in range(1, n):
            out[i] = min(out[i], math.sqrt(out[i - 1] * out[i - 1] + 2.0 * a_acc * arc[i - 1]))
        for i in range(n - 2, -1, -1):
            out[i] = min(out[i], math.sqrt(out[i + 1] * out[i + 1] + 2.0 * a_brake * arc[i]))
        return
    m = n - 1  # the loop's stations 0 .. m - 1; station m is station 0
    j0 = 0
    for i in range(m):
        if out[i] < out[j0]:
            j0 = i
    w = work
    for t in range(m + 1):
        w[t] = out[(j0 + t) % m]
    for t in range(1, m + 1):
        a = arc[(j0 + t - 1) % m]
        w[t] = min(w[t], math.sqrt(w[t - 1] * w[t - 1] + 2.0 * a_acc * a))
    for t in range(m - 1, -1, -1):
        a = arc[(j0 + t) % m]
        w[t] = min(w[t], math.sqrt(w[t + 1] * w[t + 1] + 2.0 * a_brake * a))
    for t in range(m):
        out[(j0 + t) % m] = w[t]
    out[m] = out[0]


@njit(**KERNEL)
def profile_speed(speeds, ds, s, closed):
    """The speed [m/s] at station ``s`` [m] of the table ``speeds`` ``(n,)`` at stations
    ``i ds``: ``v^2`` linear between them, the end values outside them (``s`` wrapped first
    on a loop, whose last entry is its first). One entry: that speed everywhere."""
    n = speeds.shape[0]
    if n == 1:
        return speeds[0]
    if closed:
        s = floor_mod(s, (n - 1) * ds)
    x = s / ds
    if x <= 0.0:
        return speeds[0]
    if x >= n - 1:
        return speeds[n - 1]
    i = min(int(x), n - 2)
    t = x - i
    a, b = speeds[i] * speeds[i], speeds[i + 1] * speeds[i + 1]
    return math.sqrt(a + t * (b - a))
