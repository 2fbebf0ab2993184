"""Per-task detail: each method's final score per task, and its score at each evaluation."""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.estimates import task_interval
from benchmark.report.load import CellRecord, TaskInfo
from benchmark.report.partial import CURVE_NOTE, PARTIAL_NOTE, curve_notes, shown_seeds
from benchmark.report.published import reference_lines
from benchmark.report.render import Block, FigureBlock, Heading, Paragraph, Table
from benchmark.report.scores import eval_scores
from benchmark.report.section import PendingFigure, Section
from benchmark.report.tables import (
    DataTable,
    Value,
    interval_columns,
    interval_values,
    text_rows,
)

NOT_SCORED = ("failed", "unfinished", "missing")

FINAL_SCORE_COLUMNS = (
    "method",
    "algorithm",
    "variant",
    "task",
    "score",
    "runs",
    "cells",
    *interval_columns("mean"),
    *NOT_SCORED,
)


@dataclass(frozen=True)
class FinalScoreRow:
    """One method × task: the mean final score of its finished runs, and its cells' statuses."""

    method: str
    algorithm: str
    variant: str
    task: str
    normalised: bool
    runs: int
    """Finished runs."""
    cells: int
    """Cells planned."""
    mean: Interval | None
    status: Counter[str]
    """Cells by status."""

    def values(self) -> tuple[Value, ...]:
        """The row of tables/final_scores.csv (FINAL_SCORE_COLUMNS)."""
        return (
            self.method,
            self.algorithm,
            self.variant,
            self.task,
            "normalised" if self.normalised else "raw return",
            self.runs,
            self.cells,
            *interval_values(self.mean),
            *(self.status[s] for s in NOT_SCORED),
        )

    def shown(self) -> tuple[str, ...]:
        """The row as the report shows it."""
        not_done = ", ".join(f"{self.status[s]} {s}" for s in NOT_SCORED if self.status[s])
        return (
            self.method,
            self.task + ("" if self.normalised else " (raw return)"),
            shown_seeds(self.mean, self.runs, self.cells),
            f"{self.runs}/{self.cells}",
            not_done or "–",
        )


def _final_score_rows(context: ReportContext) -> list[FinalScoreRow]:
    """A row per method × task with planned cells, methods first, in suite order."""
    rows = []
    for method in context.methods:
        for task in context.tasks:
            cells = context.cells(method, task)
            if not cells:
                continue
            rows.append(
                FinalScoreRow(
                    method=method,
                    algorithm=context.algorithm_of[method],
                    variant=context.variant_of[method].label,
                    task=task,
                    normalised=context.results.tasks[task].normalised,
                    runs=len(context.runs(method, task)),
                    cells=len(cells),
                    mean=task_interval(context, method, task),
                    status=Counter(c.status for c in cells),
                )
            )
    return rows


def final_scores(context: ReportContext) -> Section:
    """The final score of every method on every task, with how many of its cells finished.

    Args:
        context: the scored results.

    Returns:
        The final_scores table and its rendering.
    """
    rows = _final_score_rows(context)
    table = DataTable("final_scores", FINAL_SCORE_COLUMNS, tuple(row.values() for row in rows))
    blocks: tuple[Block, ...] = (
        Heading("Final scores per task"),
        Paragraph(
            f"Final score of a run: {context.rule.describe()}. Mean over runs with a percentile "
            f"bootstrap 95% CI ({context.options.task_reps} resamples of the runs); 'runs' counts "
            "finished runs of the cells planned. With few runs these intervals are too narrow "
            "(the tests measure about 81% coverage at 5 runs and 92% at 10 for a nominal 95%)."
        ),
        Table(
            ("method", "task", "mean [95% CI]", "runs", "not shown"),
            text_rows(row.shown() for row in rows),
            "Final score per method × task",
            "tables/final_scores.csv",
        ),
        *((Paragraph(PARTIAL_NOTE),) if any(r.runs < r.cells for r in rows) else ()),
    )
    return Section(blocks, (table,))


def eval_curve(
    context: ReportContext,
    method: str,
    task: str,
    values: Callable[[CellRecord, TaskInfo], np.ndarray] = eval_scores,
    label: str = "curve",
) -> fig.Curve | None:
    """The method's score at each evaluation step all its finished runs share on the task.

    Args:
        context: the scored results.
        method: a method label.
        task: a task name.
        values: a run's value at each of its evaluations (default: its score).
        label: names the curve's bootstrap seed (one per kind of curve).

    Returns:
        The mean over finished runs with a bootstrap band, or None without finished runs or
        common steps.
    """
    done = [c for c in context.cells(method, task) if c.status == "done"]
    if not done:
        return None
    common = sorted(set.intersection(*(set(c.steps.tolist()) for c in done)))
    if not common:
        return None
    info = context.results.tasks[task]
    matrix = np.array([values(c, info)[np.searchsorted(c.steps, common)] for c in done])
    mean, low, high = agg.bootstrap_mean(
        matrix, context.seed(label, method, task), context.options.curve_reps
    )
    return fig.Curve(np.array(common), mean, low, high, len(done))


def sample_efficiency(context: ReportContext) -> Section:
    """The sample-efficiency figure: every main method's evaluation curve on each task.

    Args:
        context: the scored results.

    Returns:
        The figure with its caption.
    """
    curves: dict[str, dict[str, fig.Curve]] = {}
    for task in context.tasks:
        curves[task] = {}
        for method in context.main:
            curve = eval_curve(context, method, task)
            if curve is not None:
                curves[task][method] = curve
    tasks = context.results.tasks
    notes = curve_notes(context, curves)
    draw = functools.partial(
        fig.sample_efficiency,
        curves,
        {t: reference_lines(tasks[t], "eval") for t in context.tasks},
        {t: context.ylabel(t) for t in context.tasks},
        context.colors,
        notes=notes,
    )
    extra = (
        " Sweep points are left out here (see the sweep section)."
        if len(context.main) < len(context.methods)
        else ""
    )
    block = FigureBlock(
        "figures/sample_efficiency.png",
        "Score at each evaluation, mean over finished runs with a 95% bootstrap band; "
        "grey lines: published numbers of evaluations (a dot where the source gives the "
        "env steps)." + extra + (CURVE_NOTE if notes else ""),
    )
    return Section((block,), figures=(PendingFigure("sample_efficiency.png", draw),))
