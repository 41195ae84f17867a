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
"""

from __future__ import annotations

from typing import Any

KERNEL: dict[str, Any] = {"cache": True, "_nrt": False}  # _nrt is not in numba's njit signature
"""numba.njit options of a non-allocating kernel."""
