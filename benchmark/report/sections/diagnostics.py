"""Training diagnostics: what each method logged while it trained (its runs' diagnostics.jsonl),
a figure per method with a panel per logged quantity and a line per task.

The harness knows no algorithm's quantities: every numeric key a method's finished runs log
(losses, entropies, α, refinement weights, gates, KLs, RND errors, ...) is a panel, in the order
the runs first log them. What explains a method's curve is then beside the curve, for every
algorithm alike, a new one included.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmark.report import figures as fig
from benchmark.report.context import ReportContext
from benchmark.report.render import Block, FigureBlock, Heading, Paragraph
from benchmark.report.section import PendingFigure, Section
from benchmark.report.tables import DataTable, Value
from benchmark.store import RunFolder

Logged = dict[str, dict[int, float]]
"""A run's diagnostics: key → {env step: value} (finite numbers only)."""

COLUMNS = ("method", "task", "key", "step", "runs", "mean", "min", "max")
CAPTION = (
    "{method}: each quantity its runs logged while training (diagnostics.jsonl), against env "
    "steps; a line per task, the mean over its finished runs, shaded from their minimum to their "
    "maximum (a log axis where a panel's values are positive and span 100x or more). Table: "
    "tables/diagnostics.csv."
)


def read_logged(path: Path) -> Logged:
    """A run's diagnostics.jsonl as key → {step: value}, keeping finite numbers only.

    Args:
        path: the file (one JSON object per line, each with an integer `step`).

    Returns:
        Every key but `step`, with the steps it was logged at.

    Raises:
        ValueError: a line that is not a JSON object with an integer step (the line named).
    """
    logged: Logged = {}
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            step = row["step"]
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"line {number}: not a diagnostics row ({error})") from None
        if not isinstance(step, int) or isinstance(step, bool):
            raise ValueError(f"line {number}: step {step!r} is not an integer")
        for key, value in row.items():
            if key != "step" and _finite(value):
                logged.setdefault(key, {})[step] = float(value)
    return logged


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def combine(runs: Sequence[Logged], key: str) -> fig.Curve | None:
    """The runs' values of `key` at every step any of them logged it: their mean, min and max
    (`runs`: the most runs at any step); None where no run logged it."""
    by_step: dict[int, list[float]] = {}
    for logged in runs:
        for step, value in logged.get(key, {}).items():
            by_step.setdefault(step, []).append(value)
    if not by_step:
        return None
    steps = sorted(by_step)
    values = [by_step[s] for s in steps]
    return fig.Curve(
        steps=np.array(steps, dtype=np.int64),
        mean=np.array([float(np.mean(v)) for v in values]),
        low=np.array([min(v) for v in values]),
        high=np.array([max(v) for v in values]),
        runs=max(len(v) for v in values),
    )


@dataclass(frozen=True)
class MethodDiagnostics:
    """One method's diagnostics: key → task → its curve over the finished runs."""

    method: str
    curves: dict[str, dict[str, fig.Curve]]

    def rows(self) -> list[tuple[Value, ...]]:
        """The rows of tables/diagnostics.csv: one per key, task and logged step."""
        return [
            (self.method, task, key, int(step), curve.runs, float(mean), float(low), float(high))
            for key, per_task in self.curves.items()
            for task, curve in per_task.items()
            for step, mean, low, high in zip(
                curve.steps, curve.mean, curve.low, curve.high, strict=True
            )
        ]


def _method_logs(context: ReportContext, method: str) -> tuple[dict[str, list[Logged]], list[str]]:
    """Task → the logged diagnostics of the method's finished runs there, and a note per run
    whose file could not be read (that run is left out)."""
    per_task: dict[str, list[Logged]] = {}
    notes: list[str] = []
    for task in context.tasks:
        for cell in context.cells(method, task):
            if cell.status != "done":
                continue
            path = RunFolder(context.results.path / cell.folder).diagnostics
            if not path.is_file():
                continue  # an algorithm that logs nothing
            try:
                per_task.setdefault(task, []).append(read_logged(path))
            except (OSError, ValueError) as error:
                notes.append(f"{cell.folder}: diagnostics.jsonl left out: {error}")
    return per_task, notes


def method_diagnostics(
    context: ReportContext, method: str
) -> tuple[MethodDiagnostics | None, list[str]]:
    """The method's diagnostics over its finished runs (None where none logged any), and the
    notes of the runs left out."""
    per_task, notes = _method_logs(context, method)
    keys = dict.fromkeys(k for runs in per_task.values() for logged in runs for k in logged)
    curves: dict[str, dict[str, fig.Curve]] = {}
    for key in keys:
        for task, runs in per_task.items():
            curve = combine(runs, key)
            if curve is not None:
                curves.setdefault(key, {})[task] = curve
    return (MethodDiagnostics(method, curves) if curves else None), notes


def diagnostics(context: ReportContext) -> Section:
    """The training diagnostics of every main method with any.

    Args:
        context: the scored results.

    Returns:
        A figure per method (figures/diagnostics_<method>.png), the diagnostics table, and a
        note per run whose diagnostics could not be read; empty where no run logged any.
    """
    found: list[MethodDiagnostics] = []
    notes: list[str] = []
    for method in context.main:
        result, left = method_diagnostics(context, method)
        notes += left
        if result is not None:
            found.append(result)
    if not found:
        return Section(notes=tuple(notes))
    blocks: list[Block] = [
        Heading("Training diagnostics"),
        Paragraph(
            "What each method logged while it trained, as its algorithm logs it: the quantities "
            "that explain a training curve (losses, entropies, temperatures, refinement weights "
            "and gates, divergences, prediction errors)."
        ),
    ]
    figures = []
    task_colors = fig.method_colors(list(context.tasks))
    for result in found:
        name = f"diagnostics_{result.method}.png"
        draw = functools.partial(fig.diagnostics_plot, result.method, result.curves, task_colors)
        figures.append(PendingFigure(name, draw))
        blocks.append(FigureBlock(f"figures/{name}", CAPTION.format(method=result.method)))
    rows = tuple(row for result in found for row in result.rows())
    table = DataTable("diagnostics", COLUMNS, rows)
    return Section(tuple(blocks), (table,), tuple(figures), tuple(notes))
