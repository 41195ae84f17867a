"""Tests for utpp.study.stats."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from utpp.study.stats import (
    Interval,
    bootstrap_mean_ci,
    mean_ci,
    paired_difference_ci,
    proportion_ci,
)

# t_{0.975, 4} from tables / scipy.stats.t.ppf(0.975, 4).
T_975_4 = 2.7764451051977987
Z_975 = 1.959963984540054


def test_mean_ci_closed_form() -> None:
    # x = [1..5]: mean 3, s^2 = (4+1+0+1+4)/4 = 2.5, half = t * sqrt(2.5) / sqrt(5).
    ci = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    half = T_975_4 * math.sqrt(2.5) / math.sqrt(5.0)
    assert ci.mean == 3.0
    assert ci.low == pytest.approx(3.0 - half, abs=1e-12)
    assert ci.high == pytest.approx(3.0 + half, abs=1e-12)
    assert (ci.n, ci.level, ci.method) == (5, 0.95, "Student t")
    assert ci.half_width == pytest.approx(half, abs=1e-12)


def test_mean_ci_other_level_df2_closed_form() -> None:
    # For df = 2 the t quantile is closed form: t_p = a * sqrt(2 / (1 - a^2)), a = 2p - 1.
    # x = [0, 1, 5]: mean 2, s^2 = (4 + 1 + 9) / 2 = 7. Level 0.9 -> p = 0.95, a = 0.9.
    t = 0.9 * math.sqrt(2.0 / (1.0 - 0.81))
    ci = mean_ci(np.array([0.0, 1.0, 5.0]), level=0.9)
    assert ci.low == pytest.approx(2.0 - t * math.sqrt(7.0 / 3.0), abs=1e-12)
    assert ci.high == pytest.approx(2.0 + t * math.sqrt(7.0 / 3.0), abs=1e-12)


def test_mean_ci_coverage_by_simulation() -> None:
    rng = np.random.default_rng(20240601)
    true_mean = 1.3
    x = rng.normal(true_mean, 2.0, size=(20, 2000))  # 2000 samples of size 20, runs on axis 0
    ci = mean_ci(x, axis=0)
    assert ci.low.shape == (2000,)
    coverage = float(np.mean(ci.contains(true_mean)))
    assert 0.93 <= coverage <= 0.97


def test_mean_ci_axis() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 12))
    by_row = mean_ci(x, axis=1)
    first = mean_ci(x[0])
    assert by_row.n == 12
    assert by_row.low[0] == pytest.approx(first.low, abs=1e-14)
    assert by_row.high[0] == pytest.approx(first.high, abs=1e-14)
    with pytest.raises(ValueError, match="axis 2 is out of range"):
        mean_ci(x, axis=2)


def test_mean_ci_zero_spread_is_degenerate_not_nan() -> None:
    # np.mean([0.1]*7) rounds to 0.09999999999999999; zero spread must report 0.1 exactly.
    ci = mean_ci([0.1] * 7)
    assert (ci.mean, ci.low, ci.high) == (0.1, 0.1, 0.1)
    assert "zero spread" in ci.method
    cols = mean_ci(np.array([[2.0, 1.0], [2.0, 3.0]]))  # column 0 constant, column 1 not
    assert cols.low[0] == cols.high[0] == 2.0
    assert cols.low[1] < 2.0 < cols.high[1]


@pytest.mark.parametrize("x", [[1.0], np.zeros((1, 4))])
def test_mean_ci_needs_two_runs(x: object) -> None:
    with pytest.raises(ValueError, match="need at least 2 runs for an interval; got n = 1"):
        mean_ci(x)


@pytest.mark.parametrize(
    ("x", "level", "pattern"),
    [
        ([1.0, np.nan, 2.0], 0.95, r"x \(shape \(3,\)\) contains 1 NaN or inf"),
        ([1.0, 2.0, np.inf], 0.95, r"contains 1 NaN or inf"),
        ([1.0, 2.0], 1.0, r"level must be a number in \(0, 1\); got 1.0"),
        ([1.0, 2.0], 95, r"level must be a number in \(0, 1\); got 95"),
        (3.0, 0.95, r"x must be an array of runs; got the scalar 3.0"),
        (["a", "b"], 0.95, r"x must be a real numeric array"),
    ],
)
def test_mean_ci_bad_inputs(x: object, level: float, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        mean_ci(x, level=level)


def test_paired_difference_self_is_exactly_zero() -> None:
    rng = np.random.default_rng(5)
    a = rng.lognormal(size=50)
    ci = paired_difference_ci(a, a)
    assert (ci.mean, ci.low, ci.high) == (0.0, 0.0, 0.0)
    assert ci.n == 50
    assert ci.format(3) == "0.000 [0.000, 0.000]"


def test_paired_difference_closed_form() -> None:
    # d = a - b = [1, 2, 2]: mean 5/3, s^2 = (4/9 + 1/9 + 1/9) / 2 = 1/3, df = 2,
    # t_{0.975,2} = 0.95 * sqrt(2 / (1 - 0.95^2)).
    t = 0.95 * math.sqrt(2.0 / (1.0 - 0.95**2))
    ci = paired_difference_ci([1.0, 2.0, 3.0], [0.0, 0.0, 1.0])
    half = t * math.sqrt(1.0 / 3.0) / math.sqrt(3.0)
    assert ci.mean == pytest.approx(5.0 / 3.0, abs=1e-15)
    assert ci.low == pytest.approx(5.0 / 3.0 - half, abs=1e-12)
    assert ci.high == pytest.approx(5.0 / 3.0 + half, abs=1e-12)
    assert ci.method == "paired Student t"


def test_paired_difference_uses_pairing() -> None:
    # Strongly correlated pairs: the paired interval is far narrower than either marginal one.
    rng = np.random.default_rng(11)
    common = rng.normal(0.0, 1.0, 40)
    a = common + 0.1 + rng.normal(0.0, 0.01, 40)
    b = common + rng.normal(0.0, 0.01, 40)
    paired = paired_difference_ci(a, b)
    assert paired.contains(0.1)
    assert not paired.contains(0.0)
    assert paired.half_width < 0.05 * mean_ci(a).half_width


def test_paired_difference_shape_mismatch() -> None:
    with pytest.raises(ValueError, match=r"a has shape \(3,\) but b has shape \(2,\)"):
        paired_difference_ci([1.0, 2.0, 3.0], [1.0, 2.0])


def test_wilson_published_values() -> None:
    # 8 of 10 at 95 %: Wilson score interval [0.4902, 0.9433] (standard reference value).
    ci = proportion_ci(8, 10)
    assert ci.mean == 0.8
    assert ci.low == pytest.approx(0.4902, abs=1e-4)
    assert ci.high == pytest.approx(0.9433, abs=1e-4)
    assert ci.method == "Wilson score"


def test_wilson_extremes_closed_form() -> None:
    # k = 0: low = 0, high = z^2 / (n + z^2); k = n mirrors it.
    n = 10
    ci0 = proportion_ci(0, n)
    assert ci0.low == 0.0
    assert ci0.high == pytest.approx(Z_975**2 / (n + Z_975**2), abs=1e-12)
    cin = proportion_ci(np.int64(n), n)
    assert cin.high == 1.0
    assert cin.low == pytest.approx(1.0 - ci0.high, abs=1e-12)


@pytest.mark.parametrize(
    ("k", "n", "pattern"),
    [
        (11, 10, r"successes must be in \[0, n\] = \[0, 10\]; got 11"),
        (-1, 10, r"successes must be in \[0, n\]"),
        (2.5, 10, r"successes must be an integer count; got 2.5"),
        (0, 0, r"n must be >= 1; got 0"),
        (True, 10, r"successes must be an integer count; got the bool True"),
    ],
)
def test_wilson_bad_inputs(k: object, n: object, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        proportion_ci(k, n)


def test_bootstrap_reproducible_and_skew_aware() -> None:
    x = np.random.default_rng(2).lognormal(0.0, 1.0, 60)
    a = bootstrap_mean_ci(x, n_resamples=3000, rng=np.random.default_rng(9))
    b = bootstrap_mean_ci(x, n_resamples=3000, rng=np.random.default_rng(9))
    assert (a.low, a.high) == (b.low, b.high)
    assert a.mean == pytest.approx(float(np.mean(x)), abs=1e-15)
    assert a.low < a.mean < a.high
    # Right-skewed data: the upper arm is longer than the lower one (t is symmetric).
    assert a.high - a.mean > 1.1 * (a.mean - a.low)
    assert a.method == "bootstrap BCa (3000 resamples)"


def test_bootstrap_close_to_t_on_normal_data() -> None:
    x = np.random.default_rng(4).normal(10.0, 1.0, 200)
    boot = bootstrap_mean_ci(x, n_resamples=4000, rng=np.random.default_rng(1))
    t = mean_ci(x)
    assert boot.low == pytest.approx(t.low, abs=0.1 * t.half_width)
    assert boot.high == pytest.approx(t.high, abs=0.1 * t.half_width)


def test_bootstrap_degenerate_data() -> None:
    ci = bootstrap_mean_ci([0.3] * 5, rng=np.random.default_rng(0))
    assert (ci.mean, ci.low, ci.high) == (0.3, 0.3, 0.3)
    assert "zero spread" in ci.method


def test_bootstrap_bca_failure_falls_back_to_percentile() -> None:
    # x = [0]*9 + [1]: with 2 resamples, both have mean < 0.1 with probability 0.349^2,
    # so BCa's bias correction is -inf for some seeds; the result must stay finite.
    x = [0.0] * 9 + [1.0]
    for seed in range(200):
        ci = bootstrap_mean_ci(x, n_resamples=2, rng=np.random.default_rng(seed))
        assert math.isfinite(ci.low) and math.isfinite(ci.high)
        if "percentile fallback" in ci.method:
            break
    else:
        pytest.fail("no BCa failure reproduced")


def test_bootstrap_bad_inputs() -> None:
    with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator; got RandomState"):
        bootstrap_mean_ci([1.0, 2.0], rng=np.random.RandomState(0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="need at least 2 runs for an interval"):
        bootstrap_mean_ci([1.0], rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"x must be 1-D .*got shape \(2, 2\)"):
        bootstrap_mean_ci(np.ones((2, 2)), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="n_resamples must be an integer >= 1; got 0"):
        bootstrap_mean_ci([1.0, 2.0], n_resamples=0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="method must be one of"):
        bootstrap_mean_ci([1.0, 2.0], rng=np.random.default_rng(0), method="studentized")


def test_interval_format_and_frozen() -> None:
    ci = Interval(0.123, 0.11, 0.136, 10, 0.95, "Student t")
    assert ci.format(3) == "0.123 [0.110, 0.136]"
    assert ci.format(1) == "0.1 [0.1, 0.1]"
    assert str(ci) == "0.123 [0.110, 0.136] (95% Student t, n=10)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        ci.mean = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match=r"format\(\) needs a scalar interval"):
        mean_ci(np.ones((3, 2)) * [1.0, 2.0] + np.arange(3)[:, None]).format()
