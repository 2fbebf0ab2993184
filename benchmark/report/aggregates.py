"""Aggregates across tasks with rliable (Agarwal et al. 2021), and per-task bootstrap intervals.

Across tasks: median, IQM, mean and optimality gap of the normalised final scores, each with a
stratified bootstrap percentile 95% CI (`rliable.library.get_interval_estimates`: runs resampled
within each task), performance profiles (`create_performance_profile`) and the probability of
improvement between two methods (`StratifiedIndependentBootstrap` through
`get_interval_estimates`).

rliable's bootstraps draw from numpy's global RNG and ignore `random_state`, so every call here
seeds `np.random` right before it, with a seed derived from the report's seed and what the call
estimates (the method's name, the pair), and restores the global state afterwards: the same
results give the same intervals, and adding a method does not move the others' intervals.

The metric functions handed to rliable are vectorised equivalents of `rliable.metrics`' (the same
values; the tests check it): scipy's `trim_mean` and `mannwhitneyu` cost ~10× more per bootstrap
replicate, which at rliable's recommended 50,000 replicates is the difference between seconds and
minutes.

Per task (curves, the final-score table, ablation and sweep tables) the interval is a percentile
bootstrap of the mean over runs, vectorised with a seeded `numpy.random.Generator`.
"""

from __future__ import annotations

import contextlib
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

AGGREGATE_METRICS = ("Median", "IQM", "Mean", "Optimality gap")
"""The order of `all_aggregates`' values."""

AGGREGATE_REPS = 50_000
"""rliable's default (and recommended) replicates for interval estimates."""
PROFILE_REPS = 2_000
"""rliable's default replicates for performance profiles (and its examples' for P(X > Y))."""
TASK_REPS = 10_000
"""Replicates of the per-task bootstraps (vectorised, cheap)."""
CONFIDENCE = 0.95


def derive_seed(seed: int, *parts: str) -> int:
    """A 32-bit seed from the report's seed and labels (stable across Python runs)."""
    key = zlib.crc32("\x1f".join(parts).encode())
    return int(np.random.SeedSequence([seed, key]).generate_state(1)[0])


@contextlib.contextmanager
def seeded_global_rng(seed: int) -> Iterator[None]:
    """Seed numpy's global RNG (which rliable uses) for a block, then restore its state."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


# ----------------------------------------------------------------------------------------------
# Metric functions on a (runs × tasks) matrix (equal to rliable.metrics', vectorised)


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean over all runs and tasks (scipy's 25% `trim_mean`)."""
    flat = np.sort(scores, axis=None)
    cut = int(0.25 * flat.size)
    return float(flat[cut : flat.size - cut].mean())


def mean_of_task_means(scores: np.ndarray) -> float:
    return float(scores.mean(axis=0).mean())


def median_of_task_means(scores: np.ndarray) -> float:
    return float(np.median(scores.mean(axis=0)))


def optimality_gap(scores: np.ndarray, gamma: float = 1.0) -> float:
    """How far the scores fall short of `gamma` on average (scores above it count as gamma)."""
    return float(gamma - np.minimum(scores, gamma).mean())


def all_aggregates(scores: np.ndarray) -> np.ndarray:
    """[median, IQM, mean, optimality gap] (AGGREGATE_METRICS) in one pass per replicate."""
    flat = np.sort(scores, axis=None)
    n = flat.size
    cut = int(0.25 * n)
    task_means = np.sort(scores.mean(axis=0))
    m = task_means.size
    median = task_means[m // 2] if m % 2 else 0.5 * (task_means[m // 2 - 1] + task_means[m // 2])
    return np.array(
        [
            median,
            flat[cut : n - cut].mean(),
            task_means.mean(),
            1.0 - np.minimum(flat, 1.0).mean(),
        ]
    )


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) of a random run of X against one of Y on the same task, averaged over tasks.

    Ties count half: the Mann-Whitney U statistic over (runs_x × runs_y), as rliable computes it.
    """
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float((greater + 0.5 * ties).mean())


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of all runs' scores above each threshold τ (rliable's score distribution)."""
    return np.asarray((scores.reshape(-1, 1) > taus.reshape(1, -1)).mean(axis=0))


# ----------------------------------------------------------------------------------------------
# rliable wrappers


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval."""

    estimate: float
    low: float
    high: float


def interval_estimates(
    data: np.ndarray | Sequence[np.ndarray],
    func: Callable[..., np.ndarray | float],
    reps: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rliable's stratified bootstrap of `func` (point, low, high), seeded.

    `data` is one (runs × tasks) matrix (StratifiedBootstrap) or several
    (StratifiedIndependentBootstrap, each resampled on its own).
    """
    from rliable import library

    def vector(*args: np.ndarray) -> np.ndarray:
        return np.atleast_1d(np.asarray(func(*args), dtype=float))

    with seeded_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            {"x": data if isinstance(data, np.ndarray) else list(data)},
            vector,
            reps=reps,
            confidence_interval_size=CONFIDENCE,
        )
    point = np.atleast_1d(np.asarray(points["x"], dtype=float))
    interval = np.asarray(intervals["x"], dtype=float).reshape(2, -1)
    return point, interval[0], interval[1]


def aggregate_intervals(
    matrices: dict[str, np.ndarray], reps: int = AGGREGATE_REPS, seed: int = 0
) -> dict[str, dict[str, Interval]]:
    """method → metric (AGGREGATE_METRICS) → estimate and stratified bootstrap 95% CI."""
    out = {}
    for method, scores in matrices.items():
        point, low, high = interval_estimates(
            scores, all_aggregates, reps, derive_seed(seed, "aggregates", method)
        )
        out[method] = {
            name: Interval(float(p), float(lo), float(hi))
            for name, p, lo, hi in zip(AGGREGATE_METRICS, point, low, high, strict=True)
        }
    return out


def performance_profiles(
    matrices: dict[str, np.ndarray], taus: np.ndarray, reps: int = PROFILE_REPS, seed: int = 0
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """method → (profile, low, high) at each τ: the fraction of runs scoring above τ."""
    from rliable import library

    def profile(scores: np.ndarray, tau_list: np.ndarray) -> np.ndarray:
        return score_distribution(scores, np.asarray(tau_list))

    out = {}
    for method, scores in matrices.items():
        with seeded_global_rng(derive_seed(seed, "profile", method)):
            profiles, cis = library.create_performance_profile(
                {method: scores}, taus, custom_profile_func=profile, reps=reps
            )
        out[method] = (
            np.asarray(profiles[method], dtype=float),
            np.asarray(cis[method][0], dtype=float),
            np.asarray(cis[method][1], dtype=float),
        )
    return out


def improvement_interval(
    x: np.ndarray, y: np.ndarray, label: str, reps: int = PROFILE_REPS, seed: int = 0
) -> Interval:
    """P(X > Y) with its independent stratified bootstrap 95% CI (`label` names the pair)."""
    point, low, high = interval_estimates(
        [x, y], probability_of_improvement, reps, derive_seed(seed, "poi", label)
    )
    return Interval(float(point[0]), float(low[0]), float(high[0]))


def difference_intervals(
    x: np.ndarray, y: np.ndarray, label: str, reps: int = AGGREGATE_REPS, seed: int = 0
) -> dict[str, Interval]:
    """IQM(X) − IQM(Y) and mean(X) − mean(Y) across tasks, with independent bootstrap CIs."""

    def differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.array([iqm(a) - iqm(b), mean_of_task_means(a) - mean_of_task_means(b)])

    point, low, high = interval_estimates(
        [x, y], differences, reps, derive_seed(seed, "difference", label)
    )
    return {
        name: Interval(float(p), float(lo), float(hi))
        for name, p, lo, hi in zip(("IQM", "Mean"), point, low, high, strict=True)
    }


# ----------------------------------------------------------------------------------------------
# Per-task bootstraps (own, vectorised)


def _percentiles(stats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    alpha = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(stats, [alpha, 100 - alpha], axis=0)
    return np.asarray(low), np.asarray(high)


def bootstrap_mean(
    values: np.ndarray, seed: int, reps: int = TASK_REPS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs (axis 0) with a percentile bootstrap 95% CI; NaN CI for fewer than 2 runs.

    `values` is (runs,) or (runs, points): each point (e.g. each evaluation step) gets its own
    interval from the same resampled runs.
    """
    values = np.asarray(values, dtype=float)
    mean = values.mean(axis=0)
    if values.shape[0] < 2:
        nan = np.full_like(np.atleast_1d(mean), np.nan)
        return np.atleast_1d(mean), nan, nan.copy()
    rng = np.random.default_rng(seed)
    index = rng.integers(0, values.shape[0], size=(reps, values.shape[0]))
    stats = values[index].mean(axis=1)
    low, high = _percentiles(stats)
    return np.atleast_1d(mean), np.atleast_1d(low), np.atleast_1d(high)


def bootstrap_difference(
    x: np.ndarray, y: np.ndarray, seed: int, reps: int = TASK_REPS
) -> Interval:
    """mean(x) − mean(y) with an independent percentile bootstrap 95% CI (NaN below 2 runs)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    estimate = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return Interval(estimate, float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    bx = x[rng.integers(0, len(x), size=(reps, len(x)))].mean(axis=1)
    by = y[rng.integers(0, len(y), size=(reps, len(y)))].mean(axis=1)
    low, high = _percentiles(bx - by)
    return Interval(estimate, float(low), float(high))


def bootstrap_task_mean(
    columns: Sequence[np.ndarray], seed: int, reps: int = TASK_REPS
) -> Interval:
    """Mean over tasks of each task's mean over runs, runs resampled within each task (stratified).

    Tasks may have different numbers of runs. NaN CI if no task has 2 runs or more.
    """
    arrays = [np.asarray(c, dtype=float) for c in columns]
    estimate = float(np.mean([a.mean() for a in arrays]))
    if all(len(a) < 2 for a in arrays):
        return Interval(estimate, float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    total = np.zeros(reps)
    for a in arrays:
        total += a[rng.integers(0, len(a), size=(reps, len(a)))].mean(axis=1)
    low, high = _percentiles(total / len(arrays))
    return Interval(estimate, float(low), float(high))
