"""Counter-based random numbers (utpp.kernels.rng): Philox4x64-10 against numpy, the counter
layout, the statistics of the normals, batch/thread independence and argument checks."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy import stats

from utpp.kernels.rng import (
    KEY1,
    box_muller,
    normal,
    normal4,
    normals,
    philox4x64,
    uniform_open,
)

ONES = 2**64 - 1
SEED = 20240607


def _words(value: int) -> list[int]:
    """The four 64-bit words of a 256-bit integer, least significant first."""
    return [(value >> (64 * i)) & ONES for i in range(4)]


def _value(words: list[int]) -> int:
    return sum(int(w) << (64 * i) for i, w in enumerate(words))


def _philox(counter: list[int], key: list[int]) -> list[int]:
    out = philox4x64(*(np.uint64(w) for w in counter), *(np.uint64(w) for w in key))
    return [int(r) for r in out]


def _random_cases() -> list[tuple[list[int], list[int]]]:
    gen = np.random.default_rng(12345)
    return [
        (
            [int(w) for w in gen.integers(0, 2**64, size=4, dtype=np.uint64)],
            [int(w) for w in gen.integers(0, 2**64, size=2, dtype=np.uint64)],
        )
        for _ in range(6)
    ]


PHILOX_CASES = [
    ([0, 0, 0, 0], [0, 0]),
    ([0, 0, 0, 0], [ONES, ONES]),
    ([ONES, ONES, ONES, ONES], [0, 0]),  # counter + 1 wraps to 0
    ([ONES, 0, 5, 7], [1, 2]),  # carry into word 1
    ([ONES, ONES, 5, 7], [3, ONES]),  # carry into word 2
    ([ONES, ONES, ONES, 7], [ONES, 4]),  # carry into word 3
    ([ONES - 1, ONES, ONES, ONES], [ONES, ONES]),  # counter + 2 wraps to 0
    *_random_cases(),
]


@pytest.mark.parametrize(("counter", "key"), PHILOX_CASES)
def test_philox_matches_numpy(counter: list[int], key: list[int]) -> None:
    # uint64 arrays: numpy casts a Python list holding words >= 2**63 through float64
    # (2**64 - 1 becomes 0, with only a RuntimeWarning).
    bit_gen = np.random.Philox(
        counter=np.array(counter, dtype=np.uint64), key=np.array(key, dtype=np.uint64)
    )
    assert [int(w) for w in bit_gen.state["state"]["counter"]] == counter
    assert [int(w) for w in bit_gen.state["state"]["key"]] == key
    raw = [int(r) for r in bit_gen.random_raw(8)]
    c = _value(counter)
    # numpy increments its 256-bit counter before each block: outputs are blocks c+1, c+2.
    assert raw[:4] == _philox(_words((c + 1) % 2**256), key)
    assert raw[4:] == _philox(_words((c + 2) % 2**256), key)


def test_numpy_increments_counter_before_first_block() -> None:
    """The premise of the comparison above: numpy's first block is not philox(counter)."""
    raw = [int(r) for r in np.random.Philox(counter=0, key=[3, 4]).random_raw(4)]
    assert raw != _philox([0, 0, 0, 0], [3, 4])
    assert raw == _philox([1, 0, 0, 0], [3, 4])


def _reference_normal4(seed: int, run: int, step: int, stream: int, block: int) -> np.ndarray:
    """normal4 from numpy's Philox and numpy arithmetic, the layout written out."""
    counter = step + (block << 64) + (stream << 128) + (run << 192)
    key = seed + (int(KEY1) << 64)
    raw = np.random.Philox(counter=(counter - 1) % 2**256, key=key).random_raw(4)
    u = ((raw >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53
    radius = np.sqrt(-2.0 * np.log(u[[0, 2]]))
    angle = 2.0 * np.pi * u[[1, 3]]
    return np.array(
        [
            radius[0] * np.cos(angle[0]),
            radius[0] * np.sin(angle[0]),
            radius[1] * np.cos(angle[1]),
            radius[1] * np.sin(angle[1]),
        ]
    )


@pytest.mark.parametrize(
    ("seed", "run", "step", "stream", "block"),
    [
        (0, 0, 0, 0, 0),
        (SEED, 7, 3, 1, 0),
        (1, 0, 0, 0, 5),
        (2**63 - 1, 2**63 - 1, 2**63 - 1, 2**63 - 1, 2**63 - 1),
        (123, 45, 678, 9, 10),
    ],
)
def test_normal4_counter_and_key_layout(
    seed: int, run: int, step: int, stream: int, block: int
) -> None:
    got = np.array(normal4(seed, run, step, stream, block))
    np.testing.assert_allclose(
        got, _reference_normal4(seed, run, step, stream, block), rtol=1e-13, atol=1e-15
    )


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    """2e5 normals, shape (1000, 50, 4), fixed seed."""
    return normals(SEED, 1000, 50, 4, 0)


def test_normal_moments(draws: np.ndarray) -> None:
    z = draws.ravel()
    n = z.size
    assert z.dtype == np.float64
    # 4.5 standard errors of each estimator under N(0, 1); the data are deterministic.
    assert abs(z.mean()) < 4.5 / math.sqrt(n)
    assert abs(z.var() - 1.0) < 4.5 * math.sqrt(2.0 / n)
    assert abs(stats.skew(z)) < 4.5 * math.sqrt(6.0 / n)
    assert abs(stats.kurtosis(z)) < 4.5 * math.sqrt(24.0 / n)


def test_normal_kolmogorov_smirnov(draws: np.ndarray) -> None:
    assert stats.kstest(draws.ravel(), "norm").pvalue > 0.01
    # each component of a Philox block separately (cos and sin halves of Box-Muller)
    for j in range(4):
        assert stats.kstest(draws[:, :, j].ravel(), "norm").pvalue > 0.01


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def test_neighbours_uncorrelated(draws: np.ndarray) -> None:
    other_stream = normals(SEED, 1000, 50, 4, 1)
    other_seed = normals(SEED + 1, 1000, 50, 4, 0)
    pairs = {
        "stream": (draws, other_stream),
        "seed": (draws, other_seed),
        "run": (draws[:-1], draws[1:]),
        "step": (draws[:, :-1], draws[:, 1:]),
        "component": (draws[..., :-1], draws[..., 1:]),
        "Box-Muller pair": (draws[..., 0::2], draws[..., 1::2]),
    }
    for name, (a, b) in pairs.items():
        bound = 4.5 / math.sqrt(a.size)
        assert abs(_corr(a, b)) < bound, name
        # squares too: Box-Muller partners share their radius
        assert abs(_corr(a**2, b**2)) < bound * math.sqrt(2.0), name


def test_run_independent_of_batch() -> None:
    batch = normals(SEED, 10, 50, 3, 0)
    alone = normals(SEED, 1, 50, 3, 0, first_run=7)
    assert np.array_equal(batch[7], alone[0])
    chunks = np.concatenate(
        [normals(SEED, 4, 50, 3, 0), normals(SEED, 6, 50, 3, 0, first_run=4)], axis=0
    )
    assert np.array_equal(batch, chunks)


def test_run_independent_of_thread_count() -> None:
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = normals(SEED, 37, 20, 6, 2)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(serial, normals(SEED, 37, 20, 6, 2))


def test_index_independent_of_width() -> None:
    narrow = normals(SEED, 5, 7, 3, 0)
    wide = normals(SEED, 5, 7, 9, 0)
    assert np.array_equal(narrow, wide[..., :3])


def test_seeds_and_streams_differ() -> None:
    base = normals(SEED, 20, 30, 5, 0)
    for other in (
        normals(SEED + 1, 20, 30, 5, 0),
        normals(SEED, 20, 30, 5, 1),
        normals(SEED, 20, 30, 5, 0, first_run=1),
    ):
        assert not np.any(base == other)
    # steps and components within a run are not copies of each other either
    assert np.unique(base).size == base.size


def test_scalar_matches_array() -> None:
    first_run = 3
    arr = normals(SEED, 6, 8, 7, 2, first_run=first_run)
    for i, k, j in [(0, 0, 0), (5, 7, 6), (2, 3, 4), (1, 0, 3), (4, 6, 5)]:
        assert normal(SEED, first_run + i, k, 2, j) == arr[i, k, j]
    z = normal4(SEED, first_run + 2, 5, 2, 1)
    assert tuple(arr[2, 5, 4:7]) == z[:3]
    assert z == tuple(normal(SEED, first_run + 2, 5, 2, 4 + c) for c in range(4))


def test_empty_shapes() -> None:
    assert normals(SEED, 0, 5, 3, 0).shape == (0, 5, 3)
    assert normals(SEED, 2, 0, 3, 0).shape == (2, 0, 3)
    assert normals(SEED, 2, 5, 0, 0).shape == (2, 5, 0)


def test_uniform_open_edges() -> None:
    u_min = uniform_open(np.uint64(0))
    u_max = uniform_open(np.uint64(ONES))
    assert u_min == 2.0**-54
    assert u_max == 1.0 - 2.0**-53
    assert u_min > 0.0
    assert u_max < 1.0
    # the whole lowest and highest bins of 2**11 words
    assert uniform_open(np.uint64(2**11 - 1)) == u_min
    assert uniform_open(np.uint64(2**64 - 2**11)) == u_max
    # a bin centre that float64 represents exactly
    assert uniform_open(np.uint64(2**62)) == 0.25 + 2.0**-54
    edge = [0, 1, 2**11, 2**52, 2**63 - 1, 2**63, 2**64 - 2**12, 2**64 - 2**11 - 1, ONES]
    u = [uniform_open(np.uint64(r)) for r in edge]
    assert all(0.0 < x < 1.0 for x in u)
    assert u == sorted(u)


def test_no_nan_or_inf_at_the_edges() -> None:
    u_min = uniform_open(np.uint64(0))
    u_max = uniform_open(np.uint64(ONES))
    for u0 in (u_min, u_max):
        for u1 in (u_min, u_max):
            z = box_muller(u0, u1)
            assert all(math.isfinite(x) for x in z)
    assert abs(box_muller(u_min, 0.25)[1]) == pytest.approx(math.sqrt(2.0 * 54.0 * math.log(2)))


def test_normals_finite(draws: np.ndarray) -> None:
    assert np.isfinite(draws).all()
    assert np.abs(draws).max() < math.sqrt(2.0 * 54.0 * math.log(2.0)) + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"seed": -1}, "seed"),
        ({"seed": 2**63}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"seed": "1"}, "seed"),
        ({"runs": -1}, "runs"),
        ({"runs": 2.0}, "runs"),
        ({"steps": -2}, "steps"),
        ({"width": -1}, "width"),
        ({"width": None}, "width"),
        ({"stream": -1}, "stream"),
        ({"stream": 2**63}, "stream"),
        ({"first_run": -1}, "first_run"),
        ({"first_run": 2**63 - 5}, "first_run"),  # last run 2**63 + 4 overflows int64
    ],
)
def test_bad_arguments(kwargs: dict[str, object], name: str) -> None:
    args: dict[str, object] = {"seed": 1, "runs": 10, "steps": 2, "width": 3, "stream": 0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{name} must be an integer in \[") as info:
        normals(**args)  # type: ignore[arg-type]
    assert repr(kwargs[name]) in str(info.value) or str(kwargs[name]) in str(info.value)


def test_numpy_integer_arguments_accepted() -> None:
    a = normals(np.int64(SEED), np.int32(3), np.uint8(4), np.int64(5), np.int16(1))
    assert np.array_equal(a, normals(SEED, 3, 4, 5, 1))
    # largest allowed last run
    assert normals(SEED, 2, 1, 1, 0, first_run=2**63 - 2).shape == (2, 1, 1)
