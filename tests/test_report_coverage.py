"""The bootstrap CIs cover the true value at about the nominal 95% over repeated synthetic draws."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from benchmark.report import aggregates as agg

TASK_MEANS = np.array([0.3, 0.4, 0.5, 0.6, 0.7])
"""Symmetric around 0.5: the mixture of the tasks' normal score distributions is symmetric, so its
IQM (25% trimmed mean), the mean of task means and the median of task means are all 0.5."""
SIGMA = 0.1
RUNS = 10
DRAWS = 200


def _true_gap() -> float:
    """1 − E[min(X, 1)] over tasks, X ~ N(μ, σ): E[min(X, 1)] = μ − E[(X − 1)+]."""
    d = (1 - TASK_MEANS) / SIGMA
    excess = SIGMA * stats.norm.pdf(d) - (1 - TASK_MEANS) * stats.norm.sf(d)
    return float(1 - np.mean(TASK_MEANS - excess))


def test_aggregate_cis_cover_at_about_the_nominal_rate() -> None:
    truth = {"IQM": 0.5, "Mean": 0.5, "Median": 0.5, "Optimality gap": _true_gap()}
    rng = np.random.default_rng(2021)
    hits = dict.fromkeys(truth, 0)
    for draw in range(DRAWS):
        scores = TASK_MEANS + SIGMA * rng.standard_normal((RUNS, len(TASK_MEANS)))
        intervals = agg.aggregate_intervals({"m": scores}, reps=1000, seed=draw)["m"]
        for metric, value in truth.items():
            hits[metric] += intervals[metric].low <= value <= intervals[metric].high
    rates = {m: h / DRAWS for m, h in hits.items()}
    # percentile bootstrap with 10 runs per task under-covers slightly (about 93%); the binomial
    # standard error of a rate near 0.94 over 200 draws is about 0.017
    for metric in ("IQM", "Mean", "Optimality gap"):
        assert 0.88 <= rates[metric] <= 0.99, rates
    # the median of 5 task means is the roughest: only its plausibility is checked
    assert 0.80 <= rates["Median"] <= 1.0, rates


@pytest.mark.parametrize(("runs", "floor"), [(5, 0.75), (10, 0.87)])
def test_per_task_cis_cover_at_about_the_nominal_rate(runs: int, floor: float) -> None:
    rng = np.random.default_rng(runs)
    draws = 400
    hits = 0
    for draw in range(draws):
        values = 0.5 + SIGMA * rng.standard_normal(runs)
        _, low, high = agg.bootstrap_mean(values, seed=draw, reps=2000)
        hits += bool(low[0] <= 0.5 <= high[0])
    rate = hits / draws
    # the percentile bootstrap of a mean under-covers with few runs (about 0.81 measured here at 5
    # runs, 0.92 at 10); the report says so next to the per-task intervals
    assert floor <= rate <= 0.99, rate


def test_probability_of_improvement_ci_covers_its_truth() -> None:
    """X ~ N(0.55, σ), Y ~ N(0.5, σ) per task: P(X > Y) = Φ(0.05 / (σ√2))."""
    truth = float(stats.norm.cdf(0.05 / (SIGMA * np.sqrt(2))))
    rng = np.random.default_rng(7)
    draws, hits = 60, 0
    for draw in range(draws):
        x = 0.55 + SIGMA * rng.standard_normal((RUNS, 3))
        y = 0.5 + SIGMA * rng.standard_normal((RUNS, 3))
        interval = agg.improvement_interval(x, y, "x > y", reps=500, seed=draw)
        hits += interval.low <= truth <= interval.high
    assert hits / draws >= 0.85, hits / draws
