"""What every report section reads: the results, their final scores and matrices, the options.

`ReportContext.create` computes it once, before any section runs; sections only read it (its
mappings are not to be changed), so no section depends on another having run first.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from benchmark.completeness import CellProgress, completeness
from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.load import CellRecord, Results, TaskLookup, VariantInfo
from benchmark.report.scores import (
    FinalScoreRule,
    RunScore,
    run_scores,
    score_matrix,
    scores_by_cell,
)

Color = tuple[float, float, float]

CURVE_REPS = 2_000


@dataclass(frozen=True)
class ReportOptions:
    """What the report computes and how (every choice is stated in the report)."""

    last_k: int = 3
    """Final score: the mean of a run's last K evaluations."""
    reps: int = agg.AGGREGATE_REPS
    """Bootstrap replicates of the aggregate and ablation intervals (rliable's 50,000)."""
    profile_reps: int = agg.PROFILE_REPS
    """Replicates of performance profiles and probabilities of improvement (rliable's 2,000)."""
    task_reps: int = agg.TASK_REPS
    """Replicates of the per-task intervals."""
    curve_reps: int = CURVE_REPS
    """Replicates of the sample-efficiency bands."""
    seed: int = 0
    """Seed of every bootstrap."""
    lookup: TaskLookup | None = None
    """Task metadata (default: the task registry)."""


@dataclass(frozen=True)
class ReportContext:
    """One results folder, scored: the input of every section."""

    results: Results
    options: ReportOptions
    unlisted: tuple[str, ...]
    """Run folders on disk that suite.json does not list (not scored)."""
    rule: FinalScoreRule
    scores: tuple[RunScore, ...]
    """Every finished run's final score, in the order of suite.json's cells."""
    by_cell: Mapping[tuple[str, str], list[RunScore]]
    """(method, task) → its finished runs' scores, in seed order."""
    cells_of: Mapping[tuple[str, str], tuple[CellRecord, ...]]
    """(method, task) → its planned cells, whatever their status."""
    tasks: tuple[str, ...]
    normalised: tuple[str, ...]
    """The tasks with a normalised score (the only ones in the aggregates)."""
    methods: tuple[str, ...]
    """Every method (algorithm and variant) in suite order."""
    main: tuple[str, ...]
    """The methods that are not sweep points (aggregates, curves and ablations)."""
    variant_of: Mapping[str, VariantInfo]
    algorithm_of: Mapping[str, str]
    colors: Mapping[str, Color]
    """A colour per main method, the same in every figure."""
    matrices: Mapping[str, np.ndarray]
    """Main method → its (runs × normalised tasks) final scores; only methods with finished runs
    on every normalised task."""
    notes: tuple[str, ...]
    """What the scores leave out, and why (the Provenance section lists them)."""
    progress: tuple[CellProgress, ...]
    """Every planned cell's state, in the order of suite.json's cells."""

    @classmethod
    def create(
        cls, results: Results, options: ReportOptions, unlisted: Sequence[str] = ()
    ) -> ReportContext:
        """Score a results folder once.

        Args:
            results: the loaded results folder.
            options: the report's options (final-score rule, bootstrap sizes, seed).
            unlisted: run folders on disk that suite.json does not list.

        Returns:
            The context every section reads.
        """
        rule = FinalScoreRule(options.last_k)
        scores = run_scores(results, rule)
        by_cell = scores_by_cell(scores)
        tasks = tuple(results.tasks)
        normalised = tuple(t for t in tasks if results.tasks[t].normalised)
        methods = tuple(dict.fromkeys(c.method for c in results.cells))
        cells_of: dict[tuple[str, str], list[CellRecord]] = {}
        for cell in results.cells:
            cells_of.setdefault((cell.method, cell.task), []).append(cell)
        variant_of = {c.method: results.variants[c.variant] for c in results.cells}
        main = tuple(m for m in methods if not variant_of[m].is_sweep)
        matrices, matrix_notes = _score_matrices(by_cell, main, normalised)
        raw = [t for t in tasks if t not in normalised]
        return cls(
            results=results,
            options=options,
            unlisted=tuple(unlisted),
            rule=rule,
            scores=tuple(scores),
            by_cell=by_cell,
            cells_of={key: tuple(cells) for key, cells in cells_of.items()},
            tasks=tasks,
            normalised=normalised,
            methods=methods,
            main=main,
            variant_of=variant_of,
            algorithm_of={c.method: c.algorithm for c in results.cells},
            colors=fig.method_colors(main),
            matrices=matrices,
            notes=(*_short_run_notes(scores, rule), *_raw_task_notes(raw), *matrix_notes),
            progress=tuple(c.progress() for c in results.cells),
        )

    @property
    def complete(self) -> bool:
        """Whether every planned cell has finished."""
        return all(c.finished for c in self.progress)

    def completeness(self) -> str:
        """`complete: M of M cells` or `partial: N of M cells`."""
        return completeness(self.progress)

    def planned(self, method: str, task: str = "") -> int:
        """The seeds the suite plans for the method on the task (without a task: the most on
        any normalised task, what its aggregates would have with every cell finished)."""
        if task:
            return len(self.cells(method, task))
        return max((len(self.cells(method, t)) for t in self.normalised), default=0)

    def runs(self, method: str, task: str) -> list[RunScore]:
        """The method's finished runs on the task, in seed order (empty if none)."""
        return self.by_cell.get((method, task), [])

    def cells(self, method: str, task: str) -> tuple[CellRecord, ...]:
        """The method's planned cells on the task (empty if it has none there)."""
        return self.cells_of.get((method, task), ())

    def seed(self, *parts: str) -> int:
        """The bootstrap seed of one estimate, derived from the report's seed and its labels."""
        return agg.derive_seed(self.options.seed, *parts)

    def ylabel(self, task: str) -> str:
        """The name of the task's score axis."""
        info = self.results.tasks[task]
        if info.score is None:
            return "raw return (not normalised)"
        return "success rate" if info.score.kind == "success" else "normalised return"


def _short_run_notes(scores: Sequence[RunScore], rule: FinalScoreRule) -> list[str]:
    short = [s for s in scores if s.evaluations <= rule.last_k]
    if not short:
        return []
    return [
        f"{len(short)} finished runs have {rule.last_k} evaluations or fewer, so "
        "their final score averages every evaluation, the one at step 0 included"
    ]


def _raw_task_notes(raw: Sequence[str]) -> list[str]:
    if not raw:
        return []
    return ["left out of the aggregates (no normalisation, raw returns): " + ", ".join(raw)]


def _score_matrices(
    by_cell: Mapping[tuple[str, str], list[RunScore]],
    methods: Sequence[str],
    normalised: Sequence[str],
) -> tuple[dict[str, np.ndarray], list[str]]:
    """The (runs × tasks) matrices the aggregates need, and what making them left out.

    Args:
        by_cell: (method, task) → finished runs in seed order.
        methods: the methods to build matrices for (the main ones).
        normalised: the normalised tasks (none: no matrices and no notes).

    Returns:
        method → matrix, for methods with finished runs on every task; and the notes naming
        the methods left out and the runs dropped to make matrices rectangular.
    """
    matrices: dict[str, np.ndarray] = {}
    notes: list[str] = []
    if not normalised:
        return matrices, notes
    dropped_text = []
    for method in methods:
        matrix = score_matrix(by_cell, method, normalised)
        if matrix is None:
            notes.append(f"{method}: left out of the aggregates (no finished run on some task)")
            continue
        matrices[method] = matrix.scores
        if matrix.dropped:
            dropped_text.append(
                f"{method}: {matrix.scores.shape[0]} runs per task, {matrix.dropped} "
                "further runs left out"
            )
    if dropped_text:
        notes.append(
            "aggregates need the same number of runs on every task; tasks with more keep "
            "their first runs in seed order: " + "; ".join(dropped_text)
        )
    return matrices, notes
