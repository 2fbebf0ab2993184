"""Per-task estimates several sections show: a method's mean final score on a task and its
training-episode curve, each with a seeded bootstrap 95% CI (the same numbers wherever shown)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.load import CellRecord, TaskInfo

TRAINING_BINS = 50
"""Training-episode curves: each run's episodes are averaged in this many equal env-step bins."""


def task_interval(context: ReportContext, method: str, task: str) -> Interval | None:
    """The mean final score of the method's finished runs on the task.

    Args:
        context: the scored results.
        method: a method label (`sac`, `sac:small`).
        task: a task name.

    Returns:
        The mean over runs with a percentile bootstrap 95% CI (NaN bounds below 2 runs), or None
        if the method has no finished run on the task.
    """
    runs = context.runs(method, task)
    if not runs:
        return None
    mean, low, high = agg.bootstrap_mean(
        np.array([r.score for r in runs]),
        context.seed("task", method, task),
        context.options.task_reps,
    )
    return Interval(float(mean[0]), float(low[0]), float(high[0]))


@dataclass(frozen=True)
class TrainingCurve:
    """A method's training-episode scores on one task: mean over runs per env-step bin."""

    curve: fig.Curve
    """Its steps are the ends of the bins every run has episodes in."""
    starts: np.ndarray
    """The start of each of those bins."""

    def final(self) -> Interval:
        """The mean score in the last bin, with its 95% CI."""
        curve = self.curve
        return Interval(float(curve.mean[-1]), float(curve.low[-1]), float(curve.high[-1]))


def training_scores(cell: CellRecord, info: TaskInfo) -> np.ndarray | None:
    """Each training episode's score on the task's scale.

    Args:
        cell: a finished cell with its episode log.
        info: the cell's task.

    Returns:
        One score per episode, or None where the task is success-scored but the env reports no
        success.
    """
    if info.score is None:
        return cell.episode_returns.astype(float)
    if info.score.kind == "success":
        successes = cell.episode_successes
        return None if np.isnan(successes).any() else successes.astype(float)
    return (cell.episode_returns - info.score.low) / (info.score.high - info.score.low)


def _bin_means(steps: np.ndarray, scores: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The mean score of the episodes ending in each bin (NaN where none ends there).

    Args:
        steps: each episode's last env step.
        scores: each episode's score.
        edges: TRAINING_BINS + 1 bin edges; an episode ending at step s is in bin i where
            edges[i] < s <= edges[i+1].

    Returns:
        TRAINING_BINS means.
    """
    index = np.clip(np.searchsorted(edges, steps) - 1, 0, None)
    index = np.minimum(index, TRAINING_BINS - 1)
    sums = np.bincount(index, scores, minlength=TRAINING_BINS)
    counts = np.bincount(index, minlength=TRAINING_BINS)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / counts, np.nan)


def training_curve(context: ReportContext, method: str, task: str) -> TrainingCurve | None:
    """The training-episode curve of a method on a task (the exploring policy's episodes).

    Each finished run's episodes.csv is averaged in `TRAINING_BINS` equal bins of env steps up
    to the largest budget; the bins every run has an episode in are kept, with the mean over
    runs and a bootstrap band.

    Args:
        context: the scored results.
        method: a method label.
        task: a task name.

    Returns:
        The curve, or None where no finished run has a usable episode log or no bin is kept.
    """
    info = context.results.tasks[task]
    runs = [
        (cell, scores)
        for cell in context.cells(method, task)
        if cell.status == "done" and len(cell.episode_steps)
        if (scores := training_scores(cell, info)) is not None
    ]
    if not runs:
        return None
    budget = max(c.budget or int(c.episode_steps[-1]) for c, _ in runs)
    edges = np.linspace(0.0, float(budget), TRAINING_BINS + 1)
    matrix = np.array([_bin_means(c.episode_steps, scores, edges) for c, scores in runs])
    keep = np.isfinite(matrix).all(axis=0)  # bins every run has episodes in
    if not keep.any():
        return None
    mean, low, high = agg.bootstrap_mean(
        matrix[:, keep], context.seed("training", method, task), context.options.curve_reps
    )
    curve = fig.Curve(edges[1:][keep], mean, low, high, len(runs))
    return TrainingCurve(curve, edges[:-1][keep])
