"""Evaluation returns on success-scored tasks: the task's own reward beside its success rate.

A success rate stays at 0 until a policy finishes the task, however close it gets; a shaped
reward (MetaWorld's, robosuite's) rises as the policy reaches, grasps and carries. Where no run
succeeds yet, the return is the only evidence of progress, so the report shows it for every task
whose score is the success rate (as returns of one task, never averaged across tasks).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.load import CellRecord, TaskInfo
from benchmark.report.partial import CURVE_NOTE, PARTIAL_NOTE, curve_notes, shown_seeds
from benchmark.report.render import Block, FigureBlock, Heading, Paragraph, Table
from benchmark.report.section import PendingFigure, Section
from benchmark.report.sections.per_task import eval_curve
from benchmark.report.tables import (
    DataTable,
    Value,
    interval_columns,
    interval_values,
    shown,
    shown_interval,
    text_rows,
)

COLUMNS = (
    "method",
    "task",
    "runs",
    "cells",
    "start_return",
    *interval_columns("final_return"),
    *interval_columns("change"),
)


def success_tasks(context: ReportContext) -> list[str]:
    """The suite's tasks whose score is the success rate, in suite order."""
    tasks = context.results.tasks
    return [t for t in context.tasks if (s := tasks[t].score) is not None and s.kind == "success"]


def eval_returns(cell: CellRecord, info: TaskInfo) -> np.ndarray:
    """A run's mean evaluation return at each of its evaluations (the task's own reward)."""
    return cell.returns.astype(float)


def start_return(cell: CellRecord) -> float:
    """A run's return at its step-0 evaluation (the untrained policy); NaN without one."""
    return float(cell.returns[0]) if len(cell.steps) and cell.steps[0] == 0 else float("nan")


@dataclasses.dataclass(frozen=True)
class ReturnSummary:
    """What a method's finished runs on one task returned, as the table shows it."""

    start: float
    """Mean step-0 return."""
    final: Interval
    """Mean final return (the final-score rule) with its bootstrap CI."""
    change: Interval
    """Mean of each run's final minus its own step-0 return (paired), with its bootstrap CI."""


def summarise_returns(context: ReportContext, method: str, task: str) -> ReturnSummary | None:
    """The step-0, final and paired change of the method's finished runs' returns on the task.

    Args:
        context: the scored results.
        method: a method label.
        task: a task name.

    Returns:
        Means over the finished runs, final and change with a percentile bootstrap 95% CI
        (NaN bounds below 2 runs), each run's final return taken by the report's final-score
        rule; None without a finished run.
    """
    done = [c for c in context.cells(method, task) if c.status == "done"]
    if not done:
        return None
    info = context.results.tasks[task]
    finals = np.array([context.rule.final(eval_returns(c, info)) for c in done])
    starts = np.array([start_return(c) for c in done])
    reps = context.options.task_reps
    started = ~np.isnan(starts)
    return ReturnSummary(
        float(starts[started].mean()) if started.any() else float("nan"),
        _interval(finals, context.seed("return", method, task), reps),
        _interval(
            finals[started] - starts[started], context.seed("return-change", method, task), reps
        ),
    )


def _interval(values: np.ndarray, seed: int, reps: int) -> Interval:
    """The mean of `values` with its percentile bootstrap 95% CI (all NaN when empty)."""
    if not len(values):
        return Interval(float("nan"), float("nan"), float("nan"))
    mean, low, high = agg.bootstrap_mean(values, seed, reps)
    return Interval(float(mean[0]), float(low[0]), float(high[0]))


def _rows(
    context: ReportContext, tasks: list[str]
) -> list[tuple[str, str, int, int, ReturnSummary | None]]:
    """(method, task, finished runs, planned cells, returns) per main method × task."""
    rows = []
    for method in context.main:
        for task in tasks:
            cells = context.cells(method, task)
            if cells:
                runs = len(context.runs(method, task))
                summary = summarise_returns(context, method, task)
                rows.append((method, task, runs, len(cells), summary))
    return rows


def _table_row(
    method: str, task: str, runs: int, cells: int, summary: ReturnSummary | None
) -> tuple[Value, ...]:
    if summary is None:
        return (method, task, runs, cells, None, *interval_values(None), *interval_values(None))
    return (
        method,
        task,
        runs,
        cells,
        summary.start,
        *interval_values(summary.final),
        *interval_values(summary.change),
    )


def _shown_row(
    method: str, task: str, runs: int, cells: int, summary: ReturnSummary | None
) -> tuple[Value, ...]:
    if summary is None:
        missing = shown_seeds(None, runs, cells)
        return (method, task, "–", missing, "–", f"{runs}/{cells}")
    return (
        method,
        task,
        shown(summary.start),
        shown_seeds(summary.final, runs, cells),
        shown_interval(summary.change) if not np.isnan(summary.change.estimate) else "–",
        f"{runs}/{cells}",
    )


def returns_on_success_tasks(context: ReportContext) -> Section:
    """Each main method's evaluation return on every success-scored task: a table and curves.

    Args:
        context: the scored results.

    Returns:
        The eval_returns table, its rendering and the eval_returns figure (none before a
        finished run); nothing where the suite has no success-scored task.
    """
    tasks = success_tasks(context)
    if not tasks:
        return Section()
    rows = _rows(context, tasks)
    table = DataTable(
        "eval_returns",
        COLUMNS,
        tuple(_table_row(*row) for row in rows),
    )
    shown_rows: list[tuple[Value, ...]] = [_shown_row(*row) for row in rows]
    blocks: tuple[Block, ...] = (
        Heading("Evaluation returns on success-scored tasks"),
        Paragraph(
            "The success rate stays at 0 until a policy finishes the task; the task's own shaped "
            "reward shows how far it gets before that. Final return of a run: "
            f"{context.rule.describe('returns')}; its change: the final return less the run's "
            "own step-0 return (the untrained policy, a skill prior's where it has one), so "
            "what training added. Means over runs, final and change with a percentile "
            "bootstrap 95% CI. Returns of different tasks are on different scales and are "
            "never averaged."
        ),
        Table(
            ("method", "task", "step 0", "final return [95% CI]", "change [95% CI]", "runs"),
            text_rows(shown_rows),
            "Final evaluation return per method × task",
            "tables/eval_returns.csv",
        ),
        *((Paragraph(PARTIAL_NOTE),) if any(r[2] < r[3] for r in rows) else ()),
    )
    curves = {
        task: {
            method: curve
            for method in context.main
            if (curve := eval_curve(context, method, task, eval_returns, "return-curve"))
            is not None
        }
        for task in tasks
    }
    if not any(curves.values()):
        return Section(blocks, (table,))
    notes = curve_notes(context, curves)
    draw = functools.partial(
        fig.sample_efficiency,
        curves,
        {},
        {t: "evaluation return" for t in tasks},
        context.colors,
        title="Evaluation return (the task's reward) on success-scored tasks: mean over runs, "
        "shaded 95% bootstrap CI",
        notes=notes,
    )
    figure = FigureBlock(
        "figures/eval_returns.png",
        "Mean evaluation return at each evaluation, over finished runs with a 95% bootstrap "
        "band." + (CURVE_NOTE if notes else ""),
    )
    return Section((*blocks, figure), (table,), (PendingFigure("eval_returns.png", draw),))
