"""Counter-based random numbers: Philox4x64-10 and Box-Muller normals as compiled scalar code.

Every random number of a Monte Carlo run is a pure function of ``(seed, run, step, stream,
index)``: there is no generator state at all, so run ``k`` draws the same numbers whatever the
batch size, the chunking, the number of threads or of processes (numba's own ``np.random``
keeps hidden per-thread state and cannot give that guarantee).

Design
------
Generator
    Philox4x64-10 (J. K. Salmon, M. A. Moraes, R. O. Dror, D. E. Shaw, "Parallel random
    numbers: as easy as 1, 2, 3", SC'11, 2011), the bijection that ``numpy.random.Philox``
    implements, on a counter of four 64-bit words with a key of two 64-bit words, ten rounds.
    :func:`philox4x64` is bit-for-bit ``numpy.random.Philox`` (the tests check it). The
    64 x 64 -> 128 bit products are built from 32-bit halves in ``uint64`` arithmetic.
Counter and key
    One Philox call gives four 64-bit words, hence four normals. For the ``block``-th group of
    four normals of step ``step`` of stream ``stream`` of Monte Carlo run ``run``::

        counter = (c0, c1, c2, c3) = (step, block, stream, run)
        key     = (k0, k1)         = (seed, KEY1),   KEY1 = 0x5554505000000000 ("UTPP")

    Distinct ``(run, step, stream, block)`` are distinct counters, so their outputs are
    distinct blocks of the Philox stream keyed by ``seed``; distinct seeds are distinct keys.
Uniforms
    Each word ``r`` gives ``u = ((r >> 11) + 0.5) * 2**-53``: 53 random bits, the centre of
    one of ``2**53`` equal bins, ``2**-54 <= u``. For ``r >> 11 == 2**53 - 1`` (probability
    ``2**-53``) the float64 sum ``2**53 - 0.5`` is not representable and rounds to ``2**53``,
    i.e. ``u = 1.0``; that single value is clamped to ``1 - 2**-53``, so ``0 < u < 1`` always
    and the logarithm below is always finite (:func:`uniform_open`).
Normals
    Box-Muller on the pairs ``(u0, u1)`` and ``(u2, u3)``:
    ``z0 = sqrt(-2 ln u0) cos(2 pi u1)``, ``z1 = sqrt(-2 ln u0) sin(2 pi u1)``, and the same
    for ``(z2, z3)`` from ``(u2, u3)``. ``|z| <= sqrt(2 * 54 ln 2) ~ 8.65``.
Sequence
    The ``index``-th normal of the ``(seed, run, step, stream)`` sequence is component
    ``index % 4`` of block ``index // 4`` (:func:`normal`); :func:`normals` fills arrays of
    them, ``out[i, k, j] = normal(seed, first_run + i, k, stream, j)``.

Numba typing
    Mixing ``int64`` and ``uint64`` operands makes numba compute in ``float64``; every literal
    and intermediate below is therefore an explicit ``np.uint64``.
"""

from __future__ import annotations

import math
from numbers import Integral

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from utpp.errors import ParameterError
from utpp.kernels.jit import KERNEL

__all__ = [
    "KEY1",
    "box_muller",
    "normal",
    "normal4",
    "normals",
    "philox4x64",
    "uniform_open",
]

# Philox4x64 round multipliers and Weyl key increments (Salmon et al. 2011; numpy philox.h).
_M0 = np.uint64(0xD2E7470EE14C6C93)
_M1 = np.uint64(0xCA5A826395121157)
_W0 = np.uint64(0x9E3779B97F4A7C15)
_W1 = np.uint64(0xBB67AE8584CAA73B)
_LO32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)

#: Second key word of :func:`normal4` (ASCII "UTPP" in the high half), fixed.
KEY1 = np.uint64(0x5554505000000000)

_TWO_M53 = 2.0**-53  # 1.1102230246251565e-16
_U_MAX = 1.0 - 2.0**-53  # largest float64 below 1
_TWO_PI = 2.0 * math.pi
_INT64_LIMIT = 2**63


@njit(**KERNEL)
def _mulhilo(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """Low and high 64-bit words of the 128-bit product ``a * b`` (uint64 in, uint64 out)."""
    a_lo = a & _LO32
    a_hi = a >> _S32
    b_lo = b & _LO32
    b_hi = b >> _S32
    ll = a_lo * b_lo
    lh = a_lo * b_hi
    hl = a_hi * b_lo
    hh = a_hi * b_hi
    # Carry out of the low word: three terms below 2**32 each, no overflow in 64 bits.
    mid = (ll >> _S32) + (lh & _LO32) + (hl & _LO32)
    hi = hh + (lh >> _S32) + (hl >> _S32) + (mid >> _S32)
    lo = a * b  # wraps modulo 2**64
    return lo, hi


@njit(**KERNEL)
def philox4x64(
    c0: np.uint64,
    c1: np.uint64,
    c2: np.uint64,
    c3: np.uint64,
    k0: np.uint64,
    k1: np.uint64,
) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Philox4x64-10: the ten-round bijection of a 4 x 64-bit counter under a 2 x 64-bit key.

    Bit for bit the block function of ``numpy.random.Philox``: a generator built with
    ``Philox(counter=c, key=k)`` outputs ``philox4x64(*(c + 1), *k)`` first, numpy
    incrementing its 256-bit counter before each block.

    Parameters
    ----------
    c0, c1, c2, c3 : uint64
        Counter words, ``c0`` the least significant (numpy's ``counter[0]``).
    k0, k1 : uint64
        Key words (numpy's ``key[0]``, ``key[1]``).

    Returns
    -------
    r0, r1, r2, r3 : uint64
        The four output words, in numpy's output order.

    Notes
    -----
    Pass ``np.uint64`` values: a Python int argument is typed ``int64`` (or ``uint64`` above
    ``2**63``) by numba and every such mix compiles a new specialization.
    """
    x0 = np.uint64(c0)
    x1 = np.uint64(c1)
    x2 = np.uint64(c2)
    x3 = np.uint64(c3)
    key0 = np.uint64(k0)
    key1 = np.uint64(k1)
    for rnd in range(10):
        if rnd > 0:
            key0 = key0 + _W0
            key1 = key1 + _W1
        lo0, hi0 = _mulhilo(_M0, x0)
        lo1, hi1 = _mulhilo(_M1, x2)
        x0, x1, x2, x3 = hi1 ^ x1 ^ key0, lo1, hi0 ^ x3 ^ key1, lo0
    return x0, x1, x2, x3


@njit(**KERNEL)
def uniform_open(r: np.uint64) -> float:
    """Uniform float64 in the open interval (0, 1) from the 53 high bits of a 64-bit word.

    ``u = ((r >> 11) + 0.5) * 2**-53``, the centre of one of ``2**53`` equal bins, except for
    ``r >> 11 == 2**53 - 1``, where that formula rounds to exactly 1.0 in float64 and
    ``1 - 2**-53`` is returned instead.

    Parameters
    ----------
    r : uint64
        Random word.

    Returns
    -------
    float
        ``2**-54 <= u <= 1 - 2**-53``.
    """
    u = (np.float64(np.uint64(r) >> _S11) + 0.5) * _TWO_M53
    return min(u, _U_MAX)


@njit(**KERNEL)
def box_muller(u0: float, u1: float) -> tuple[float, float]:
    """Two independent standard normals from two uniforms in (0, 1) (Box-Muller).

    Parameters
    ----------
    u0 : float
        Uniform in (0, 1) giving the radius ``sqrt(-2 ln u0)``; must not be 0.
    u1 : float
        Uniform in (0, 1) giving the angle ``2 pi u1``.

    Returns
    -------
    z0, z1 : float
        ``r cos(2 pi u1)``, ``r sin(2 pi u1)``.
    """
    radius = math.sqrt(-2.0 * math.log(u0))
    angle = _TWO_PI * u1
    return radius * math.cos(angle), radius * math.sin(angle)


@njit(**KERNEL)
def normal4(
    seed: int, run: int, step: int, stream: int, block: int
) -> tuple[float, float, float, float]:
    """Four independent standard normals from one Philox4x64-10 block.

    Counter ``(step, block, stream, run)``, key ``(seed, KEY1)``; the four words become
    uniforms by :func:`uniform_open` and normals by :func:`box_muller` on ``(u0, u1)`` and
    ``(u2, u3)``. No argument check (compiled hot path): the callers guarantee the ranges.

    Parameters
    ----------
    seed : int
        Seed of the whole experiment, ``0 <= seed < 2**63`` (first key word).
    run : int
        Monte Carlo run number, ``>= 0`` (counter word 3).
    step : int
        Time step within the run, ``>= 0`` (counter word 0).
    stream : int
        Independent stream of the step (e.g. one per noise source), ``>= 0`` (counter word 2).
    block : int
        Group of four normals within the stream, ``>= 0`` (counter word 1).

    Returns
    -------
    z0, z1, z2, z3 : float
        Normals ``4 * block`` to ``4 * block + 3`` of the ``(seed, run, step, stream)``
        sequence.
    """
    r0, r1, r2, r3 = philox4x64(
        np.uint64(step),
        np.uint64(block),
        np.uint64(stream),
        np.uint64(run),
        np.uint64(seed),
        KEY1,
    )
    z0, z1 = box_muller(uniform_open(r0), uniform_open(r1))
    z2, z3 = box_muller(uniform_open(r2), uniform_open(r3))
    return z0, z1, z2, z3


@njit(**KERNEL)
def normal(seed: int, run: int, step: int, stream: int, index: int) -> float:
    """The ``index``-th standard normal of the ``(seed, run, step, stream)`` sequence.

    Component ``index % 4`` of :func:`normal4` of block ``index // 4``: a pure function of its
    arguments. Drawing several components of one block this way repeats the Philox call; use
    :func:`normal4` for groups of four.

    Parameters
    ----------
    seed : int
        Seed, ``0 <= seed < 2**63``.
    run : int
        Monte Carlo run, ``>= 0``.
    step : int
        Time step, ``>= 0``.
    stream : int
        Stream within the step, ``>= 0``.
    index : int
        Position in the sequence, ``>= 0``.

    Returns
    -------
    float
        A standard normal.
    """
    z = normal4(seed, run, step, stream, index // 4)
    return z[index % 4]


@njit(**KERNEL)
def fill_row(seed: int, run: int, step: int, stream: int, out: NDArray[np.float64]) -> None:
    """``out[j] = normal(seed, run, step, stream, j)`` for a 1-D ``out``, one
    :func:`normal4` call per four entries."""
    width = out.shape[0]
    for b in range((width + 3) // 4):
        z = normal4(seed, run, step, stream, b)
        j0 = 4 * b
        for c in range(min(4, width - j0)):
            out[j0 + c] = z[c]


@njit(cache=True, parallel=True)
def _fill_normals(out: NDArray[np.float64], seed: int, first_run: int, stream: int) -> None:
    """``out[i, k, j] = normal(seed, first_run + i, k, stream, j)``, in parallel over runs."""
    runs, steps, _ = out.shape
    for i in prange(runs):
        for k in range(steps):
            fill_row(seed, first_run + i, k, stream, out[i, k])


def _check_int(name: str, value: object, low: int, high: int) -> int:
    """``value`` as a Python int in ``[low, high)``, else a ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ParameterError(
            f"{name} must be an integer in [{low}, {high}), got {value!r} "
            f"of type {type(value).__name__}"
        )
    number = int(value)
    if not low <= number < high:
        raise ParameterError(f"{name} must be an integer in [{low}, {high}), got {number}")
    return number


def normals(
    seed: int, runs: int, steps: int, width: int, stream: int, first_run: int = 0
) -> NDArray[np.float64]:
    """Standard normals of runs ``first_run .. first_run + runs - 1``, steps and components.

    ``out[i, k, j] = normal(seed, first_run + i, k, stream, j)``: the numbers of a run depend
    only on its number, never on ``runs``, ``first_run`` or the thread count, so any batch or
    chunking of runs reproduces the same values bit for bit.

    Parameters
    ----------
    seed : int
        Seed of the experiment, ``0 <= seed < 2**63``.
    runs : int
        Number of Monte Carlo runs, ``>= 0``.
    steps : int
        Number of time steps per run, ``>= 0``.
    width : int
        Number of normals per step (e.g. the noise dimension), ``>= 0``.
    stream : int
        Stream, ``0 <= stream < 2**63``: different streams are independent.
    first_run : int, optional
        Number of the first run, ``>= 0`` with ``first_run + runs <= 2**63`` (default 0).

    Returns
    -------
    ndarray of float64, shape (runs, steps, width)
        The normals.

    Raises
    ------
    ValueError
        If an argument is not an integer or out of its range; the message names it.
    """
    seed = _check_int("seed", seed, 0, _INT64_LIMIT)
    runs = _check_int("runs", runs, 0, _INT64_LIMIT)
    steps = _check_int("steps", steps, 0, _INT64_LIMIT)
    width = _check_int("width", width, 0, _INT64_LIMIT)
    stream = _check_int("stream", stream, 0, _INT64_LIMIT)
    first_run = _check_int("first_run", first_run, 0, _INT64_LIMIT - max(runs - 1, 0))
    out = np.empty((runs, steps, width), dtype=np.float64)
    if out.size:
        _fill_normals(out, seed, first_run, stream)
    return out
