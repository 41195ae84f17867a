"""Fast closed-loop simulation with numba, with the same numbers as :mod:`utpp.simulate`.

:func:`simulate_fast` runs PP and UTPP on :class:`~utpp.roads.Line` and
:class:`~utpp.roads.Circle` roads with both vehicle models, with and without
:class:`~utpp.noise.PaperNoise`, with the optional steering limit, and returns either the
trajectories (a :class:`~utpp.simulate.SimulationResult`) or, streaming, the per-run
metrics (a :class:`~utpp.metrics.RunMetrics`). Each run is simulated independently inside a
compiled kernel; blocks of runs are spread over the cores with ``numba.prange``. Run ``k``
therefore depends neither on the batch size, nor on the chunk size, nor on the number of
threads.

Bit-for-bit agreement with the reference
----------------------------------------
The kernels repeat the reference's arithmetic operation by operation: same formulas, same
operand order, same fallback rule, no fast-math, no FMA contraction. This is necessary: the
UT mean ``v0 + W_i sum (v_i - v0)`` multiplies rounding differences by
``W_i = 1 / (6 alpha^2)`` (1.7e5 for ``alpha = 0.001``), so one ulp in a sigma-point angle
becomes ~1e-11 rad of steering, and in closed loop a one-ulp difference in a pose does too.
For UTPP, "equal to 1e-12" means "equal bit for bit".

*Elementary functions.* numpy evaluates ``tan``, ``arctan`` and ``arctan2`` with SVML on
CPUs with AVX-512; SVML differs from the C library by one ulp for ~1 % of the arguments.
The kernels call numpy's own float64 inner loops (the function pointers stored in the ufunc
objects) on contiguous buffers batched over a block of runs and sigma points. Functions
for which numpy uses the C library (``sin``, ``cos``; ``hypot``, for which the kernels
carry a copy of glibc's algorithm) are evaluated inline. Every choice is checked at first
use against numpy on a probe set; :func:`math_backend` reports it.

*Random numbers.* The draws are numpy's: run ``k`` uses
``PCG64(SeedSequence(seed, spawn_key=(k,)))`` and ``Generator.standard_normal``, as
:func:`utpp.simulate.run_normals`. The kernels hash the seed sequence themselves, set the
PCG64 state of a private ``bitgen_t`` and call numpy's exported C function
``random_standard_normal_fill`` (the function behind ``Generator.standard_normal``), one
block of runs at a time, in parallel and without the GIL. This path is verified against
``run_normals`` at first use; if numpy's internals ever change, the engine falls back to
drawing in Python (one reused bit generator given each run's state: the same numbers),
chunk by chunk.

*Noise product.* ``z @ S.T`` in :meth:`PaperNoise.apply` is a BLAS product. For the paper's
diagonal covariance it is exact in any order. For a full factor the kernels use the fused
multiply-add chain of the OpenBLAS gemm kernel (row ``j``:
``fma(z2, S_j2, fma(z1, S_j1, z0 S_j0))``), which is what numpy does here for two runs or
more. (For a single run numpy uses gemv, in another order: the reference's run ``k`` is not
bit-independent of the batch size for a full noise factor, while the engine's is.)

*Metrics.* With ``keep_trajectories=False`` sums are compensated (Neumaier) instead of
numpy's pairwise sums (agreement to ~1 ulp), and the 95th percentile is exact (each run's
``|e_k|`` are held while the run is simulated and selected with numpy's ``"linear"`` rule).
"""

from __future__ import annotations

import ctypes
import math
import threading
from typing import TypeAlias

import numpy as np
import numpy.random._generator as _np_generator
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import ArrayLike, NDArray

from utpp.controllers.pure_pursuit import PurePursuit
from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit
from utpp.frames import as_poses, wrap_angle
from utpp.metrics import RunMetrics
from utpp.noise import PaperNoise
from utpp.roads.circle import Circle
from utpp.roads.line import Line
from utpp.simulate import SimulationResult, run_normals
from utpp.vehicle import Vehicle

__all__ = [
    "FastResult",
    "UnsupportedError",
    "math_backend",
    "run_normals_fast",
    "simulate_fast",
    "steer_one_args",
    "utpp_steer_one",
]

FastResult: TypeAlias = SimulationResult | RunMetrics
"""What :func:`simulate_fast` returns: the trajectories, or the per-run metrics only."""


class UnsupportedError(ValueError):
    """The engine has no kernel for this road, controller, vehicle or noise type.

    A :class:`ValueError`; callers can catch it and use :func:`utpp.simulate.simulate`.
    """


# ----------------------------------------------------------------------------- constants

_LINE, _CIRCLE = 0, 1
_PAPER, _EXACT = 0, 1
_F_SIN, _F_COS, _F_TAN, _F_ATAN, _F_ATAN2, _F_HYPOT = 0, 1, 2, 3, 4, 5
_FUNCTIONS = (
    ("sin", np.sin),
    ("cos", np.cos),
    ("tan", np.tan),
    ("arctan", np.arctan),
    ("arctan2", np.arctan2),
    ("hypot", np.hypot),
)
# Function table modes (column 0): > 0 address of numpy's loop, 0 C library, -1 own hypot.
_OWN = -1
_EPS = float(np.finfo(np.float64).eps)  # np.sinc replaces x == 0 by eps
_TWO_PI = 2.0 * math.pi
_LANES = 64  # runs per block: one call of a numpy loop covers 7 * 64 sigma points

# metrics accumulator rows (float): Neumaier sum/compensation pairs, maxima, previous steer
_A_E2, _A_PSI, _A_D2, _A_R2, _A_MAXE, _A_MAXPSI, _A_PREV = 0, 2, 4, 6, 8, 9, 10
_N_ACC = 11
# metrics output columns (float)
_M_RMS_E, _M_MAX_E, _M_P95, _M_MEAN_PSI, _M_MAX_PSI = 0, 1, 2, 3, 4
_M_RMS_D, _M_RMS_RATE, _M_SETTLE, _M_OUTSIDE = 5, 6, 7, 8
_N_METRICS = 9

# ----------------------------------------------------------------------------- intrinsics


def _loop_codegen(n_arrays: int):
    """LLVM code that calls a numpy inner loop ``f(char **args, npy_intp *dims,
    npy_intp *steps, void *data)`` on ``n_arrays`` contiguous float64 buffers."""

    def codegen(context, builder, signature, args):
        fptr, fdata, n = args[:3]
        i8p = ir.IntType(8).as_pointer()
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(
            ir.VoidType(), [i8p.as_pointer(), i64.as_pointer(), i64.as_pointer(), i8p]
        )
        argv = cgutils.alloca_once(builder, i8p, size=n_arrays)
        steps = cgutils.alloca_once(builder, i64, size=n_arrays)
        dims = cgutils.alloca_once(builder, i64, size=1)
        for j, p in enumerate(args[3:]):
            builder.store(builder.inttoptr(p, i8p), builder.gep(argv, [ir.Constant(i64, j)]))
            builder.store(ir.Constant(i64, 8), builder.gep(steps, [ir.Constant(i64, j)]))
        builder.store(n, dims)
        func = builder.inttoptr(fptr, fnty.as_pointer())
        builder.call(func, [argv, dims, steps, builder.inttoptr(fdata, i8p)])
        return context.get_dummy_value()

    return codegen


@intrinsic
def _call_loop_1(typingctx, fptr, fdata, n, src, dst):
    """``dst[:n] = f(src[:n])`` with a unary numpy loop (addresses as integers)."""
    return types.void(types.int64, types.int64, types.int64, src, dst), _loop_codegen(2)


@intrinsic
def _call_loop_2(typingctx, fptr, fdata, n, a, b, dst):
    """``dst[:n] = f(a[:n], b[:n])`` with a binary numpy loop (addresses as integers)."""
    return types.void(types.int64, types.int64, types.int64, a, b, dst), _loop_codegen(3)


@intrinsic
def _call_fill(typingctx, fptr, bitgen, n, dst):
    """``random_standard_normal_fill(bitgen_t *bitgen, npy_intp n, double *dst)``."""

    def codegen(context, builder, signature, args):
        fp, bg, count, out = args
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, ir.IntType(64), ir.DoubleType().as_pointer()])
        func = builder.inttoptr(fp, fnty.as_pointer())
        builder.call(
            func,
            [
                builder.inttoptr(bg, i8p),
                count,
                builder.inttoptr(out, ir.DoubleType().as_pointer()),
            ],
        )
        return context.get_dummy_value()

    return types.void(types.int64, bitgen, types.int64, dst), codegen


@intrinsic
def _fma(typingctx, a, b, c):
    """Fused multiply-add ``a * b + c`` with a single rounding (``llvm.fma``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


# ----------------------------------------------------------------------------- scalar math

_H_SCALE = 2.0**-600
_H_LARGE = 2.0**511
_H_TINY = 2.0**-511
_H_EPS = 2.0**-54


@njit(cache=True, error_model="numpy")
def _hypot_kernel(ax, ay):
    """glibc's hypot kernel for ``ax >= ay >= 0`` (sqrt, then one correction step)."""
    h = math.sqrt(ax * ax + ay * ay)
    if h <= 2.0 * ay:
        delta = h - ay
        t1 = ax * (2.0 * delta - ax)
        t2 = (delta - 2.0 * (ax - ay)) * delta
    else:
        delta = h - ax
        t1 = 2.0 * delta * (ax - 2.0 * ay)
        t2 = (4.0 * delta - ay) * ay + delta * delta
    return h - (t1 + t2) / (2.0 * h)


@njit(cache=True, error_model="numpy")
def _own_hypot(x, y):
    """glibc's ``hypot`` (2.35 and later, without FMA), operation for operation."""
    if not (math.isfinite(x) and math.isfinite(y)):
        if math.isinf(x) or math.isinf(y):
            return math.inf
        return x + y
    x = abs(x)
    y = abs(y)
    ax = y if x < y else x
    ay = x if x < y else y
    if ax > _H_LARGE:
        if ay <= ax * _H_EPS:
            return ax + ay
        return _hypot_kernel(ax * _H_SCALE, ay * _H_SCALE) / _H_SCALE
    if ay < _H_TINY:
        if ax >= ay / _H_EPS:
            return ax + ay
        return _hypot_kernel(ax / _H_SCALE, ay / _H_SCALE) * _H_SCALE
    if ay <= ax * _H_EPS:
        return ax + ay
    return _hypot_kernel(ax, ay)


@njit(cache=True, error_model="numpy")
def _vec_hypot(a, b, dst, n):
    """``dst[:n] = hypot(a[:n], b[:n])`` with :func:`_own_hypot`.

    The common case (finite, no scaling, ``ay > ax 2^-54``) is computed branch-free, so that
    the loop vectorizes; the same operations, with both branches of the kernel evaluated and
    one selected. Any other element sends the whole call to the scalar function.
    """
    bad = 0
    for j in range(n):
        x = abs(a[j])
        y = abs(b[j])
        ax = max(x, y)
        ay = min(x, y)
        h = math.sqrt(ax * ax + ay * ay)
        d1 = h - ay
        d2 = h - ax
        low = h <= 2.0 * ay
        t1 = ax * (2.0 * d1 - ax) if low else 2.0 * d2 * (ax - 2.0 * ay)
        t2 = (d1 - 2.0 * (ax - ay)) * d1 if low else (4.0 * d2 - ay) * ay + d2 * d2
        dst[j] = h - (t1 + t2) / (2.0 * h)
        bad += np.int64(not ((ay >= _H_TINY) & (ax <= _H_LARGE) & (ay > ax * _H_EPS)))
    if bad:
        for j in range(n):
            dst[j] = _own_hypot(a[j], b[j])


@njit(cache=True, error_model="numpy")
def _mod_2pi(x):
    """``x % (2 pi)`` with numpy's (and Python's) floor-modulo semantics.

    For ``|x| < 2 pi`` the C ``fmod`` is exact and returns ``x``, so the result is ``x`` or
    ``x + 2 pi``, computed here without calling ``fmod``.
    """
    if 0.0 < x < _TWO_PI:
        return x
    if -_TWO_PI < x < 0.0:
        return x + _TWO_PI
    return x % _TWO_PI


@njit(cache=True, error_model="numpy")
def _wrap(a):
    """``utpp.frames.wrap_angle``: ``(a + pi) % (2 pi) - pi``."""
    return _mod_2pi(a + math.pi) - math.pi


# ----------------------------------------------------------------------------- vector math


@njit(cache=True, error_model="numpy")
def _vec1(fns, fid, src, dst, n):
    """``dst[:n] = f(src[:n])`` for a unary function (numpy loop or C library)."""
    fptr = fns[fid, 0]
    if fptr > 0:
        _call_loop_1(fptr, fns[fid, 1], n, src.ctypes.data, dst.ctypes.data)
        return
    last_x = 0.0
    last_y = 0.0
    for j in range(n):
        x = src[j]
        # Sigma points often share a value: reuse the last result (never for +-0).
        if j == 0 or x != last_x or x == 0.0:
            if fid == _F_SIN:
                last_y = math.sin(x)
            elif fid == _F_COS:
                last_y = math.cos(x)
            elif fid == _F_TAN:
                last_y = math.tan(x)
            else:
                last_y = math.atan(x)
            last_x = x
        dst[j] = last_y


@njit(cache=True, error_model="numpy")
def _vsincos(fns, src, s_out, c_out, n):
    """``s_out[:n], c_out[:n] = sin(src[:n]), cos(src[:n])``."""
    if fns[_F_SIN, 0] > 0 or fns[_F_COS, 0] > 0:
        _vec1(fns, _F_SIN, src, s_out, n)
        _vec1(fns, _F_COS, src, c_out, n)
        return
    last_x = 0.0
    last_s = 0.0
    last_c = 0.0
    for j in range(n):
        x = src[j]
        if j == 0 or x != last_x or x == 0.0:
            last_s = math.sin(x)  # sin and cos of one value: one sincos call
            last_c = math.cos(x)
            last_x = x
        s_out[j] = last_s
        c_out[j] = last_c


@njit(cache=True, error_model="numpy")
def _vec2(fns, fid, a, b, dst, n):
    """``dst[:n] = f(a[:n], b[:n])`` for ``arctan2`` or ``hypot``."""
    fptr = fns[fid, 0]
    if fptr > 0:
        _call_loop_2(fptr, fns[fid, 1], n, a.ctypes.data, b.ctypes.data, dst.ctypes.data)
    elif fid == _F_ATAN2:
        for j in range(n):
            dst[j] = math.atan2(a[j], b[j])
    elif fptr == _OWN:
        _vec_hypot(a, b, dst, n)
    else:
        for j in range(n):
            dst[j] = math.hypot(a[j], b[j])


@njit(cache=True, error_model="numpy")
def _probe_kernel(fns, fid, a, b):
    """Evaluate function ``fid`` with the table ``fns`` one element at a time."""
    out = np.empty_like(a)
    one_a, one_b, res, res2 = np.empty(1), np.empty(1), np.empty(1), np.empty(1)
    for j in range(a.size):
        one_a[0] = a[j]
        one_b[0] = b[j]
        if fid <= _F_COS:  # sin, cos
            _vsincos(fns, one_a, res, res2, 1)
            if fid == _F_COS:
                res[0] = res2[0]
        elif fid >= _F_ATAN2:
            _vec2(fns, fid, one_a, one_b, res, 1)
        else:
            _vec1(fns, fid, one_a, res, 1)
        out[j] = res[0]
    return out


# ----------------------------------------------------------------------------- backend


class _UFuncHead(ctypes.Structure):
    """The leading fields of numpy's public ``PyUFuncObject`` (numpy/ufuncobject.h)."""

    _fields_ = (
        ("ob_refcnt", ctypes.c_ssize_t),
        ("ob_type", ctypes.c_void_p),
        ("nin", ctypes.c_int),
        ("nout", ctypes.c_int),
        ("nargs", ctypes.c_int),
        ("identity", ctypes.c_int),
        ("functions", ctypes.POINTER(ctypes.c_void_p)),
        ("data", ctypes.POINTER(ctypes.c_void_p)),
        ("ntypes", ctypes.c_int),
        ("reserved1", ctypes.c_int),
        ("name", ctypes.c_char_p),
        ("types", ctypes.POINTER(ctypes.c_char)),
    )


_LOOP_TYPE = ctypes.CFUNCTYPE(
    None,
    ctypes.POINTER(ctypes.c_void_p),
    ctypes.POINTER(ctypes.c_ssize_t),
    ctypes.POINTER(ctypes.c_ssize_t),
    ctypes.c_void_p,
)


def _float64_loop(ufunc: np.ufunc, probe: list[NDArray[np.float64]]) -> tuple[int, int]:
    """Address and data of numpy's float64 inner loop of ``ufunc``, checked to reproduce
    the ufunc on ``probe`` bit for bit; ``(0, 0)`` if there is none."""
    head = _UFuncHead.from_address(id(ufunc))
    if (head.nin, head.nout, head.nargs) != (ufunc.nin, ufunc.nout, ufunc.nargs):
        return 0, 0
    if head.ntypes != ufunc.ntypes or head.name != ufunc.__name__.encode():
        return 0, 0
    nargs = head.nargs
    code = np.dtype(np.float64).num
    expected = ufunc(*probe)
    for i in range(head.ntypes):
        if any(ord(head.types[i * nargs + j]) != code for j in range(nargs)):
            continue
        fptr = head.functions[i] or 0
        fdata = (head.data[i] or 0) if head.data else 0
        if not fptr:
            continue
        out = np.empty_like(probe[0])
        arrays = [*probe, out]
        argv = (ctypes.c_void_p * nargs)(*(a.ctypes.data for a in arrays))
        steps = (ctypes.c_ssize_t * nargs)(*([8] * nargs))
        dims = (ctypes.c_ssize_t * 1)(out.size)
        _LOOP_TYPE(fptr)(argv, dims, steps, fdata or None)
        if np.array_equal(out, expected):
            return int(fptr), int(fdata)
    return 0, 0


def _probe_values() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    rng = np.random.default_rng(20240613)
    a = np.concatenate(
        [
            rng.uniform(-0.7, 0.7, 1 << 15),
            rng.uniform(-4.0, 4.0, 1 << 15),
            rng.uniform(-60.0, 60.0, 1 << 14),
            rng.standard_normal(1 << 14) * 1e-3,
            rng.standard_normal(1 << 12) * 1e-170,
            rng.standard_normal(1 << 12) * 1e170,
            [0.0, -0.0, 1e-300, 0.5, 1.0, 2.0, math.pi / 2, math.pi, 1e6, 3.0, 4.0],
        ]
    )
    b = np.roll(a, 12345) * rng.uniform(0.0, 2.0, a.size)
    return a, b


_BACKEND: dict[str, object] = {}
_BACKEND_LOCK = threading.Lock()


def _backend() -> dict[str, object]:
    """Function table and random-number setup, determined and verified at first use."""
    with _BACKEND_LOCK:
        if not _BACKEND:
            _BACKEND.update(_math_setup())
            _BACKEND.update(_rng_setup())
    return _BACKEND


def _math_setup() -> dict[str, object]:
    a, b = _probe_values()
    table = np.zeros((len(_FUNCTIONS), 2), dtype=np.int64)
    names: dict[str, str] = {}
    exact = True
    for fid, (name, ufunc) in enumerate(_FUNCTIONS):
        probe = [a, b] if ufunc.nin == 2 else [a]
        expected = ufunc(*probe)
        modes = [(_OWN, "glibc's algorithm, compiled in"), (0, "C library")]
        if name != "hypot":
            modes = modes[1:]
        for mode, label in modes:
            table[fid, 0] = mode
            if np.array_equal(_probe_kernel(table, fid, a, b), expected):
                names[name] = f"{label} (equal to numpy on the probe)"
                break
        else:
            fptr, fdata = _float64_loop(ufunc, probe)
            if fptr:
                table[fid] = (fptr, fdata)
                names[name] = "numpy's inner loop"
            else:  # pragma: no cover - only with an unexpected numpy build
                table[fid] = (0, 0)
                names[name] = "C library (differs from numpy by rounding)"
                exact = False
    table.setflags(write=False)
    return {"table": table, "names": names, "exact": exact}


def math_backend() -> dict[str, str]:
    """How the kernels evaluate each elementary function and draw the normal numbers.

    Returns
    -------
    dict of str to str
        For ``sin``, ``cos``, ``tan``, ``arctan``, ``arctan2``, ``hypot``: ``"numpy's inner
        loop"`` (numpy's compiled loop, called from the kernel), ``"C library"`` or
        ``"glibc's algorithm, compiled in"``, each checked against numpy. ``"normals"``:
        ``"in kernel"`` (numpy's ``random_standard_normal_fill`` called from the kernels)
        or ``"python"`` (:func:`run_normals_fast`). ``"exact"``: ``"yes"`` when every
        function reproduces numpy bit for bit.
    """
    backend = _backend()
    out = dict(backend["names"])  # type: ignore[arg-type]
    out["normals"] = "in kernel" if backend["rng"][0] else "python"  # type: ignore[index]
    out["exact"] = "yes" if backend["exact"] else "no"
    return out


# ----------------------------------------------------------------------------- random numbers
#
# SeedSequence (numpy/random/bit_generator.pyx) and PCG64 seeding (pcg64.c), reproduced:
# run k's entropy is the seed's 32-bit words padded with zeros to the pool size (4), then
# the words of k; mix_entropy hashes it into a pool of 4 words, generate_state(4, uint64)
# hashes the pool into 8 words = (initstate hi, lo, initseq hi, lo), and
# pcg_setseq_128_srandom_r sets inc = 2 initseq + 1, state = (inc + initstate) M + inc.

_INIT_A = 0x43B0D7E5
_MULT_A = 0x931E8875
_INIT_B = 0x8B51F9DD
_MULT_B = 0x58F38DED
_MIX_MULT_L = 0xCA01F9DD
_MIX_MULT_R = 0x4973F715
_M32 = 0xFFFFFFFF
_POOL = 4
_PCG_MULT_HI = 2549297995355413924
_PCG_MULT_LO = 4865540595714422341
_M128 = (1 << 128) - 1

_U_M32 = np.uint64(_M32)
_U16 = np.uint64(16)
_U32 = np.uint64(32)
_U63 = np.uint64(63)
_U1 = np.uint64(1)
_U0 = np.uint64(0)
_U_INIT_A = np.uint64(_INIT_A)
_U_MULT_A = np.uint64(_MULT_A)
_U_INIT_B = np.uint64(_INIT_B)
_U_MULT_B = np.uint64(_MULT_B)
_U_MIX_L = np.uint64(_MIX_MULT_L)
_U_MIX_R = np.uint64(_MIX_MULT_R)
_U_PCG_HI = np.uint64(_PCG_MULT_HI)
_U_PCG_LO = np.uint64(_PCG_MULT_LO)


def _uint32_words(n: int) -> list[int]:
    """Little-endian 32-bit words of an integer >= 0 (``[0]`` for 0), as numpy."""
    words = [n & _M32] if n == 0 else []
    while n > 0:
        words.append(n & _M32)
        n >>= 32
    return words


def _seed_words(seed: int) -> NDArray[np.uint64]:
    words = _uint32_words(int(seed))
    return np.array(words + [0] * (_POOL - len(words)), dtype=np.uint64)


@njit(cache=True)
def _hashmix(value, hc):
    """SeedSequence's ``hashmix`` on uint32 values held in uint64 (returns the new hash)."""
    value = value ^ hc
    hc = (hc * _U_MULT_A) & _U_M32
    value = (value * hc) & _U_M32
    return value ^ (value >> _U16), hc


@njit(cache=True)
def _mix(x, y):
    """SeedSequence's ``mix`` on uint32 values held in uint64."""
    r = (_U_MIX_L * x - _U_MIX_R * y) & _U_M32
    return r ^ (r >> _U16)


@njit(cache=True)
def _mul64(a, b):
    """Full 128-bit product of two uint64, as (hi, lo)."""
    a0, a1 = a & _U_M32, a >> _U32
    b0, b1 = b & _U_M32, b >> _U32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _U32) + (p01 & _U_M32) + (p10 & _U_M32)
    lo = (p00 & _U_M32) | (mid << _U32)
    hi = p11 + (p01 >> _U32) + (p10 >> _U32) + (mid >> _U32)
    return hi, lo


@njit(cache=True)
def _pcg_state(base, key, ent, out):
    """``out = (state lo, state hi, inc lo, inc hi)`` of
    ``PCG64(SeedSequence(seed, spawn_key=(key,)))``; ``base`` holds the seed's words."""
    n = base.size
    for i in range(n):
        ent[i] = base[i]
    k = np.uint64(key)
    if k == _U0:
        ent[n] = _U0
        n += 1
    while k > _U0:
        ent[n] = k & _U_M32
        n += 1
        k = k >> _U32
    pool = np.empty(_POOL, dtype=np.uint64)
    hc = _U_INIT_A
    for i in range(_POOL):
        pool[i], hc = _hashmix(ent[i], hc)
    for i_src in range(_POOL):
        for i_dst in range(_POOL):
            if i_src != i_dst:
                h, hc = _hashmix(pool[i_src], hc)
                pool[i_dst] = _mix(pool[i_dst], h)
    for i_src in range(_POOL, n):
        for i_dst in range(_POOL):
            h, hc = _hashmix(ent[i_src], hc)
            pool[i_dst] = _mix(pool[i_dst], h)
    hb = _U_INIT_B
    words = np.empty(8, dtype=np.uint64)
    for i in range(8):
        v = pool[i % _POOL] ^ hb
        hb = (hb * _U_MULT_B) & _U_M32
        v = (v * hb) & _U_M32
        words[i] = v ^ (v >> _U16)
    s_hi, s_lo = words[0] | (words[1] << _U32), words[2] | (words[3] << _U32)
    q_hi, q_lo = words[4] | (words[5] << _U32), words[6] | (words[7] << _U32)
    inc_hi, inc_lo = (q_hi << _U1) | (q_lo >> _U63), (q_lo << _U1) | _U1
    t_lo = inc_lo + s_lo
    t_hi = inc_hi + s_hi + (_U1 if t_lo < inc_lo else _U0)
    p_hi, p_lo = _mul64(t_lo, _U_PCG_LO)
    p_hi = p_hi + t_hi * _U_PCG_LO + t_lo * _U_PCG_HI
    st_lo = p_lo + inc_lo
    st_hi = p_hi + inc_hi + (_U1 if st_lo < p_lo else _U0)
    out[0], out[1], out[2], out[3] = st_lo, st_hi, inc_lo, inc_hi


@njit(cache=True)
def _draw_runs(rng, key0, count, steps, dst, row0):
    """Fill ``dst[row0 + i]`` (``steps * 3`` draws) for runs ``key0 + i``, ``i < count``.

    A private ``bitgen_t`` (words 0-4: state pointer and numpy's PCG64 functions), its
    ``pcg64_state`` (words 6-7) and the 128-bit state and increment (words 8-11, 16-byte
    aligned) live in one array; numpy's ``random_standard_normal_fill`` draws from it.
    """
    base, fill, fnptrs = rng[1], rng[2], rng[3]
    mem = np.zeros(14, dtype=np.uint64)
    addr = np.int64(mem.ctypes.data)  # addresses as int64: no uint64/int64 mixing
    off = ((16 - addr % 16) % 16) // 8
    a0 = addr + off * 8
    mem[off + 0] = a0 + 48  # bitgen_t.state -> pcg64_state
    for j in range(4):  # next_uint64, next_uint32, next_double, next_raw
        mem[off + 1 + j] = fnptrs[j]
    mem[off + 6] = a0 + 64  # pcg64_state.pcg_state -> (state, inc)
    mem[off + 7] = 0  # has_uint32 = 0, uinteger = 0
    ent = np.empty(base.size + 2, dtype=np.uint64)
    st = np.empty(4, dtype=np.uint64)
    for i in range(count):
        _pcg_state(base, key0 + i, ent, st)
        for j in range(4):
            mem[off + 8 + j] = st[j]
        mem[off + 7] = 0
        _call_fill(fill, a0, steps * 3, dst[row0 + i].ctypes.data)


@njit(cache=True, parallel=True)
def _draw_parallel(rng, key0, runs, steps, dst):
    """:func:`_draw_runs` for ``runs`` runs, blocks of runs in parallel."""
    nblocks = (runs + _LANES - 1) // _LANES
    for b in prange(nblocks):
        r0 = b * _LANES
        _draw_runs(rng, key0 + r0, min(_LANES, runs - r0), steps, dst, r0)


def _pcg64_states(seed: int, keys: NDArray[np.int64]) -> list[tuple[int, int]]:
    """PCG64 ``(state, inc)`` of ``PCG64(SeedSequence(seed, spawn_key=(k,)))`` per key."""
    base = _seed_words(seed)
    ent = np.empty(base.size + 2, dtype=np.uint64)
    st = np.empty(4, dtype=np.uint64)
    out = []
    for k in keys.tolist():
        _pcg_state(base, k, ent, st)
        lo_s, hi_s, lo_i, hi_i = st.tolist()
        out.append(((hi_s << 64) | lo_s, (hi_i << 64) | lo_i))
    return out


def _fill_normals(states: list[tuple[int, int]], out: NDArray[np.float64]) -> None:
    bg = np.random.PCG64(0)
    gen = np.random.Generator(bg)
    for i, (state, inc) in enumerate(states):
        bg.state = {
            "bit_generator": "PCG64",
            "state": {"state": state, "inc": inc},
            "has_uint32": 0,
            "uinteger": 0,
        }
        gen.standard_normal(out=out[i])


def _rng_setup() -> dict[str, object]:
    """Find numpy's ``random_standard_normal_fill`` and PCG64 functions, and check that
    the kernels' draws equal :func:`utpp.simulate.run_normals`."""
    off = (False, _seed_words(0), 0, np.zeros(4, dtype=np.uint64))
    try:
        lib = ctypes.CDLL(_np_generator.__file__)
        fill = ctypes.cast(lib.random_standard_normal_fill, ctypes.c_void_p).value
        bg = np.random.PCG64(0)
        words = (ctypes.c_uint64 * 5).from_address(bg.ctypes.bit_generator.value)
        fnptrs = np.array(list(words)[1:5], dtype=np.uint64)
    except (OSError, AttributeError, TypeError, ValueError):  # pragma: no cover
        return {"rng": off}
    if not fill or not np.all(fnptrs):  # pragma: no cover
        return {"rng": off}
    for seed, key0 in ((0, 0), (12345, 7), (2**70 + 3, 2**33 - 2)):
        rng = (True, _seed_words(seed), int(fill), fnptrs)
        got = np.empty((3, 5, 3))
        _draw_runs(rng, key0, 3, 5, got, 0)
        if not np.array_equal(got, run_normals(seed, 3, 5, key0)):  # pragma: no cover
            return {"rng": off}
    return {"rng": (True, _seed_words(0), int(fill), fnptrs)}


def run_normals_fast(
    seed: int,
    runs: int,
    steps: int,
    first_run: int = 0,
    *,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The same draws as :func:`utpp.simulate.run_normals`, faster.

    Run ``k`` draws from ``PCG64(SeedSequence(seed, spawn_key=(k,)))`` with numpy's
    ``standard_normal``. The seed sequences are hashed in compiled code and the runs are
    filled in parallel by numpy's C function (see the module docstring); without that path,
    one reused bit generator is given each run's state.

    Parameters
    ----------
    seed, runs, steps, first_run
        As :func:`utpp.simulate.run_normals`.
    out : ndarray, shape (runs, steps, 3), optional
        C-contiguous float64 array to fill.

    Returns
    -------
    ndarray, shape (runs, steps, 3)
    """
    if out is None:
        out = np.empty((runs, steps, 3))
    if out.shape != (runs, steps, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {(runs, steps, 3)}")
    if runs == 0 or steps == 0:
        return out
    _check_keys(first_run, runs)
    rng = _backend()["rng"]
    if rng[0]:  # type: ignore[index]
        rng = (True, _seed_words(seed), rng[2], rng[3])  # type: ignore[index]
        _draw_parallel(rng, int(first_run), int(runs), int(steps), out)
    else:  # pragma: no cover - only when numpy's C function cannot be used
        keys = np.arange(first_run, first_run + runs, dtype=np.int64)
        _fill_normals(_pcg64_states(seed, keys), out)
    return out


# ----------------------------------------------------------------------------- kernels
#
# Parameter tuples passed to the kernels:
#   road = (kind, rp)   rp = (x0, y0, heading, cos h, sin h) or (xc, yc, R, sense, sense pi/2)
#   ctrl = (npts, offs, w, two_l, d, lim)   1 (PP) or 7 (UTPP) points, sigma offsets (6, 3),
#          W_i, 2 L_V, look-ahead distance, steering limit
#   veh  = (model, step, wheelbase)   step = v T
#   nz   = (noise_on, factor (3, 3), lateral_limit)
#   rng  = (in_kernel, seed words, address of random_standard_normal_fill, PCG64 functions)
#          with key0 = index of the chunk's first run
#   outs = (poses, steer, fallback) of the chunk (keep_trajectories) or empty arrays
#   mets = (settle_band, lane_half_width, dt, floats (runs, 9), settled, fallback count)


@njit(cache=True, error_model="numpy")
def _steer_lanes(road, fns, ctrl, nb, px, py, pyaw, buf, fbk, steer, fbl):
    """Steering of ``nb`` poses: PP (``npts == 1``) or UTPP (``npts == 7``).

    Same operations as ``SigmaPoints.points``, ``Line/Circle.lookahead``, ``pursuit_angle``,
    ``SigmaPoints.mean`` and ``PurePursuit.limit``, one buffer row per intermediate.
    """
    kind, rp = road
    npts, offs, w, two_l, d, lim = ctrl
    sx, sy, syaw, sc, ss = buf[0], buf[1], buf[2], buf[3], buf[4]
    tx, ty, cxb, cyb, ccb, argb, angb = buf[5], buf[6], buf[7], buf[8], buf[9], buf[10], buf[11]
    m = 0
    for lane in range(nb):
        x, y, yaw = px[lane], py[lane], pyaw[lane]
        if npts == 1:
            sx[m], sy[m], syaw[m] = x, y, yaw
            m += 1
        else:
            # X_0 = X + 0 and X_0 +- sqrt(L + lambda) S_j, as in SigmaPoints.points
            sx[m], sy[m], syaw[m] = x + 0.0, y + 0.0, yaw + 0.0
            m += 1
            for i in range(npts - 1):
                sx[m], sy[m], syaw[m] = x + offs[i, 0], y + offs[i, 1], yaw + offs[i, 2]
                m += 1
    _vsincos(fns, syaw, ss, sc, m)
    dd = d * d
    if kind == _LINE:
        x0, y0, ch, sh = rp[0], rp[1], rp[3], rp[4]
        for j in range(m):
            c, s = sc[j], ss[j]
            dx, dy = x0 - sx[j], y0 - sy[j]
            qx, qy = c * dx + s * dy, -s * dx + c * dy
            ux, uy = ch * c + sh * s, sh * c - ch * s
            off = ux * qy - uy * qx
            disc = dd - off * off
            fbk[j] = disc < 0.0
            root = math.sqrt(0.0 if disc < 0.0 else disc)
            tx[j] = -off * uy + root * ux
            ty[j] = off * ux + root * uy
    else:
        xc, yc, r, sense = rp[0], rp[1], rp[2], rp[3]
        for j in range(m):
            c, s = sc[j], ss[j]
            dx, dy = xc - sx[j], yc - sy[j]
            cxb[j] = c * dx + s * dy
            cyb[j] = -s * dx + c * dy
        _vec2(fns, _F_HYPOT, cxb, cyb, ccb, m)
        tiny = 1e-12 * r
        rr = r * r
        for j in range(m):
            cx, cy, cc = cxb[j], cyb[j], ccb[j]
            at_centre = cc <= tiny
            if at_centre:
                safe, ex, ey = 1.0, -1.0, 0.0
            else:
                safe, ex, ey = cc, cx / cc, cy / cc
            a = (cc * cc + dd - rr) / (2.0 * safe)
            h2 = dd - a * a
            fb = h2 < 0.0 or at_centre
            if fb:
                a = cc + r if d > cc + r else cc - r
                h = 0.0
            else:
                h = math.sqrt(h2)
            fbk[j] = fb
            tx[j] = a * ex + sense * h * ey
            ty[j] = a * ey - sense * h * ex
    for j in range(m):
        r2 = tx[j] * tx[j] + ty[j] * ty[j] if fbk[j] else dd
        argb[j] = two_l * ty[j] / r2
    _vec1(fns, _F_ATAN, argb, angb, m)
    for lane in range(nb):
        if npts == 1:
            a, fb = angb[lane], fbk[lane]
        else:
            # v_0 + W_i sum_i (v_i - v_0), the sum from i = 1 upwards as np.sum does
            base = lane * npts
            v0 = angb[base]
            total = angb[base + 1] - v0
            fb = fbk[base] or fbk[base + 1]
            for i in range(2, npts):
                total += angb[base + i] - v0
                fb = fb or fbk[base + i]
            a = v0 + w * total
        if a < -lim:
            a = -lim
        elif a > lim:
            a = lim
        steer[lane] = a
        fbl[lane] = fb


@njit(cache=True, error_model="numpy")
def _move(veh, fns, nb, px, py, pyaw, steer, lb):
    """Vehicle update of ``nb`` poses: ``paper_update`` or ``exact_arc_update``."""
    model, step, wheelbase = veh
    tn = lb[0]
    _vec1(fns, _F_TAN, steer, tn, nb)
    if model == _PAPER:
        head, c, s = lb[1], lb[2], lb[3]
        for lane in range(nb):
            head[lane] = pyaw[lane] + step * tn[lane] / wheelbase
        _vsincos(fns, head, s, c, nb)
        for lane in range(nb):
            px[lane] = px[lane] + step * c[lane]
            py[lane] = py[lane] + step * s[lane]
            pyaw[lane] = head[lane]
        return
    beta, y1, y2, half, s1 = lb[1], lb[2], lb[3], lb[4], lb[5]
    s2, sh, cy, sy = lb[6], lb[7], lb[8], lb[9]
    for lane in range(nb):
        b = step * tn[lane] / wheelbase
        beta[lane] = b
        u = math.pi * (b / math.pi)  # np.sinc(beta / pi): sin(y) / y with y = pi x or eps
        y1[lane] = u if u != 0.0 else _EPS
        u = math.pi * (b / (2.0 * math.pi))  # np.sinc(beta / (2 pi))
        y2[lane] = u if u != 0.0 else _EPS
        half[lane] = b / 2.0
    _vec1(fns, _F_SIN, y1, s1, nb)
    _vec1(fns, _F_SIN, y2, s2, nb)
    _vec1(fns, _F_SIN, half, sh, nb)
    _vsincos(fns, pyaw, sy, cy, nb)
    for lane in range(nb):
        forward = step * (s1[lane] / y1[lane])
        left = step * sh[lane] * (s2[lane] / y2[lane])
        c, s = cy[lane], sy[lane]
        px[lane] = px[lane] + c * forward - s * left
        py[lane] = py[lane] + s * forward + c * left
        pyaw[lane] = pyaw[lane] + beta[lane]


@njit(cache=True, error_model="numpy")
def _redraw(road, fns, nz, nb, px, py, pyaw, normals, r0, k, lb, rho, rho_ok):
    """``PaperNoise.apply`` on ``nb`` poses with the draws ``normals[r0 + lane, k]``.

    Where the redrawn pose is kept, its distance from the circle's centre is left in
    ``rho`` (``rho_ok``) for the metrics of the next sample.
    """
    kind, rp = road
    _, fac, limit = nz
    mx, my, ax, ay, hh = lb[0], lb[1], lb[2], lb[3], lb[4]
    for lane in range(nb):
        z0, z1, z2 = normals[r0 + lane, k, 0], normals[r0 + lane, k, 1], normals[r0 + lane, k, 2]
        mx[lane], my[lane] = px[lane], py[lane]
        # drawn = mean + z @ S.T, in the order of the BLAS kernel (exact for diagonal S)
        px[lane] = px[lane] + _fma(z2, fac[0, 2], _fma(z1, fac[0, 1], z0 * fac[0, 0]))
        py[lane] = py[lane] + _fma(z2, fac[1, 2], _fma(z1, fac[1, 1], z0 * fac[1, 0]))
        pyaw[lane] = pyaw[lane] + _fma(z2, fac[2, 2], _fma(z1, fac[2, 1], z0 * fac[2, 0]))
    if kind == _LINE:
        x0, y0, ch, sh = rp[0], rp[1], rp[3], rp[4]
        for lane in range(nb):
            e_mean = ch * (my[lane] - y0) - sh * (mx[lane] - x0)
            e_drawn = ch * (py[lane] - y0) - sh * (px[lane] - x0)
            bound = abs(e_mean) if abs(e_mean) > limit else limit
            if abs(e_drawn) > bound:
                t = bound if e_drawn > bound else -bound
                x, y = px[lane], py[lane]
                st = ch * (x - x0) + sh * (y - y0)
                px[lane] = x0 + ch * st - sh * t
                py[lane] = y0 + sh * st + ch * t
        return
    xc, yc, r, sense = rp[0], rp[1], rp[2], rp[3]
    for lane in range(nb):
        ax[lane], ay[lane] = mx[lane] - xc, my[lane] - yc
        ax[nb + lane], ay[nb + lane] = px[lane] - xc, py[lane] - yc
    _vec2(fns, _F_HYPOT, ax, ay, hh, 2 * nb)
    for lane in range(nb):
        e_mean = sense * (r - hh[lane])
        rho_d = hh[nb + lane]
        e_drawn = sense * (r - rho_d)
        bound = abs(e_mean) if abs(e_mean) > limit else limit
        if abs(e_drawn) > bound:
            t = bound if e_drawn > bound else -bound
            if rho_d > 0.0:
                ux, uy = ax[nb + lane] / rho_d, ay[nb + lane] / rho_d
            else:
                ux, uy = 1.0, 0.0
            rn = r - sense * t
            px[lane] = xc + rn * ux
            py[lane] = yc + rn * uy
            rho_ok[lane] = False
        else:
            rho[lane] = rho_d
            rho_ok[lane] = True


@njit(cache=True, error_model="numpy")
def _lateral_heading(road, fns, nb, px, py, pyaw, lb, rho, rho_ok, e_out, psi_out):
    """Lateral offset and wrapped heading error of ``nb`` poses, as ``simulate`` computes
    them (``road.lateral_offset``, ``wrap_angle(yaw - road.heading_at)``)."""
    kind, rp = road
    if kind == _LINE:
        x0, y0, heading, ch, sh = rp[0], rp[1], rp[2], rp[3], rp[4]
        for lane in range(nb):
            e_out[lane] = ch * (py[lane] - y0) - sh * (px[lane] - x0)
            psi_out[lane] = _wrap(pyaw[lane] - heading)
        return
    xc, yc, r, sense, quarter = rp[0], rp[1], rp[2], rp[3], rp[4]
    qa, qb, qh, ux, uy, at = lb[0], lb[1], lb[2], lb[3], lb[4], lb[5]
    cnt = 0
    for lane in range(nb):  # distances not known from the noise redraw
        if not rho_ok[lane]:
            qa[cnt], qb[cnt] = px[lane] - xc, py[lane] - yc
            cnt += 1
    _vec2(fns, _F_HYPOT, qa, qb, qh, cnt)
    cnt = 0
    for lane in range(nb):
        if rho_ok[lane]:
            rh = rho[lane]
        else:
            rh = qh[cnt]
            cnt += 1
        e_out[lane] = sense * (r - rh)
        if rh > 0.0:
            ux[lane], uy[lane] = (px[lane] - xc) / rh, (py[lane] - yc) / rh
        else:
            ux[lane], uy[lane] = 1.0, 0.0
    _vec2(fns, _F_ATAN2, uy, ux, at, nb)
    for lane in range(nb):
        heading = at[lane] + quarter
        psi_out[lane] = _wrap(pyaw[lane] - heading)


@njit(cache=True, error_model="numpy")
def _neumaier(acc, row, lane, x):
    """Add ``x`` to the compensated sum in rows ``row`` (sum) and ``row + 1`` (error)."""
    s = acc[row, lane]
    t = s + x
    if abs(s) >= abs(x):
        acc[row + 1, lane] += (s - t) + x
    else:
        acc[row + 1, lane] += (x - t) + s
    acc[row, lane] = t


@njit(cache=True, error_model="numpy")
def _percentile95(values):
    """``np.percentile(values, 95, method="linear")`` (no NaN), with numpy's arithmetic."""
    n = values.size
    virtual = (n - 1) * 0.95
    if virtual >= n - 1:
        return np.max(values)
    i = math.floor(virtual)
    gamma = virtual - i
    part = np.partition(values, i)  # part[i] is the i-th smallest, the rest above it
    a, b = part[i], np.min(part[i + 1 :])
    diff = b - a
    if gamma >= 0.5:
        return b - diff * (1.0 - gamma)
    return a + diff * gamma


@njit(cache=True, error_model="numpy")
def _metrics_update(acc, iacc, ebuf, k, nb, e_now, psi_now, steer, fbl, mets):
    """Add sample ``k`` of every lane to the running sums, maxima and counters of
    :func:`utpp.metrics.run_metrics`, and keep ``|e_k|`` for the exact percentile."""
    band, lane_half, dt = mets[0], mets[1], mets[2]
    for lane in range(nb):
        e = e_now[lane]
        ae = abs(e)
        # utpp.metrics wraps the (already wrapped) heading error again, to (-pi, pi]
        apsi = abs(math.pi - _mod_2pi(math.pi - psi_now[lane]))
        delta = steer[lane]
        _neumaier(acc, _A_E2, lane, e * e)
        _neumaier(acc, _A_PSI, lane, apsi)
        _neumaier(acc, _A_D2, lane, delta * delta)
        if k > 0:
            rate = (delta - acc[_A_PREV, lane]) / dt
            _neumaier(acc, _A_R2, lane, rate * rate)
        acc[_A_PREV, lane] = delta
        if k == 0 or not (ae <= acc[_A_MAXE, lane]):
            acc[_A_MAXE, lane] = ae
        if k == 0 or not (apsi <= acc[_A_MAXPSI, lane]):
            acc[_A_MAXPSI, lane] = apsi
        if ae >= band:
            iacc[0, lane] = k
        if ae > lane_half:
            iacc[1, lane] += 1
        if fbl[lane]:
            iacc[2, lane] += 1
        ebuf[lane, k] = ae


@njit(cache=True, error_model="numpy")
def _metrics_final(acc, iacc, ebuf, r0, nb, n, mets):
    """Write the metrics of the block's runs (rows ``r0 ..``) from the accumulators."""
    dt, out, settled_out, fbc_out = mets[2], mets[3], mets[4], mets[5]
    for lane in range(nb):
        r = r0 + lane
        out[r, _M_RMS_E] = math.sqrt((acc[_A_E2, lane] + acc[_A_E2 + 1, lane]) / n)
        out[r, _M_MAX_E] = acc[_A_MAXE, lane]
        out[r, _M_P95] = _percentile95(ebuf[lane])
        out[r, _M_MEAN_PSI] = (acc[_A_PSI, lane] + acc[_A_PSI + 1, lane]) / n
        out[r, _M_MAX_PSI] = acc[_A_MAXPSI, lane]
        out[r, _M_RMS_D] = math.sqrt((acc[_A_D2, lane] + acc[_A_D2 + 1, lane]) / n)
        out[r, _M_RMS_RATE] = math.sqrt((acc[_A_R2, lane] + acc[_A_R2 + 1, lane]) / (n - 1))
        last_out = iacc[0, lane]
        settled = last_out < n - 1
        settled_out[r] = settled
        out[r, _M_SETTLE] = (last_out + 1 if settled else n - 1) * dt
        out[r, _M_OUTSIDE] = iacc[1, lane] / n
        fbc_out[r] = iacc[2, lane]


@njit(cache=True, error_model="numpy")
def _block(road, fns, ctrl, veh, nz, rng, key0, start, normals, steps, r0, nb, keep, outs, mets):
    """Simulate runs ``r0 .. r0 + nb - 1`` of the chunk, step by step, all lanes together."""
    n = steps + 1
    if nz[0] and rng[0]:  # draw this block's normals now, into a small buffer
        zsrc = np.empty((nb, steps, 3))
        _draw_runs(rng, key0 + r0, nb, steps, zsrc, 0)
        zoff = 0
    else:
        zsrc = normals
        zoff = r0
    npts = ctrl[0]
    buf = np.empty((12, nb * npts))
    fbk = np.empty(nb * npts, dtype=np.bool_)
    lb = np.empty((10, 2 * nb))
    px, py, pyaw, steer = np.empty(nb), np.empty(nb), np.empty(nb), np.empty(nb)
    fbl = np.empty(nb, dtype=np.bool_)
    rho = np.zeros(nb)
    rho_ok = np.zeros(nb, dtype=np.bool_)
    e_now, psi_now = np.empty(nb), np.empty(nb)
    width = 0 if keep else nb
    acc = np.zeros((_N_ACC, width))
    iacc = np.zeros((3, width), dtype=np.int64)
    iacc[0, :] = -1  # index of the last sample outside the settling band
    ebuf = np.empty((width, n))
    out_pose, out_steer, out_fb = outs
    for lane in range(nb):
        px[lane] = start[r0 + lane, 0]
        py[lane] = start[r0 + lane, 1]
        pyaw[lane] = start[r0 + lane, 2]
    for k in range(n):
        _steer_lanes(road, fns, ctrl, nb, px, py, pyaw, buf, fbk, steer, fbl)
        if keep:
            for lane in range(nb):
                r = r0 + lane
                out_pose[r, k, 0] = px[lane]
                out_pose[r, k, 1] = py[lane]
                out_pose[r, k, 2] = pyaw[lane]
                out_steer[r, k] = steer[lane]
                out_fb[r, k] = fbl[lane]
        else:
            _lateral_heading(road, fns, nb, px, py, pyaw, lb, rho, rho_ok, e_now, psi_now)
            _metrics_update(acc, iacc, ebuf, k, nb, e_now, psi_now, steer, fbl, mets)
        if k == steps:
            break
        _move(veh, fns, nb, px, py, pyaw, steer, lb)
        rho_ok[:] = False
        if nz[0]:
            _redraw(road, fns, nz, nb, px, py, pyaw, zsrc, zoff, k, lb, rho, rho_ok)
    if not keep:
        _metrics_final(acc, iacc, ebuf, r0, nb, n, mets)


@njit(cache=True, parallel=True, error_model="numpy")
def _kernel(road, fns, ctrl, veh, nz, rng, key0, start, normals, steps, lanes, keep, outs, mets):
    """All runs of a chunk in blocks of ``lanes`` runs, the blocks in parallel."""
    runs = start.shape[0]
    nblocks = (runs + lanes - 1) // lanes
    for b in prange(nblocks):
        r0 = b * lanes
        nb = min(lanes, runs - r0)
        _block(road, fns, ctrl, veh, nz, rng, key0, start, normals, steps, r0, nb, keep, outs, mets)


@njit(cache=True, error_model="numpy")
def utpp_steer_one(road, fns, ctrl, x, y, yaw):
    """Steering of a single pose, compiled (the simulation kernels' own code).

    Build the leading arguments once with :func:`steer_one_args`, then call
    ``utpp_steer_one(*args, x, y, yaw)``, from Python or from other compiled code.

    Parameters
    ----------
    road, fns, ctrl : tuple, ndarray, tuple
        Road, elementary-function table and controller parameters (:func:`steer_one_args`).
    x, y, yaw : float
        Rear-axle pose [m, m, rad].

    Returns
    -------
    angle : float
        Steering angle [rad]: ``controller.steer(road, pose, speed).angle``.
    fallback : bool
        Whether the look-ahead fallback was used (at any sigma point).
    """
    npts = ctrl[0]
    buf = np.empty((13, max(npts, 4)))  # rows 0-11: steering buffers, 12: pose, result
    flags = np.empty(npts + 1, dtype=np.bool_)
    pose = buf[12]
    pose[0], pose[1], pose[2] = x, y, yaw
    px, py, pyaw, steer = pose[0:1], pose[1:2], pose[2:3], pose[3:4]
    fbk, fbl = flags[:npts], flags[npts:]
    _steer_lanes(road, fns, ctrl, 1, px, py, pyaw, buf, fbk, steer, fbl)
    return steer[0], fbl[0]


# ----------------------------------------------------------------------------- parameters


def _road_params(road: object) -> tuple[int, NDArray[np.float64]]:
    if type(road) is Line:
        h = road.heading
        return _LINE, np.array([road.x0, road.y0, h, math.cos(h), math.sin(h)])
    if type(road) is Circle:
        sense = road.sense
        return _CIRCLE, np.array([road.xc, road.yc, road.radius, sense, sense * (math.pi / 2.0)])
    raise UnsupportedError(
        f"utpp.engine supports Line and Circle roads, not {type(road).__name__}; "
        "use utpp.simulate.simulate"
    )


def _controller_params(controller: object, speed: float) -> tuple:
    """``(npts, offsets (6, 3), W_i, 2 L_V, d_l, steer limit)``, computed as the reference."""
    if type(controller) is PurePursuit:
        pursuit = controller
        npts, offs, w = 1, np.zeros((6, 3)), 0.0
    elif type(controller) is UnscentedPurePursuit:
        pursuit = controller.pursuit
        sp = controller.sigma_points
        s = np.asarray(controller.covariance.factor, dtype=np.float64)
        cols = math.sqrt(sp.scale) * np.swapaxes(s, -1, -2)
        offs = np.array(np.stack((cols, -cols), axis=-2).reshape(6, 3), order="C")
        npts, w = 7, float(sp.weight_others)
    else:
        raise UnsupportedError(
            "utpp.engine supports PurePursuit and UnscentedPurePursuit, not "
            f"{type(controller).__name__}; use utpp.simulate.simulate"
        )
    if type(pursuit) is not PurePursuit:
        raise UnsupportedError(
            f"utpp.engine needs a PurePursuit inside UTPP, not {type(pursuit).__name__}"
        )
    if pursuit.adaptive:
        raise UnsupportedError(
            "utpp.engine supports the paper's look-ahead law d_l = max(K_d v, d_min) only, not "
            "the adaptive one (lateral_gain, sigma_gain, curvature_gain); use "
            "utpp.simulate.simulate"
        )
    d = float(pursuit.lookahead_distance(speed))
    return (npts, offs, w, 2.0 * pursuit.wheelbase, d, float(pursuit.steer_limit))


def steer_one_args(
    road: Line | Circle, controller: PurePursuit | UnscentedPurePursuit, speed: float
) -> tuple:
    """Leading arguments of :func:`utpp_steer_one` for a road, a controller and a speed.

    Parameters
    ----------
    road : Line or Circle
    controller : PurePursuit or UnscentedPurePursuit
    speed : float
        Vehicle speed [m/s] for the look-ahead law.

    Returns
    -------
    tuple
        ``(road_params, function_table, controller_params)``.

    Raises
    ------
    UnsupportedError
        For other road or controller types.
    """
    return (_road_params(road), _backend()["table"], _controller_params(controller, speed))


# ----------------------------------------------------------------------------- public API


def simulate_fast(
    road: Line | Circle,
    controller: PurePursuit | UnscentedPurePursuit,
    vehicle: Vehicle,
    *,
    start: ArrayLike,
    dt: float,
    steps: int,
    runs: int = 1,
    seed: int = 0,
    noise: PaperNoise | None = None,
    first_run: int = 0,
    keep_trajectories: bool = True,
    chunk_runs: int = 8192,
    normals: ArrayLike | None = None,
    settle_band: float = 0.1,
    lane_half_width: float = 1.75,
    actuator: object | None = None,
    estimator: object | None = None,
) -> FastResult:
    """Compiled equivalent of :func:`utpp.simulate.simulate`.

    Parameters
    ----------
    road, controller, vehicle, start, dt, steps, runs, seed, noise, first_run
        As :func:`utpp.simulate.simulate`. Supported: ``Line`` and ``Circle`` roads,
        ``PurePursuit`` and ``UnscentedPurePursuit`` controllers, both vehicle models,
        ``PaperNoise`` or no noise.
    keep_trajectories : bool
        True: return the trajectories as a :class:`~utpp.simulate.SimulationResult`.
        False: store no pose; compute the per-run metrics while streaming and return a
        :class:`~utpp.metrics.RunMetrics` equal to ``run_metrics(lateral, heading_error,
        steer, dt, fallback=fallback_count, settle_band=..., lane_half_width=...)`` of the
        trajectories, including the exact 95th percentile (each run's ``|e_k|`` are kept
        while the run is simulated, in a buffer per block of runs).
    chunk_runs : int
        Runs per kernel call (>= 1). The normal draws are made inside the kernels, one block
        of 64 runs at a time (``64 * steps * 24`` bytes per thread); only without that path
        (see :func:`math_backend`) are they made in Python, one chunk at a time
        (``chunk_runs * steps * 24`` bytes).
    normals : array_like, shape (runs, steps, 3), optional
        Standard normal draws to use instead of the seeded per-run streams.
    settle_band, lane_half_width : float
        Metric definitions (see :func:`utpp.metrics.run_metrics`), used only with
        ``keep_trajectories=False``.
    actuator, estimator
        Accepted for the signature of :func:`utpp.simulate.simulate` only: anything but None
        (a steering-rate limit, a regulated speed, a filter in the loop) is refused with
        :class:`UnsupportedError`; so are the measurement noise model and the adaptive
        look-ahead law.

    Returns
    -------
    SimulationResult or RunMetrics
        Equal to the reference to rounding error; on the supported cases bit for bit (see
        the module docstring).

    Raises
    ------
    UnsupportedError
        (a ``ValueError``) for a road, controller, vehicle or noise type without a kernel.
    ValueError
        For invalid arguments, as the reference.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    for name, value, low in (
        ("steps", steps, 1),
        ("runs", runs, 1),
        ("seed", seed, 0),
        ("first_run", first_run, 0),
        ("chunk_runs", chunk_runs, 1),
    ):
        if int(value) != value or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    steps, runs, chunk_runs = int(steps), int(runs), int(chunk_runs)
    seed, first_run = int(seed), int(first_run)
    _check_keys(first_run, runs)
    for name, value in (("actuator", actuator), ("estimator", estimator)):
        if value is not None:
            raise UnsupportedError(
                f"utpp.engine does not model {name} = {type(value).__name__}; "
                "use utpp.simulate.simulate"
            )
    if type(vehicle) is not Vehicle:
        raise UnsupportedError(f"utpp.engine needs a Vehicle, not {type(vehicle).__name__}")
    if noise is not None and type(noise) is not PaperNoise:
        raise UnsupportedError(
            f"utpp.engine supports PaperNoise or no noise, not {type(noise).__name__}"
        )
    road_p = _road_params(road)
    ctrl = _controller_params(controller, vehicle.speed)
    model = _PAPER if vehicle.model == "paper" else _EXACT
    veh = (model, vehicle.speed * dt, float(vehicle.wheelbase))
    pose0 = np.empty((runs, 3))
    pose0[:] = as_poses(start, "start")
    noise_on = noise is not None
    if noise_on:
        nz = (True, np.array(noise.covariance.factor, order="C"), float(noise.lateral_limit))
    else:
        nz = (False, np.zeros((3, 3)), 0.0)
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != (runs, steps, 3):
            raise ValueError(f"normals must have shape {(runs, steps, 3)}, got {normals.shape}")
    keep = bool(keep_trajectories)
    band, lane_half = 1.0, 1.0
    if not keep:
        band = _positive("settle_band", settle_band)
        lane_half = _positive("lane_half_width", lane_half_width)
    backend = _backend()
    fns = backend["table"]
    in_kernel = bool(noise_on and normals is None and backend["rng"][0])
    rng = (in_kernel, _seed_words(seed), backend["rng"][2], backend["rng"][3])

    n = steps + 1
    rows = runs if keep else 0
    poses = np.empty((rows, n, 3))
    steer = np.empty((rows, n))
    fallback = np.empty((rows, n), dtype=np.bool_)
    rows = 0 if keep else runs
    out_m = np.empty((rows, _N_METRICS))
    out_settled = np.empty(rows, dtype=np.bool_)
    out_fbc = np.empty(rows, dtype=np.int64)
    chunk = min(chunk_runs, runs)
    draws = None
    if noise_on and normals is None and not in_kernel:
        draws = np.empty((chunk, steps, 3))
    for c0 in range(0, runs, chunk):
        c1 = min(runs, c0 + chunk)
        if not noise_on or in_kernel:
            z = np.empty((0, 0, 3))
        elif normals is not None:
            z = normals[c0:c1]
            if not (z.flags.c_contiguous and z.flags.writeable):
                z = np.array(z, order="C")  # one compiled signature: writable C arrays
        else:
            z = run_normals_fast(seed, c1 - c0, steps, first_run + c0, out=draws[: c1 - c0])
        part = slice(c0, c1) if keep else slice(0, 0)
        outs = (poses[part], steer[part], fallback[part])
        part = slice(0, 0) if keep else slice(c0, c1)
        mets = (band, lane_half, float(dt), out_m[part], out_settled[part], out_fbc[part])
        key0 = first_run + c0
        _kernel(
            road_p, fns, ctrl, veh, nz, rng, key0, pose0[c0:c1], z, steps, _LANES, keep, outs, mets
        )

    if keep_trajectories:
        xy = poses[..., :2]
        return SimulationResult(
            poses=poses,
            steer=steer,
            lateral=road.lateral_offset(xy),
            heading_error=wrap_angle(poses[..., 2] - road.heading_at(xy)),
            fallback=fallback,
            dt=float(dt),
            seed=seed,
            first_run=first_run,
        )
    return RunMetrics(
        rms_lateral=out_m[:, _M_RMS_E],
        max_lateral=out_m[:, _M_MAX_E],
        p95_lateral=out_m[:, _M_P95],
        mean_heading_error=out_m[:, _M_MEAN_PSI],
        max_heading_error=out_m[:, _M_MAX_PSI],
        rms_steer=out_m[:, _M_RMS_D],
        rms_steer_rate=out_m[:, _M_RMS_RATE],
        settling_time=out_m[:, _M_SETTLE],
        settled=out_settled,
        time_outside_lane=out_m[:, _M_OUTSIDE],
        fallback_count=out_fbc,
        dt=float(dt),
        n_samples=n,
        settle_band=band,
        lane_half_width=lane_half,
    )


def _check_keys(first_run: int, runs: int) -> None:
    if not 0 <= first_run <= 2**63 - 1 - runs:
        raise ValueError(
            f"first_run + runs must be < 2**63 for utpp.engine, got first_run={first_run!r}, "
            f"runs={runs!r}; use utpp.simulate for larger run indices"
        )


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return v
