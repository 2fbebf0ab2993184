"""Scores: each evaluation normalised by its task's metadata, and a run's final score by one rule.

The normalised score of an evaluation is `Score.normalise(return, success)` of its task (for
`kind="return"`: (return − low) / (high − low); for `kind="success"`: the success rate). Tasks
without normalisation keep the raw return and are flagged; they enter the per-task tables and
curves but not the aggregates across tasks (averaging raw returns of different tasks means
nothing).

The final score of a run is the mean of its last K evaluations' scores (default K = 3): a run's
last evaluations are the ones at the end of the same budget for every algorithm, and averaging a
few of them lowers the variance of a single noisy evaluation.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: `report --help` and the CLI's parser need no pandas
    from benchmark.report.load import CellRecord, Results, TaskInfo

DEFAULT_LAST_K = 3


@dataclass(frozen=True)
class FinalScoreRule:
    """How a run's evaluations reduce to its final score."""

    last_k: int = DEFAULT_LAST_K

    def __post_init__(self) -> None:
        if self.last_k < 1:
            raise ValueError(f"last_k must be at least 1, got {self.last_k}")

    def describe(self, of: str = "scores") -> str:
        """The rule in words, for the report (`of`: what it averages)."""
        return (
            f"the mean of the last {self.last_k} evaluations' {of} of each finished run "
            f"(all of them where a run has fewer than {self.last_k})"
        )

    def final(self, scores: np.ndarray) -> float:
        """The final score of one run from its scores in step order."""
        if not len(scores):
            raise ValueError("a run without evaluations has no final score")
        return float(np.mean(scores[-self.last_k :]))


def eval_scores(cell: CellRecord, task: TaskInfo) -> np.ndarray:
    """The normalised score of each of a run's evaluations (raw return if the task has none)."""
    if task.score is None:
        return cell.returns.astype(float)
    score = task.score
    return np.array(
        [score.normalise(r, s) for r, s in zip(cell.returns, cell.successes, strict=True)],
        dtype=float,
    )


@dataclass(frozen=True)
class RunScore:
    """One finished run's final score."""

    method: str
    algorithm: str
    variant: str
    task: str
    seed: int
    folder: str
    score: float
    normalised: bool
    evaluations: int


def run_scores(results: Results, rule: FinalScoreRule) -> list[RunScore]:
    """The final score of every done run, in the order of suite.json's cells."""
    out = []
    for cell in results.cells:
        if cell.status != "done":
            continue
        task = results.tasks[cell.task]
        out.append(
            RunScore(
                method=cell.method,
                algorithm=cell.algorithm,
                variant=cell.variant,
                task=cell.task,
                seed=cell.seed,
                folder=cell.folder,
                score=rule.final(eval_scores(cell, task)),
                normalised=task.normalised,
                evaluations=len(cell.steps),
            )
        )
    return out


def scores_by_cell(scores: Iterable[RunScore]) -> dict[tuple[str, str], list[RunScore]]:
    """(method, task) → its runs' scores, sorted by seed."""
    table: dict[tuple[str, str], list[RunScore]] = {}
    for s in scores:
        table.setdefault((s.method, s.task), []).append(s)
    return {key: sorted(runs, key=lambda r: r.seed) for key, runs in table.items()}


@dataclass(frozen=True)
class ScoreMatrix:
    """A method's final scores as rliable wants them: (runs × tasks), the same runs per task."""

    method: str
    tasks: tuple[str, ...]
    scores: np.ndarray
    """Shape (runs, tasks): row n holds the n-th seed (in seed order) of each task."""
    dropped: int
    """Runs left out to make the matrix rectangular (tasks with more runs than the fewest)."""


def score_matrix(
    by_cell: Mapping[tuple[str, str], list[RunScore]], method: str, tasks: Sequence[str]
) -> ScoreMatrix | None:
    """The method's (runs × tasks) matrix over `tasks`, or None if a task has no run.

    Where tasks have different numbers of finished runs, every task keeps its first n runs in seed
    order, n the fewest of any task (the report states how many runs this leaves out).
    """
    columns = [[r.score for r in by_cell.get((method, task), [])] for task in tasks]
    if not columns or min(len(c) for c in columns) == 0:
        return None
    n = min(len(c) for c in columns)
    dropped = sum(len(c) - n for c in columns)
    matrix = np.array([c[:n] for c in columns], dtype=float).T
    return ScoreMatrix(method, tuple(tasks), matrix, dropped)
