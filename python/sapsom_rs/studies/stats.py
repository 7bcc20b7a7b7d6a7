"""Statistics over seeds, the way "Deep RL at the edge of the statistical
precipice" (Agarwal et al. 2021, the rliable library) asks for them.

Shapes follow rliable: ``scores`` is an array of shape ``(runs, tasks)``, one
row per seed and one column per task (a stratum). A study's single metric is
one task, so ``scores`` is then ``(seeds, 1)``; a 1-D array is read as that.

Definitions (``x`` the ``n`` values of one metric over seeds, sorted
``x_(1) <= ... <= x_(n)``):

- **mean** ``sum(x) / n``; **median** the middle value (the mean of the two
  middle ones for even ``n``); **std** the sample standard deviation
  ``sqrt(sum((x - mean)^2) / (n - 1))`` (0 for ``n = 1``).
- **interquartile mean (IQM)**, rliable's ``aggregate_iqm``: the 25 % trimmed
  mean ``scipy.stats.trim_mean(x, 0.25)`` over all ``runs x tasks`` cells.
  It cuts ``g = floor(0.25 n)`` values from each end and averages the
  ``n - 2 g`` left: the trimming is *conservative* when ``0.25 n`` is not an
  integer (no fractional weights), so for ``n = 10`` it is the mean of the
  middle 6 values (60 %), for ``n = 20`` of the middle 10 (exactly 50 %), and
  for ``n < 4`` it is the plain mean.
- **95 % stratified bootstrap interval** (rliable's ``StratifiedBootstrap``
  with ``method="percentile"``): each of ``reps`` replicates draws, within
  every task independently, ``runs`` rows with replacement; the statistic is
  computed on each replicate, and the interval is the ``2.5`` and ``97.5``
  percentiles of the replicates (numpy's linear interpolation). The
  resampling generator is ``numpy.random.default_rng(seed)``, so an interval
  is a pure function of the data and the seed. A constant sample gives a
  zero-width interval; NaN values (a run that could not measure) are dropped
  before anything is computed, per task.
- **probability of improvement** (rliable's ``probability_of_improvement``):
  for settings X and Y with values ``x_i`` and ``y_j`` on one task,
  ``P(X > Y) = 1/(n m) sum_i sum_j S(x_i, y_j)`` with ``S = 1`` if
  ``x_i > y_j``, ``1/2`` if equal, ``0`` otherwise (the Mann-Whitney U
  statistic divided by ``n m``), averaged over tasks. Its interval bootstraps
  X's and Y's runs independently (each is its own stratum) and takes the
  percentiles as above.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "CONFIDENCE",
    "REPS",
    "Interval",
    "Summary",
    "aggregate_iqm",
    "aggregate_mean",
    "aggregate_median",
    "interquartile_mean",
    "probability_of_improvement",
    "probability_of_improvement_interval",
    "stratified_bootstrap_interval",
    "summarize",
]

Array = npt.NDArray[np.float64]
#: A statistic of ``(..., runs, tasks)`` scores: one value per leading index
#: (a float for a plain ``(runs, tasks)`` array), so a bootstrap computes all
#: its replicates in one call.
Statistic = Callable[[Array], Any]

#: The interval's coverage and the bootstrap's replicates used by studies.
CONFIDENCE = 0.95
REPS = 10_000


def _as_runs_tasks(scores: npt.ArrayLike) -> Array:
    a = np.asarray(scores, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim < 2 or a.shape[-2] == 0:
        raise ValueError(
            f"scores must be (runs,) or (..., runs, tasks) with runs >= 1, got {a.shape}"
        )
    return a


def _scalar(value: Array) -> Any:
    return float(value) if np.ndim(value) == 0 else value


def _trimmed_last(x: Array) -> Array:
    """The 25 % trimmed mean along the last axis (see the module docstring)."""
    n = x.shape[-1]
    cut = int(0.25 * n)
    return np.asarray(np.mean(np.sort(x, axis=-1)[..., cut : n - cut], axis=-1))


def interquartile_mean(values: npt.ArrayLike) -> float:
    """The 25 % trimmed mean of all values: ``floor(n / 4)`` cut from each
    end of the sorted values, the rest averaged (``scipy.stats.trim_mean(x,
    0.25)``; see the module docstring). NaN for no values."""
    x = np.asarray(values, dtype=np.float64).ravel()
    return math.nan if len(x) == 0 else float(_trimmed_last(x))


def aggregate_iqm(scores: npt.ArrayLike) -> Any:
    """rliable's ``aggregate_iqm``: the IQM over all ``runs x tasks`` cells
    (per leading index of a ``(..., runs, tasks)`` array)."""
    a = _as_runs_tasks(scores)
    return _scalar(_trimmed_last(a.reshape(*a.shape[:-2], -1)))


def aggregate_mean(scores: npt.ArrayLike) -> Any:
    """rliable's ``aggregate_mean``: the mean over runs of each task, averaged over tasks."""
    return _scalar(np.mean(np.mean(_as_runs_tasks(scores), axis=-2), axis=-1))


def aggregate_median(scores: npt.ArrayLike) -> Any:
    """rliable's ``aggregate_median``: the median of the per-task means over runs."""
    return _scalar(np.median(np.mean(_as_runs_tasks(scores), axis=-2), axis=-1))


@dataclass(frozen=True)
class Interval:
    low: float
    high: float


def _percentiles(replicates: Array, confidence: float) -> Interval:
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(replicates, [100.0 * alpha, 100.0 * (1.0 - alpha)])
    return Interval(float(low), float(high))


def _check(confidence: float, reps: int) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps}")


@functools.lru_cache(maxsize=64)
def _indices(seed: int, reps: int, shapes: tuple[tuple[int, int], ...]) -> tuple[Any, ...]:
    """The row indices of ``reps`` stratified replicates for each ``(runs,
    tasks)`` shape, drawn in turn from ``default_rng(seed)``: a pure function
    of its arguments, cached because a study bootstraps many metrics of the
    same shape."""
    rng = np.random.default_rng(seed)
    out = []
    for runs, tasks in shapes:
        index = rng.integers(0, runs, size=(reps, runs, tasks))
        index.flags.writeable = False
        out.append(index)
    return tuple(out)


def _resample(a: Array, index: Any) -> Array:
    """Stratified replicates of ``(runs, tasks)`` scores as a ``(reps, runs,
    tasks)`` array: column ``t`` of replicate ``r`` holds the rows
    ``index[r, :, t]`` of task ``t`` (drawn with replacement)."""
    return np.asarray(a[index, np.arange(a.shape[1])])


def stratified_bootstrap_interval(
    scores: npt.ArrayLike,
    statistic: Statistic = aggregate_iqm,
    *,
    confidence: float = CONFIDENCE,
    reps: int = REPS,
    seed: int = 0,
) -> Interval:
    """The percentile interval of ``statistic`` under the stratified
    bootstrap: every replicate resamples the runs of each task independently,
    with replacement (see the module docstring)."""
    _check(confidence, reps)
    a = _as_runs_tasks(scores)
    if a.ndim != 2:
        raise ValueError(f"scores must be (runs,) or (runs, tasks), got {a.shape}")
    (index,) = _indices(seed, reps, (a.shape,))
    replicates = np.asarray(statistic(_resample(a, index)))
    return _percentiles(replicates.reshape(reps), confidence)


def _poi(x: Array, y: Array) -> Any:
    """``P(X > Y)`` with ties half, averaged over tasks, for ``(..., n,
    tasks)`` and ``(..., m, tasks)`` scores."""
    xs, ys = x[..., :, None, :], y[..., None, :, :]
    score = np.mean((xs > ys) + 0.5 * (xs == ys), axis=(-3, -2))
    return _scalar(np.mean(score, axis=-1))


def _pair(scores_x: npt.ArrayLike, scores_y: npt.ArrayLike) -> tuple[Array, Array]:
    x, y = _as_runs_tasks(scores_x), _as_runs_tasks(scores_y)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1]:
        raise ValueError(f"need (runs, tasks) scores with the same tasks: {x.shape}, {y.shape}")
    return x, y


def probability_of_improvement(scores_x: npt.ArrayLike, scores_y: npt.ArrayLike) -> float:
    """``P(X > Y)``, ties counted half, averaged over tasks (columns); ``x``
    and ``y`` may have different numbers of runs but the same tasks."""
    return float(_poi(*_pair(scores_x, scores_y)))


def probability_of_improvement_interval(
    scores_x: npt.ArrayLike,
    scores_y: npt.ArrayLike,
    *,
    confidence: float = CONFIDENCE,
    reps: int = REPS,
    seed: int = 0,
) -> Interval:
    """The percentile interval of :func:`probability_of_improvement`, the runs
    of ``x`` and of ``y`` resampled independently within each task."""
    _check(confidence, reps)
    x, y = _pair(scores_x, scores_y)
    ix, iy = _indices(seed, reps, (x.shape, y.shape))
    replicates = np.asarray(_poi(_resample(x, ix), _resample(y, iy)))
    return _percentiles(replicates, confidence)


@dataclass(frozen=True)
class Summary:
    """One metric of one setting over its seeds (NaNs dropped first)."""

    n: int
    nan: int
    mean: float
    median: float
    iqm: float
    std: float
    ci_low: float
    ci_high: float
    min: float
    max: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize(
    values: npt.ArrayLike, *, confidence: float = CONFIDENCE, reps: int = REPS, seed: int = 0
) -> Summary:
    """Mean, median, IQM, std and the stratified-bootstrap interval of the
    IQM of one metric's values over seeds (one task). All NaN (or no values)
    gives NaN statistics with ``n = 0``."""
    raw = np.asarray(values, dtype=np.float64).ravel()
    x = raw[~np.isnan(raw)]
    nan_count = int(len(raw) - len(x))
    if len(x) == 0:
        return Summary(0, nan_count, *([math.nan] * 8))
    interval = stratified_bootstrap_interval(
        x, aggregate_iqm, confidence=confidence, reps=reps, seed=seed
    )
    return Summary(
        n=len(x),
        nan=nan_count,
        mean=float(np.mean(x)),
        median=float(np.median(x)),
        iqm=interquartile_mean(x),
        std=float(np.std(x, ddof=1)) if len(x) > 1 else 0.0,
        ci_low=interval.low,
        ci_high=interval.high,
        min=float(np.min(x)),
        max=float(np.max(x)),
    )
