"""The compiled floored modulo and angle wrap are NumPy's ``%`` bit for bit (signed zeros,
the rounding of tiny negatives up to the modulus, infinities and NaN included)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from utpp.kernels.angles import floor_mod, wrap_angle


@njit(cache=True)
def _floor_mod_all(a, m):
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = floor_mod(a[i], m)
    return out


@njit(cache=True)
def _wrap_all(a):
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = wrap_angle(a[i])
    return out


def _cases(m: float) -> np.ndarray:
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -5e-324, 1e-300, -1e-300]
    special += [m, -m, math.nextafter(m, 0.0), -math.nextafter(m, 0.0), 2 * m, -2 * m]
    special += [math.nextafter(m, math.inf), -math.nextafter(m, math.inf), 1e300, -1e300]
    return np.concatenate(
        (
            special,
            rng.normal(size=20_000) * m,
            rng.normal(size=2_000) * 1e6 * m,
            rng.uniform(-1e-12, 1e-12, 2_000) * m,  # tiny negatives round up to m
            -rng.uniform(0.0, 1e-15, 2_000) * m,
        )
    )


def _same_bits(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return (got.view(np.int64) == want.view(np.int64)) | (np.isnan(got) & np.isnan(want))


@pytest.mark.parametrize("m", [2.0 * math.pi, 1.0, 31.41592653589793, 1e-3, 1234.5])
def test_floor_mod_is_numpy_remainder_bit_for_bit(m):
    a = _cases(m)
    with np.errstate(invalid="ignore"):
        want = a % m
    got = _floor_mod_all(a, m)
    bad = ~_same_bits(got, want)
    assert not bad.any(), (a[bad][:5], got[bad][:5], want[bad][:5])


def test_wrap_angle_is_numpy_wrap_bit_for_bit():
    a = np.concatenate((_cases(2.0 * math.pi), _cases(math.pi), [-math.pi - 1e-17]))
    with np.errstate(invalid="ignore"):
        want = (a + math.pi) % (2.0 * math.pi) - math.pi
    got = _wrap_all(a)
    bad = ~_same_bits(got, want)
    assert not bad.any(), (a[bad][:5], got[bad][:5], want[bad][:5])
    finite = np.isfinite(a)
    assert np.all((got[finite] >= -math.pi) & (got[finite] <= math.pi))
