"""The study statistics against scipy on fixed data.

The IQM is scipy.stats.trim_mean(x, 0.25); the percentile bootstrap is
compared with scipy.stats.bootstrap(method="percentile"), whose resampling
differs from ours, so the intervals agree up to the Monte Carlo error of the
replicates (checked at a tolerance a few times that error, and far below the
interval's width); the stratified bootstrap is scipy's bootstrap of several
independent samples; probability of improvement is the Mann-Whitney U
statistic over n m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sapsom_rs.studies import stats
from scipy import stats as sps

#: Fixed data: 20 seeds of a skewed score with ties, and 13 of another.
X = np.round(np.random.default_rng(11).gamma(2.0, 0.3, size=20), 2)
Y = np.round(np.random.default_rng(12).gamma(2.0, 0.25, size=13), 2)
REPS = 20_000


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 10, 13, 20])
def test_iqm_is_scipy_trim_mean(n: int) -> None:
    x = X[:n]
    assert stats.interquartile_mean(x) == pytest.approx(sps.trim_mean(x, 0.25), rel=1e-12)
    assert stats.aggregate_iqm(x) == pytest.approx(sps.trim_mean(x, 0.25), rel=1e-12)


def test_iqm_of_ten_is_the_mean_of_the_middle_six() -> None:
    x = np.arange(10.0)[::-1]
    assert stats.interquartile_mean(x) == pytest.approx(np.mean(np.arange(2.0, 8.0)))


def test_iqm_over_runs_and_tasks_pools_all_cells() -> None:
    scores = np.stack([X[:12], Y[:12]], axis=1)
    assert stats.aggregate_iqm(scores) == pytest.approx(sps.trim_mean(scores, 0.25, axis=None))
    assert stats.aggregate_mean(scores) == pytest.approx(np.mean(scores))
    assert stats.aggregate_median(scores) == pytest.approx(np.median(np.mean(scores, axis=0)))


def _scipy_interval(data: tuple[np.ndarray, ...], statistic: object) -> tuple[float, float]:
    result = sps.bootstrap(
        data,
        statistic,
        method="percentile",
        n_resamples=REPS,
        paired=False,
        vectorized=True,
        random_state=np.random.default_rng(5),
        axis=-1,
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [
        (stats.aggregate_mean, lambda x, axis: np.mean(x, axis=axis)),
        (stats.aggregate_iqm, lambda x, axis: sps.trim_mean(x, 0.25, axis=axis)),
    ],
    ids=["mean", "iqm"],
)
def test_bootstrap_interval_matches_scipy(ours: stats.Statistic, theirs: object) -> None:
    interval = stats.stratified_bootstrap_interval(X, ours, reps=REPS, seed=3)
    low, high = _scipy_interval((X,), theirs)
    width = high - low
    # Monte Carlo error of a 2.5 % quantile of 20,000 replicates: about 1 % of the width.
    assert interval.low == pytest.approx(low, abs=0.04 * width)
    assert interval.high == pytest.approx(high, abs=0.04 * width)
    assert interval.low < stats.aggregate_mean(X) < interval.high


def test_stratified_bootstrap_is_scipy_with_one_sample_per_task() -> None:
    """Two tasks with different numbers of runs are not a (runs, tasks)
    array; two with the same are: scipy resamples each sample apart."""
    a, b = X[:13], Y
    scores = np.stack([a, b], axis=1)
    interval = stats.stratified_bootstrap_interval(scores, stats.aggregate_mean, reps=REPS)

    def mean_of_task_means(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        return (np.mean(x, axis=axis) + np.mean(y, axis=axis)) / 2

    low, high = _scipy_interval((a, b), mean_of_task_means)
    width = high - low
    assert interval.low == pytest.approx(low, abs=0.04 * width)
    assert interval.high == pytest.approx(high, abs=0.04 * width)


def test_stratified_bootstrap_keeps_the_tasks_apart() -> None:
    """Each replicate's column t holds only task t's values."""
    scores = np.stack([np.zeros(6), np.ones(6)], axis=1)

    def column_ranges(samples: np.ndarray) -> np.ndarray:
        assert samples.shape == (100, 6, 2)
        assert np.all(samples[..., 0] == 0.0)
        assert np.all(samples[..., 1] == 1.0)
        return np.mean(samples, axis=(-2, -1))

    interval = stats.stratified_bootstrap_interval(scores, column_ranges, reps=100)
    assert interval == stats.Interval(0.5, 0.5)


def test_bootstrap_is_a_function_of_data_and_seed() -> None:
    first = stats.stratified_bootstrap_interval(X, reps=500, seed=1)
    assert stats.stratified_bootstrap_interval(X, reps=500, seed=1) == first
    assert stats.stratified_bootstrap_interval(X, reps=500, seed=2) != first


def test_probability_of_improvement_is_mann_whitney() -> None:
    u = sps.mannwhitneyu(X, Y, alternative="two-sided").statistic
    assert stats.probability_of_improvement(X, Y) == pytest.approx(u / (len(X) * len(Y)))
    # Ties count half: equal samples give 0.5, and P(X > Y) + P(Y > X) = 1.
    assert stats.probability_of_improvement(X, X) == pytest.approx(0.5)
    total = stats.probability_of_improvement(X, Y) + stats.probability_of_improvement(Y, X)
    assert total == pytest.approx(1.0)
    assert stats.probability_of_improvement([1.0, 2.0], [2.0]) == pytest.approx(0.25)


def test_probability_of_improvement_averages_tasks() -> None:
    x = np.stack([X[:10], X[10:]], axis=1)
    y = np.stack([Y[:10], Y[3:]], axis=1)
    per_task = [stats.probability_of_improvement(x[:, t], y[:, t]) for t in range(2)]
    assert stats.probability_of_improvement(x, y) == pytest.approx(np.mean(per_task))


def test_probability_of_improvement_interval_matches_scipy() -> None:
    interval = stats.probability_of_improvement_interval(X, Y, reps=REPS, seed=4)

    def poi(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        xs, ys = x[..., :, None], y[..., None, :]
        return np.mean((xs > ys) + 0.5 * (xs == ys), axis=(-2, -1))

    low, high = _scipy_interval((X, Y), poi)
    width = high - low
    assert interval.low == pytest.approx(low, abs=0.04 * width)
    assert interval.high == pytest.approx(high, abs=0.04 * width)
    assert interval.low < stats.probability_of_improvement(X, Y) < interval.high


def test_summarize() -> None:
    s = stats.summarize(X, reps=2000)
    assert s.n == 20
    assert s.nan == 0
    assert s.mean == pytest.approx(np.mean(X))
    assert s.median == pytest.approx(np.median(X))
    assert s.std == pytest.approx(np.std(X, ddof=1))
    assert s.iqm == pytest.approx(sps.trim_mean(X, 0.25))
    assert s.ci_low < s.iqm < s.ci_high
    assert (s.min, s.max) == (X.min(), X.max())


def test_summarize_drops_nan_and_handles_tiny_samples() -> None:
    s = stats.summarize([0.5, math.nan, 0.7], reps=200)
    assert (s.n, s.nan) == (2, 1)
    assert s.mean == pytest.approx(0.6)
    one = stats.summarize([0.25], reps=200)
    assert (one.std, one.ci_low, one.ci_high) == (0.0, 0.25, 0.25)
    none = stats.summarize([math.nan], reps=200)
    assert none.n == 0
    assert math.isnan(none.mean)


@pytest.mark.parametrize(
    "call",
    [
        lambda: stats.stratified_bootstrap_interval([], reps=10),
        lambda: stats.stratified_bootstrap_interval(X, reps=0),
        lambda: stats.stratified_bootstrap_interval(X, confidence=1.0),
        lambda: stats.probability_of_improvement(np.ones((3, 2)), np.ones((3, 1))),
    ],
    ids=["empty", "no replicates", "confidence 1", "tasks differ"],
)
def test_bad_input_is_a_value_error(call: object) -> None:
    with pytest.raises(ValueError, match=r"must|tasks|need"):
        call()  # type: ignore[operator]
