"""How the kernels are compiled.

``KERNEL`` is the option set of every kernel that never allocates (road evaluation and
projection, the steering laws, the vehicle models, the random numbers, the UKF's Cholesky
factor, the metrics' helpers): cached on disk and compiled *without numba's reference
counting* (``_nrt=False``). With reference counting on, numba increments and decrements the
count of every array argument (a road table carries one) on entry to and exit from each call
that LLVM does not inline, with atomic operations: about 35 ns per call with three array
arguments, measured on the 2-core machine, which made a closed-loop step 1.7x to 1.8x slower.
A kernel compiled this way cannot allocate an array: numba refuses to compile one that tries,
so the option cannot hide a leak. The functions that allocate (the loop's buffers, the UKF's
sigma points, the metrics' work array) keep the default.

:class:`BatchKernel` compiles a batch loop of the public road and controller queries twice,
for one core and for all, and chooses by the batch's size.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

from numba import njit

KERNEL: dict[str, Any] = {"cache": True, "_nrt": False}  # _nrt is not in numba's njit signature
"""numba.njit options of a non-allocating kernel."""

PARALLEL_MIN = 2048
"""Smallest batch that :class:`BatchKernel` runs on several cores: starting numba's threads
costs about 20 us on an idle machine and milliseconds on a busy one (each worker thread must
be scheduled), more than a few thousand road queries take on one core."""


def _named(function: Callable[..., Any], name: str) -> Callable[..., Any]:
    """A copy of ``function`` under another name: numba's on-disk cache is keyed by the
    function's name and line, so two compilations of one function (serial and parallel)
    need two names, or one would load the other's machine code."""
    copy = types.FunctionType(
        function.__code__, function.__globals__, name, function.__defaults__, function.__closure__
    )
    copy.__qualname__ = name
    copy.__doc__ = function.__doc__
    return copy


class BatchKernel:
    """A batch loop (``numba.prange`` over its items) compiled twice, on one core and on
    all, called on one core below :data:`PARALLEL_MIN` items.

    Parameters
    ----------
    function : callable
        The loop, written once; ``prange`` is ``range`` in the serial compilation.
    **options
        More ``numba.njit`` options of both compilations (``_nrt=False``: :data:`KERNEL`'s).
    """

    def __init__(self, function: Callable[..., Any], **options: Any) -> None:
        name = function.__name__
        self.serial = njit(cache=True, **options)(_named(function, f"{name}_serial"))
        self.parallel = njit(cache=True, parallel=True, **options)(
            _named(function, f"{name}_parallel")
        )

    def __call__(self, items: int, *args: Any) -> None:
        """Run the loop over ``items`` items on ``args``."""
        (self.parallel if items >= PARALLEL_MIN else self.serial)(*args)
