"""Floored modulo and angle wrapping as compiled scalar code, bit for bit as NumPy's ``%``.

``a % m`` on floats (Python's and NumPy's floored modulo) costs a ``fmod`` call, about
10 ns; the closed loop takes it several times a step (yaw differences in the UKF, heading
errors, stations on loops), almost always of an ``a`` already within one period. The
functions here return the same float for every input, including the signed zeros, the
rounding of a tiny negative ``a + m`` up to ``m`` and NaN, and take ``fmod`` only outside
``(-m, m)``:

* ``0 < a < m``: ``fmod(a, m) = a`` exactly, and no sign correction applies;
* ``-m < a < 0``: ``fmod(a, m) = a`` exactly, and the floored result is ``a + m`` rounded
  once, the same operation NumPy's sign correction performs;
* anything else (zeros, ``|a| >= m``, infinities, NaN): ``a % m`` itself.
"""

from __future__ import annotations

import math

from numba import njit

from utpp.kernels.jit import KERNEL

__all__ = ["floor_mod", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


@njit(**KERNEL, inline="always")
def floor_mod(a: float, m: float) -> float:
    """``a % m`` [units of ``a``] for ``m > 0``, bit for bit (module docstring)."""
    if 0.0 < a < m:
        return a
    if -m < a < 0.0:
        return a + m
    return a % m


@njit(**KERNEL, inline="always")
def wrap_angle(angle: float) -> float:
    """``(angle + pi) % (2 pi) - pi`` [rad], bit for bit: the angle in ``[-pi, pi)`` (a tiny
    negative ``angle + pi`` rounds up to exactly ``pi``, as with NumPy)."""
    return floor_mod(angle + math.pi, _TWO_PI) - math.pi
