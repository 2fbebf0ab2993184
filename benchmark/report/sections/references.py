"""Published numbers beside ours, like with like: an evaluation number beside our final score, a
training number beside our training curve's last bin, an unspecified one listed only."""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.estimates import task_interval, training_curve
from benchmark.report.load import TaskInfo
from benchmark.report.published import reference_total_steps, reference_value
from benchmark.report.render import Heading, Paragraph, Table
from benchmark.report.section import Section
from benchmark.report.tables import (
    DataTable,
    Value,
    interval_columns,
    interval_values,
    shown,
    shown_interval,
    text_rows,
)
from benchmark.tasks.base import Reference

REFERENCE_COLUMNS = (
    "task",
    "algorithm",
    "source",
    "metric",
    "published",
    "env_steps",
    "published_on_our_scale",
    *interval_columns("ours"),
    "note",
    "measure",
    "read_from",
    "env_steps_per_worker",
    "workers",
)


@dataclass(frozen=True)
class ReferenceRow:
    """One published number of a task, on our scale, beside our estimate of the same measure."""

    task: str
    ref: Reference
    env_steps: int | None
    """Its env steps over all workers."""
    on_our_scale: float | None
    """None where not comparable."""
    ours: Interval | None
    note: str
    """The reference's note, and why it is not compared, if it is not."""

    def values(self) -> tuple[Value, ...]:
        """The row of tables/references.csv (REFERENCE_COLUMNS)."""
        ref = self.ref
        return (
            self.task,
            ref.algorithm,
            ref.source,
            ref.metric,
            ref.value,
            self.env_steps,
            self.on_our_scale,
            *interval_values(self.ours),
            self.note,
            ref.measure,
            ref.read_from,
            ref.env_steps_per_worker,
            ref.workers,
        )

    def shown(self) -> tuple[str, ...]:
        """The row as the report shows it."""
        ref = self.ref
        published = (
            f"{shown(ref.value)} {ref.metric}"
            + (f" at {self.env_steps} steps" if self.env_steps is not None else "")
            + (
                f" ({ref.env_steps_per_worker} per worker × {ref.workers})"
                if ref.env_steps_per_worker is not None
                else ""
            )
        )
        return (
            self.task,
            ref.algorithm,
            ref.source,
            ref.measure,
            ref.read_from,
            published,
            shown(self.on_our_scale),
            shown_interval(self.ours),
            self.note or "–",
        )


def _ours(context: ReportContext, ref: Reference, task: str) -> Interval | None:
    """Our estimate of what the reference measures: the final score or the training curve's
    last bin (of a main method); None for an unspecified measure."""
    if ref.measure == "eval":
        return task_interval(context, ref.algorithm, task)
    if ref.measure == "training" and ref.algorithm in context.main:
        curve = training_curve(context, ref.algorithm, task)
        return curve.final() if curve is not None else None
    return None


def _note(info: TaskInfo, ref: Reference, comparable: bool) -> str:
    """The reference's note, with why it is not compared or not drawn, where it is not."""
    note = ref.note
    if not comparable:
        note = (note + "; " if note else "") + (
            f"not comparable: published {ref.metric}, our score is "
            + ("raw return" if info.score is None else info.score.kind)
        )
    if ref.measure == "unspecified":
        note = (note + "; " if note else "") + (
            "not drawn: the source does not say whether training or evaluation"
        )
    return note


def _reference_rows(context: ReportContext) -> list[ReferenceRow]:
    """A row per published number, tasks in suite order."""
    rows = []
    for task in context.tasks:
        info = context.results.tasks[task]
        for ref in info.references:
            value = reference_value(info, ref.metric, ref.value)
            rows.append(
                ReferenceRow(
                    task=task,
                    ref=ref,
                    env_steps=reference_total_steps(ref),
                    on_our_scale=value,
                    ours=_ours(context, ref, task),
                    note=_note(info, ref, value is not None),
                )
            )
    return rows


def references(context: ReportContext) -> Section:
    """Each task's published numbers next to ours (nothing where no task has any).

    Args:
        context: the scored results.

    Returns:
        The references table and its rendering.
    """
    if not any(context.results.tasks[t].references for t in context.tasks):
        return Section()
    rows = _reference_rows(context)
    table = DataTable("references", REFERENCE_COLUMNS, tuple(r.values() for r in rows))
    budget = context.results.suite.get("budget")
    blocks = (
        Heading("Published numbers"),
        Paragraph(
            "Each task's published reference numbers next to ours (the same algorithm's base "
            f"variant, at this suite's budget of {budget} env steps; a published number read "
            "at another budget is not a like-for-like comparison). Like with like: a number "
            "of evaluation episodes is set against our final score, one of training episodes "
            "against our training curve's last bin, and one whose source does not say "
            "which is listed only. 'read from': a table, the text, or read off a figure "
            "(approximate)."
        ),
        Table(
            (
                "task",
                "algorithm",
                "source",
                "measure",
                "read from",
                "published",
                "on our scale",
                "ours",
                "note",
            ),
            text_rows(r.shown() for r in rows),
            "Published numbers beside ours",
            "tables/references.csv",
        ),
    )
    return Section(blocks, (table,))
