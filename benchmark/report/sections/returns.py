"""Evaluation returns on success-scored tasks: the task's own reward beside its success rate.

A success rate stays at 0 until a policy finishes the task, however close it gets; a shaped
reward (MetaWorld's, robosuite's) rises as the policy reaches, grasps and carries. Where no run
succeeds yet, the return is the only evidence of progress, so the report shows it for every task
whose score is the success rate (as returns of one task, never averaged across tasks).
"""

from __future__ import annotations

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
from benchmark.report.tables import DataTable, Value, interval_columns, interval_values, text_rows

COLUMNS = ("method", "task", "runs", "cells", *interval_columns("final_return"))


def success_tasks(context: ReportContext) -> list[str]:
    """The suite's tasks whose score is the success rate, in suite order."""
    tasks = context.results.tasks
    return [t for t in context.tasks if (s := tasks[t].score) is not None and s.kind == "success"]


def eval_returns(cell: CellRecord, info: TaskInfo) -> np.ndarray:
    """A run's mean evaluation return at each of its evaluations (the task's own reward)."""
    return cell.returns.astype(float)


def final_return(context: ReportContext, method: str, task: str) -> Interval | None:
    """The mean over the method's finished runs of each run's final return on the task.

    Args:
        context: the scored results.
        method: a method label.
        task: a task name.

    Returns:
        The mean with a percentile bootstrap 95% CI (NaN bounds below 2 runs), each run's final
        return taken by the report's final-score rule; None without a finished run.
    """
    done = [c for c in context.cells(method, task) if c.status == "done"]
    if not done:
        return None
    finals = np.array(
        [context.rule.final(eval_returns(c, context.results.tasks[task])) for c in done]
    )
    mean, low, high = agg.bootstrap_mean(
        finals, context.seed("return", method, task), context.options.task_reps
    )
    return Interval(float(mean[0]), float(low[0]), float(high[0]))


def _rows(
    context: ReportContext, tasks: list[str]
) -> list[tuple[str, str, int, int, Interval | None]]:
    """(method, task, finished runs, planned cells, final return) per main method × task."""
    rows = []
    for method in context.main:
        for task in tasks:
            cells = context.cells(method, task)
            if cells:
                runs = len(context.runs(method, task))
                rows.append((method, task, runs, len(cells), final_return(context, method, task)))
    return rows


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
        tuple((m, t, runs, cells, *interval_values(mean)) for m, t, runs, cells, mean in rows),
    )
    shown: list[tuple[Value, ...]] = [
        (m, t, shown_seeds(mean, runs, cells), f"{runs}/{cells}")
        for m, t, runs, cells, mean in rows
    ]
    blocks: tuple[Block, ...] = (
        Heading("Evaluation returns on success-scored tasks"),
        Paragraph(
            "The success rate stays at 0 until a policy finishes the task; the task's own shaped "
            "reward shows how far it gets before that. Final return of a run: "
            f"{context.rule.describe('returns')}; mean over runs with a percentile bootstrap "
            "95% CI. Returns of different tasks are on different scales and are never averaged."
        ),
        Table(
            ("method", "task", "final return [95% CI]", "runs"),
            text_rows(shown),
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
