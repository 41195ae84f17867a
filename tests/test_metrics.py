"""Tests for utpp.metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utpp.metrics import METRIC_NAMES, METRIC_UNITS, MetricsAccumulator, RunMetrics, run_metrics

TWO_PI = 2.0 * math.pi

# Three hand-made runs, dt = 0.1 s, settle_band = 0.1 m, lane_half_width = 0.15 m.
#
# Run A: e = [0.5, 0.2, 0.05, 0.0, 0.08]
#   e^2 = [0.25, 0.04, 0.0025, 0, 0.0064], sum 0.2989 -> rms = sqrt(0.05978)
#   sorted |e| = [0, 0.05, 0.08, 0.2, 0.5]; q = 0.95*4 = 3.8 -> 0.2 + 0.8*0.3 = 0.44
#   last |e| >= 0.1 at k = 1 -> settles at t_2 = 0.2 s
#   |e| > 0.15 at k = 0, 1 -> 2/5 = 0.4
# Run B: e = [0.0, 0.05, 0.3, 0.02, -0.12]   (never settles: |e_4| = 0.12 >= 0.1)
#   e^2 sum = 0 + 0.0025 + 0.09 + 0.0004 + 0.0144 = 0.1073 -> rms = sqrt(0.02146)
#   sorted |e| = [0, 0.02, 0.05, 0.12, 0.3] -> 0.12 + 0.8*0.18 = 0.264
#   settling_time = total duration (n-1)*dt = 0.4 s; |e| > 0.15 only at k = 2 -> 0.2
# Run C: e = 0.01 everywhere -> settled from the start, settling_time 0
LATERAL = np.array(
    [
        [0.5, 0.2, 0.05, 0.0, 0.08],
        [0.0, 0.05, 0.3, 0.02, -0.12],
        [0.01, 0.01, 0.01, 0.01, 0.01],
    ]
)
# Heading errors (unwrapped); |wrap| per run:
#   A: [0.1, 0.2, 0.1, 0.3, 0]   -> mean 0.7/5 = 0.14, max 0.3
#   B: [0.25, 0.25, 0.25, 0.25, 0.25] via +-2*pi*k offsets -> mean 0.25, max 0.25
#   C: all 0
HEADING = np.array(
    [
        [0.1, -0.2, TWO_PI - 0.1, -TWO_PI + 0.3, 0.0],
        [0.25, 0.25 + TWO_PI, 0.25 - TWO_PI, -0.25 + 3 * TWO_PI, -0.25],
        [0.0, 0.0, 0.0, 0.0, 0.0],
    ]
)
# Steering: A: delta = [0.1, 0.3, 0.3, 0.0, -0.1]
#   delta^2 sum = 0.01 + 0.09 + 0.09 + 0 + 0.01 = 0.2 -> rms = sqrt(0.04) = 0.2
#   rates = [2, 0, -3, -1] rad/s -> mean square 14/4 = 3.5 -> sqrt(3.5)
# B: constant 0.05 -> rms 0.05, rate 0.   C: zeros.
STEER = np.array(
    [
        [0.1, 0.3, 0.3, 0.0, -0.1],
        [0.05, 0.05, 0.05, 0.05, 0.05],
        [0.0, 0.0, 0.0, 0.0, 0.0],
    ]
)


@pytest.fixture
def hand() -> RunMetrics:
    return run_metrics(
        LATERAL,
        HEADING,
        STEER,
        0.1,
        fallback=np.array([0, 3, 1]),
        settle_band=0.1,
        lane_half_width=0.15,
    )


def test_hand_computed_lateral(hand: RunMetrics) -> None:
    np.testing.assert_allclose(
        hand.rms_lateral, [math.sqrt(0.05978), math.sqrt(0.02146), 0.01], rtol=1e-12
    )
    np.testing.assert_allclose(hand.max_lateral, [0.5, 0.3, 0.01], rtol=1e-12)
    np.testing.assert_allclose(hand.p95_lateral, [0.44, 0.264, 0.01], rtol=1e-12)
    np.testing.assert_allclose(hand.time_outside_lane, [0.4, 0.2, 0.0], rtol=0, atol=0)


def test_hand_computed_settling(hand: RunMetrics) -> None:
    np.testing.assert_array_equal(hand.settled, [True, False, True])
    np.testing.assert_allclose(hand.settling_time, [0.2, 0.4, 0.0], rtol=1e-12, atol=0)
    assert np.all(np.isfinite(hand.settling_time))
    assert hand.settled_fraction == pytest.approx(2.0 / 3.0, abs=1e-15)


def test_hand_computed_heading_and_steer(hand: RunMetrics) -> None:
    np.testing.assert_allclose(hand.mean_heading_error, [0.14, 0.25, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(hand.max_heading_error, [0.3, 0.25, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(hand.rms_steer, [0.2, 0.05, 0.0], rtol=1e-12)
    np.testing.assert_allclose(hand.rms_steer_rate, [math.sqrt(3.5), 0.0, 0.0], rtol=1e-12)
    np.testing.assert_array_equal(hand.fallback_count, [0, 3, 1])
    assert hand.fallback_count.dtype == np.int64


def test_settling_boundary_is_strict() -> None:
    # |e| == band counts as outside: last outside sample k = 1 -> settles at t_2 = 0.5 s.
    e = np.array([[0.2, 0.1, 0.05, 0.05, 0.05]])
    m = run_metrics(e, np.zeros_like(e), np.zeros_like(e), 0.25, settle_band=0.1)
    assert m.settled[0]
    assert m.settling_time[0] == 0.5
    # Only the last sample outside the band: unsettled, time = duration 4 * 0.25 = 1.0 s.
    e = np.array([[0.0, 0.0, 0.0, 0.0, 0.1]])
    m = run_metrics(e, np.zeros_like(e), np.zeros_like(e), 0.25, settle_band=0.1)
    assert not m.settled[0]
    assert m.settling_time[0] == 1.0


def test_never_settling_runs_counted() -> None:
    rng = np.random.default_rng(1)
    e = rng.uniform(-0.05, 0.05, size=(10, 50))
    e[[2, 5, 7], -1] = 0.5  # three runs end outside the band
    m = run_metrics(e, np.zeros_like(e), np.zeros_like(e), 0.02)
    assert m.settled.sum() == 7
    assert m.settled_fraction == pytest.approx(0.7)
    np.testing.assert_array_equal(m.settling_time[[2, 5, 7]], 49 * 0.02)
    assert np.all(np.isfinite(m.settling_time))
    assert np.all(m.settling_time[m.settled] <= 48 * 0.02)
    assert np.isfinite(np.mean(m.settling_time))


@pytest.mark.parametrize(
    ("angle", "magnitude"),
    [
        (TWO_PI - 0.1, 0.1),
        (-TWO_PI + 0.1, 0.1),
        (10 * math.pi + 0.2, 0.2),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi / 2, math.pi / 2),
    ],
)
def test_heading_wrap(angle: float, magnitude: float) -> None:
    h = np.full((1, 3), angle)
    m = run_metrics(np.zeros((1, 3)), h, np.zeros((1, 3)), 0.1)
    assert m.max_heading_error[0] == pytest.approx(magnitude, abs=1e-12)
    assert m.mean_heading_error[0] == pytest.approx(magnitude, abs=1e-12)


def test_columns_and_units(hand: RunMetrics) -> None:
    cols = hand.as_columns()
    assert tuple(cols) == METRIC_NAMES
    assert set(METRIC_UNITS) == set(METRIC_NAMES)
    assert METRIC_UNITS["rms_steer_rate"] == "rad/s"
    assert METRIC_UNITS["settling_time"] == "s"
    assert cols["settled"].dtype == np.int64
    np.testing.assert_array_equal(cols["settled"], [1, 0, 1])
    assert all(c.shape == (3,) for c in cols.values())
    cols["rms_lateral"][0] = -1.0  # a copy: the result is unchanged
    assert hand.rms_lateral[0] > 0


def test_result_is_immutable(hand: RunMetrics) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        hand.rms_lateral = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        hand.rms_lateral[0] = 0.0
    assert (hand.dt, hand.n_samples, hand.settle_band, hand.lane_half_width) == (
        0.1,
        5,
        0.1,
        0.15,
    )
    assert hand.runs == 3


# --------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"lateral": np.zeros(5)}, r"lateral must be a 2-D array .*got shape \(5,\)"),
        ({"lateral": np.zeros((2, 1))}, r"lateral has shape \(2, 1\).*n >= 2"),
        (
            {"heading_error": np.zeros((2, 4))},
            r"heading_error has shape \(2, 4\); expected \(2, 5\)",
        ),
        ({"steer": np.zeros((5, 2))}, r"steer has shape \(5, 2\); expected \(2, 5\)"),
        ({"dt": 0.0}, r"dt must be a finite number > 0; got 0.0"),
        ({"dt": -0.1}, r"dt must be a finite number > 0; got -0.1"),
        ({"dt": float("nan")}, r"dt must be a finite number > 0"),
        ({"settle_band": 0}, r"settle_band must be a finite number > 0"),
        ({"lane_half_width": -1.0}, r"lane_half_width must be a finite number > 0"),
        ({"fallback": np.zeros(3, dtype=int)}, r"fallback has shape \(3,\); expected \(2,\)"),
        ({"fallback": np.array([1, -1])}, r"non-negative integer"),
        ({"fallback": np.array([1.5, 0.0])}, r"non-negative integer"),
    ],
)
def test_bad_inputs(kwargs: dict, pattern: str) -> None:
    args = {
        "lateral": np.zeros((2, 5)),
        "heading_error": np.zeros((2, 5)),
        "steer": np.zeros((2, 5)),
        "dt": 0.1,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=pattern):
        run_metrics(**args)


@pytest.mark.parametrize("name", ["lateral", "heading_error", "steer"])
def test_non_finite_inputs(name: str) -> None:
    args = {n: np.zeros((2, 5)) for n in ("lateral", "heading_error", "steer")}
    args[name][1, 3] = np.nan
    args[name][0, 0] = np.inf
    with pytest.raises(ValueError, match=rf"{name} \(shape \(2, 5\)\) contains 2 NaN or inf"):
        run_metrics(dt=0.1, **args)


# --------------------------------------------------------------------------- accumulator


def _random_batch(rng: np.random.Generator, runs: int, n: int) -> tuple[np.ndarray, ...]:
    # |e| spans ~1e-6 .. 10 m so that the zero bin and many geometric bins are hit.
    lateral = rng.choice([-1.0, 1.0], size=(runs, n)) * np.exp(rng.uniform(-14, 2.3, (runs, n)))
    lateral[:, -n // 3 :] *= 1e-3  # most runs settle
    heading = np.cumsum(rng.normal(0.0, 1.0, (runs, n)), axis=1)  # unwrapped, many turns
    steer = rng.normal(0.0, 0.3, (runs, n))
    return lateral, heading, steer


def _stream(
    lateral: np.ndarray, heading: np.ndarray, steer: np.ndarray, dt: float, **kwargs: float
) -> MetricsAccumulator:
    acc = MetricsAccumulator(lateral.shape[0], dt, **kwargs)
    for k in range(lateral.shape[1]):
        acc.update(lateral[:, k], heading[:, k], steer[:, k])
    return acc


@pytest.mark.parametrize("n", [2, 3, 20, 21, 22, 57, 800])
def test_accumulator_matches_batch(n: int) -> None:
    rng = np.random.default_rng(n)
    lateral, heading, steer = _random_batch(rng, 6, n)
    fallback = rng.integers(0, 5, 6)
    dt, band, lane = 0.05, 0.1, 1.75
    batch = run_metrics(
        lateral, heading, steer, dt, fallback=fallback, settle_band=band, lane_half_width=lane
    )
    acc = _stream(lateral, heading, steer, dt, settle_band=band, lane_half_width=lane)
    stream = acc.result(fallback=fallback)
    for name in METRIC_NAMES:
        if name == "p95_lateral":
            continue
        np.testing.assert_allclose(
            getattr(stream, name), getattr(batch, name), rtol=1e-12, atol=1e-12, err_msg=name
        )
    np.testing.assert_array_equal(stream.settled, batch.settled)
    assert stream.n_samples == batch.n_samples == n
    # p95: within the documented bound, and inside the certified bracket.
    exact = batch.p95_lateral
    err = np.abs(stream.p95_lateral - exact)
    assert np.all(err <= acc.p95_error_bound(exact) * (1 + 1e-9))
    low, high = acc.p95_bounds()
    assert np.all(low <= exact * (1 + 1e-12)) and np.all(exact <= high * (1 + 1e-12))


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 60),
    r=st.sampled_from([0.001, 0.01, 0.1, 0.5]),
    seed=st.integers(0, 2**32 - 1),
)
def test_accumulator_p95_bound_property(n: int, r: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    e = np.exp(rng.uniform(-12, 3, (4, n))) * rng.integers(0, 2, (4, n))  # zeros included
    z = np.zeros_like(e)
    exact = np.percentile(np.abs(e), 95, axis=1)
    acc = _stream(e, z, z, 0.1, p95_relative_accuracy=r, p95_floor=1e-4, p95_ceiling=100.0)
    est = acc.result().p95_lateral
    assert np.all(np.abs(est - exact) <= (r * exact + 0.5e-4) * (1 + 1e-9))


def test_accumulator_p95_above_ceiling_bracketed() -> None:
    rng = np.random.default_rng(7)
    e = rng.uniform(0.0, 5.0, (5, 300))
    z = np.zeros_like(e)
    acc = _stream(e, z, z, 0.1, p95_ceiling=0.5)  # most samples overflow the histogram
    exact = np.percentile(e, 95, axis=1)
    est = acc.result().p95_lateral
    low, high = acc.p95_bounds()
    assert np.all(low <= exact) and np.all(exact <= high)
    assert np.all(low <= est) and np.all(est <= high)
    assert np.all(est <= e.max(axis=1))


def test_accumulator_memory_independent_of_steps() -> None:
    rng = np.random.default_rng(3)
    lateral, heading, steer = _random_batch(rng, 4, 1000)
    acc = MetricsAccumulator(4, 0.01)
    acc.update(lateral[:, 0], heading[:, 0], steer[:, 0])
    before = acc.memory_bytes
    for k in range(1, 1000):
        acc.update(lateral[:, k], heading[:, k], steer[:, k])
    assert acc.memory_bytes == before
    # uint32 histogram + a few 8-byte arrays per run, plus the shared bin edges/representatives
    assert before <= 4 * (acc.n_bins * 4 + 20 * 8) + 2 * acc.n_bins * 8
    assert acc.n_samples == 1000


def test_accumulator_bad_inputs() -> None:
    with pytest.raises(ValueError, match="runs must be an integer >= 1; got 0"):
        MetricsAccumulator(0, 0.1)
    with pytest.raises(ValueError, match="dt must be a finite number > 0; got -1"):
        MetricsAccumulator(3, -1)
    with pytest.raises(ValueError, match="p95_ceiling"):
        MetricsAccumulator(3, 0.1, p95_floor=1.0, p95_ceiling=0.5)
    acc = MetricsAccumulator(3, 0.1)
    with pytest.raises(ValueError, match=r"lateral_k has shape \(2,\); expected \(3,\)"):
        acc.update(np.zeros(2), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"steer_k \(shape \(3,\)\) contains 1 NaN"):
        acc.update(np.zeros(3), np.zeros(3), [0.0, np.nan, 0.0])
    assert acc.n_samples == 0  # failed updates leave the state untouched
    acc.update(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="need at least 2 time steps; got 1"):
        acc.result()
    acc.update(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"fallback has shape \(2,\); expected \(3,\)"):
        acc.result(fallback=[1, 2])
    assert acc.result().settled.all()
