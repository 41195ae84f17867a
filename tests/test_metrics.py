"""Tests for utpp.sim.metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from utpp.sim.metrics import METRIC_NAMES, METRIC_UNITS, RunMetrics, run_metrics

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


# ----------------------------------------------------------------- against plain numpy


def _numpy_metrics(e, psi, delta, dt, band, lane):
    """The formulas of RunMetrics transcribed in numpy (the independent reference)."""
    abs_e = np.abs(e)
    abs_psi = np.abs((psi + np.pi) % (2 * np.pi) - np.pi)
    rate = np.diff(delta, axis=1) / dt
    n = e.shape[1]
    outside = abs_e >= band
    last = np.where(outside.any(1), n - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settled = last < n - 1
    return {
        "rms_lateral": np.sqrt(np.mean(e * e, axis=1)),
        "max_lateral": abs_e.max(axis=1),
        "p95_lateral": np.percentile(abs_e, 95.0, axis=1),
        "mean_heading_error": abs_psi.mean(axis=1),
        "max_heading_error": abs_psi.max(axis=1),
        "rms_steer": np.sqrt(np.mean(delta * delta, axis=1)),
        "rms_steer_rate": np.sqrt(np.mean(rate * rate, axis=1)),
        "settling_time": np.where(settled, last + 1, n - 1) * dt,
        "settled": settled,
        "time_outside_lane": np.count_nonzero(abs_e > lane, axis=1) / n,
    }


@pytest.mark.parametrize("n", [2, 3, 20, 21, 57, 800])
def test_compiled_metrics_match_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    e = rng.normal(0, 0.2, (7, n)) * np.linspace(2, 0.1, n)
    psi = rng.normal(0, 2.0, (7, n))
    delta = rng.normal(0, 0.3, (7, n))
    got = run_metrics(e, psi, delta, 0.05, settle_band=0.1, lane_half_width=0.3)
    for name, want in _numpy_metrics(e, psi, delta, 0.05, 0.1, 0.3).items():
        np.testing.assert_allclose(getattr(got, name), want, rtol=1e-13, atol=1e-15, err_msg=name)


def test_rows_ignore_the_tail_of_ended_runs() -> None:
    rng = np.random.default_rng(4)
    e, psi, delta = (rng.normal(0, 0.3, (3, 30)) for _ in range(3))
    rows = np.array([30, 12, 2])
    padded = [np.where(np.arange(30) < rows[:, None], a, np.nan) for a in (e, psi, delta)]
    got = run_metrics(*padded, 0.1, rows=rows)
    for i, n in enumerate(rows):
        one = run_metrics(e[i : i + 1, :n], psi[i : i + 1, :n], delta[i : i + 1, :n], 0.1)
        for name in METRIC_NAMES:
            assert getattr(got, name)[i] == getattr(one, name)[0], name
    with pytest.raises(ValueError, match="rows"):
        run_metrics(e, psi, delta, 0.1, rows=np.array([30, 1, 2]))


def test_selection_is_numpy_partition():
    """The percentile's order statistics (kernels.metrics._select) against np.partition, on
    ties, NaN (sorted last) and infinities."""
    from utpp.kernels.metrics import _select, _select_above

    rng = np.random.default_rng(1)
    for t in range(2000):
        n = int(rng.integers(1, 60))
        a = rng.normal(size=n) if t % 3 else rng.integers(0, 4, n).astype(float)
        if t % 5 == 0:
            a[rng.integers(0, n, rng.integers(1, 3))] = np.nan
        if t % 7 == 0:
            a[rng.integers(0, n)] = np.inf
        k = int(rng.integers(0, n))
        expected = np.partition(a, k if k + 1 >= n else [k, k + 1])
        b = a.copy()
        np.testing.assert_equal(_select(b, k), expected[k])
        np.testing.assert_equal(np.sort(b), np.sort(a))  # a permutation of the values
        if k + 1 < n:
            np.testing.assert_equal(_select_above(b, k), expected[k + 1])
