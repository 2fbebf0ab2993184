"""Training-episode curves: the exploring policy's episodes (as ReSkill's published curves)
beside the evaluations, from each finished run's episodes.csv."""

from __future__ import annotations

import functools

from benchmark.report import figures as fig
from benchmark.report.context import ReportContext
from benchmark.report.estimates import TRAINING_BINS, TrainingCurve, training_curve
from benchmark.report.partial import CURVE_NOTE, curve_notes
from benchmark.report.published import reference_lines
from benchmark.report.render import FigureBlock
from benchmark.report.section import PendingFigure, Section
from benchmark.report.tables import DataTable, Value, interval_columns

CAPTION = (
    "Score of the training episodes (the algorithm's own exploring policy, as "
    f"ReSkill's published curves), each run's episodes averaged in {TRAINING_BINS} "
    "equal bins of env steps (plotted at each bin's end; bins where a run has no "
    "episode ending are left out), mean over finished runs with a 95% bootstrap band; "
    "grey lines: published numbers of training episodes. A top axis in env steps per "
    "worker where the reference trained with several workers (its curves show one "
    "worker's episodes against that worker's steps). Table: "
    "tables/training_curves.csv."
)


def _episode_log_notes(context: ReportContext) -> tuple[str, ...]:
    """The finished runs of the main methods whose episodes.csv could not be read."""
    return tuple(
        f"{cell.folder}: {cell.episode_problem}"
        for task in context.tasks
        for method in context.main
        for cell in context.cells(method, task)
        if cell.status == "done" and len(cell.episode_steps) and cell.episode_problem
    )


def _curve_rows(method: str, task: str, training: TrainingCurve) -> list[tuple[Value, ...]]:
    """The rows of tables/training_curves.csv for one curve: one per kept bin."""
    curve = training.curve
    return [
        (
            method,
            task,
            float(training.starts[i]),
            float(curve.steps[i]),
            curve.runs,
            float(curve.mean[i]),
            float(curve.low[i]),
            float(curve.high[i]),
        )
        for i in range(len(curve.steps))
    ]


def _reference_workers(context: ReportContext, tasks: list[str]) -> dict[str, int]:
    """Task → the most workers a reference of it trained with, where any says."""
    workers: dict[str, int] = {}
    for task in tasks:
        known = [r.workers for r in context.results.tasks[task].references if r.workers]
        if known:
            workers[task] = max(known)
    return workers


def training_curves(context: ReportContext) -> Section:
    """Each main method's training-episode curve on each task (`estimates.training_curve`).

    Runs without episodes.csv (older runs) are left out; without any, there is no figure.

    Args:
        context: the scored results.

    Returns:
        The training_returns figure and the training_curves table (none without curves), and
        a note per unreadable episode log.
    """
    notes = _episode_log_notes(context)
    curves: dict[str, dict[str, fig.Curve]] = {}
    rows: list[tuple[Value, ...]] = []
    for task in context.tasks:
        per_method: dict[str, fig.Curve] = {}
        for method in context.main:
            training = training_curve(context, method, task)
            if training is not None:
                per_method[method] = training.curve
                rows += _curve_rows(method, task, training)
        if per_method:
            curves[task] = per_method
    if not curves:
        return Section(notes=notes)
    table = DataTable(
        "training_curves",
        ("method", "task", "step_from", "step_to", "runs", *interval_columns("mean")),
        tuple(rows),
    )
    tasks = context.results.tasks
    panel_notes = curve_notes(context, curves)
    draw = functools.partial(
        fig.sample_efficiency,
        curves,
        {t: reference_lines(tasks[t], "training") for t in curves},
        {t: context.ylabel(t) for t in curves},
        context.colors,
        title="Training episodes: mean over runs of each run's binned mean, shaded 95% "
        "bootstrap CI",
        workers=_reference_workers(context, list(curves)),
        notes=panel_notes,
    )
    block = FigureBlock(
        "figures/training_returns.png", CAPTION + (CURVE_NOTE if panel_notes else "")
    )
    return Section((block,), (table,), (PendingFigure("training_returns.png", draw),), notes)
