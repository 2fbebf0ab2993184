"""The suite's variants: ablations (a named set of overrides against its algorithm's base) and
sweeps (grid or random points of hyperparameters)."""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmark.completeness import PARTIAL_MARK, seeds_mark
from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.estimates import task_interval
from benchmark.report.load import method_label
from benchmark.report.partial import PARTIAL_NOTE, pair_mark, shown_seeds
from benchmark.report.render import Block, FigureBlock, Heading, Paragraph, Table
from benchmark.report.section import PendingFigure, Section, joined
from benchmark.report.tables import (
    DataTable,
    Value,
    interval_columns,
    interval_values,
    shown_interval,
    text_rows,
)
from benchmark.variants import BASE_VARIANT

ACROSS_TASKS = "all normalised tasks"

ABLATION_PARTIAL_NOTE = (
    f"{PARTIAL_MARK}: a comparison of groups with unequal or partial seeds (the variant's count, "
    "then the base's: runs per task across tasks, finished/planned seeds on one task); it may "
    "change as the suite finishes."
)


def _value_text(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _overrides_text(values: Mapping[str, Any], keys: Iterable[str]) -> str:
    """`key=value, ...` for those of `keys` that `values` sets."""
    return ", ".join(f"{k}={_value_text(values[k])}" for k in keys if k in values)


# ------------------------------------------------------------------------------------ ablations

ABLATION_COLUMNS = (
    "variant",
    "base",
    "overrides",
    "tasks",
    "metric",
    *interval_columns("difference"),
    "runs_variant",
    "runs_base",
)


@dataclass(frozen=True)
class AblationRow:
    """A variant against its base, across the normalised tasks or on one task."""

    variant: str
    base: str
    overrides: str
    tasks: str
    """ACROSS_TASKS, or the task's name."""
    mean: Interval
    """Across tasks: difference of the mean of task means; on a task: of the mean scores."""
    runs_variant: int
    runs_base: int
    iqm: Interval | None = None
    """Difference of the IQMs (across tasks only)."""
    improvement: Interval | None = None
    """P(variant > base) (across tasks only)."""
    mark: str = ""
    """` †3 vs 2 runs per task` where the two have unequal runs or fewer than planned."""

    def values(self) -> list[tuple[Value, ...]]:
        """Its rows of tables/ablation.csv (ABLATION_COLUMNS): one per metric."""
        metrics: list[tuple[str, Interval | None]] = (
            [("mean difference", self.mean)]
            if self.iqm is None
            else [("IQM", self.iqm), ("Mean", self.mean), ("P(variant > base)", self.improvement)]
        )
        head = (self.variant, self.base, self.overrides, self.tasks)
        tail = (self.runs_variant, self.runs_base)
        return [(*head, metric, *interval_values(i), *tail) for metric, i in metrics]

    def shown(self) -> tuple[str, ...]:
        """The row as the report shows it ("–" for what is not estimated on one task)."""
        return (
            self.variant,
            self.base,
            self.overrides,
            self.tasks,
            shown_interval(self.iqm) + (self.mark if self.iqm is not None else ""),
            shown_interval(self.mean) + self.mark,
            shown_interval(self.improvement) + (self.mark if self.improvement is not None else ""),
        )


def _across_tasks(context: ReportContext, method: str, base: str, overrides: str) -> AblationRow:
    """The variant's IQM and mean difference and P(variant > base) over the normalised tasks."""
    x, y = context.matrices[method], context.matrices[base]
    options = context.options
    diffs = agg.difference_intervals(
        x, y, f"{method} - {base}", reps=options.reps, seed=options.seed
    )
    poi = agg.improvement_interval(
        x, y, f"{method} > {base}", reps=options.profile_reps, seed=options.seed
    )
    return AblationRow(
        method,
        base,
        overrides,
        ACROSS_TASKS,
        diffs["Mean"],
        x.shape[0],
        y.shape[0],
        iqm=diffs["IQM"],
        improvement=poi,
        mark=pair_mark(context, method, base),
    )


def _per_task(context: ReportContext, method: str, base: str, overrides: str) -> list[AblationRow]:
    """The difference of the mean final scores on each task both have finished runs on."""
    rows = []
    for task in context.tasks:
        x = [r.score for r in context.runs(method, task)]
        y = [r.score for r in context.runs(base, task)]
        if not x or not y:
            continue
        interval = agg.bootstrap_difference(
            np.array(x),
            np.array(y),
            context.seed("ablation", method, task),
            context.options.task_reps,
        )
        mark = _task_pair_mark(context, (method, len(x)), (base, len(y)), task)
        rows.append(AblationRow(method, base, overrides, task, interval, len(x), len(y), mark=mark))
    return rows


def _task_pair_mark(
    context: ReportContext, x: tuple[str, int], y: tuple[str, int], task: str
) -> str:
    """` †2/3 vs 3/3 seeds` where either of two methods' runs on a task is partial.

    Args:
        context: the scored results.
        x: a method and its finished runs on the task.
        y: the other.
        task: the task.
    """
    (mx, nx), (my, ny) = x, y
    px, py = context.planned(mx, task), context.planned(my, task)
    if nx >= px and ny >= py:
        return ""
    return f" {PARTIAL_MARK}{nx}/{px} vs {ny}/{py} seeds"


def _ablation_rows(
    context: ReportContext, variants: list[str]
) -> tuple[list[AblationRow], list[str]]:
    """Each ablation's comparison across tasks (where both have matrices), then per task.

    Args:
        context: the scored results.
        variants: the ablation methods.

    Returns:
        The rows in order, and a note per ablation without a comparison across tasks.
    """
    rows: list[AblationRow] = []
    notes = []
    for method in variants:
        base = method_label(context.algorithm_of[method], BASE_VARIANT)
        overrides = context.variant_of[method].overrides
        text = _overrides_text(overrides, overrides)
        if method in context.matrices and base in context.matrices:
            rows.append(_across_tasks(context, method, base, text))
        else:
            notes.append(
                f"ablation {method}: no aggregate comparison with {base} "
                "(one of them lacks finished runs on a normalised task)"
            )
        rows += _per_task(context, method, base, text)
    return rows, notes


def ablations(context: ReportContext) -> Section:
    """Every ablation (a main method with an `overrides` variant) against its base.

    Args:
        context: the scored results.

    Returns:
        The ablation table, its rendering and figure (none without ablations), and notes.
    """
    variants = [m for m in context.main if context.variant_of[m].kind == "ablation"]
    if not variants:
        return Section()
    rows, notes = _ablation_rows(context, variants)
    table = DataTable("ablation", ABLATION_COLUMNS, tuple(v for r in rows for v in r.values()))
    blocks: list[Block] = [
        Heading("Ablations"),
        Paragraph(
            "Each named variant against its algorithm's base: the difference of the IQM and "
            "of the mean across normalised tasks (independent stratified bootstrap 95% CI, "
            f"{context.options.reps} replicates), P(variant > base), and per task the "
            "difference of the mean final scores (independent bootstrap 95% CI). A CI "
            "that includes 0 does not show a difference."
        ),
        Table(
            ("variant", "base", "overrides", "tasks", "IQM diff", "mean diff", "P(variant > base)"),
            text_rows(r.shown() for r in rows),
            "Ablations: variant − base [95% CI]",
            "tables/ablation.csv",
        ),
        *([Paragraph(ABLATION_PARTIAL_NOTE)] if any(r.mark for r in rows) else []),
    ]
    plotted = [(r.variant, {"IQM": r.iqm, "Mean": r.mean}) for r in rows if r.iqm is not None]
    if not plotted:
        return Section(tuple(blocks), (table,), notes=tuple(notes))
    draw = functools.partial(
        fig.ablation_plot, plotted, [context.colors[variant] for variant, _ in plotted]
    )
    blocks.append(
        FigureBlock("figures/ablation.png", "Ablations: difference from the base, 95% CI")
    )
    figure = PendingFigure("ablation.png", draw)
    return Section(tuple(blocks), (table,), (figure,), tuple(notes))


# --------------------------------------------------------------------------------------- sweeps


@dataclass(frozen=True)
class SweepEntry:
    """One configuration of a sweep: a sweep point, or the base (the suite's configuration)."""

    algorithm: str
    sweep: str
    label: str
    """The variant's label (`base`, `lr[policy_lr=0.001]`)."""
    values: Mapping[str, Any]
    """The point's hyperparameters (none for the base)."""
    is_base: bool
    per_task: Mapping[str, Interval]
    """Task → mean final score, for the tasks with finished runs (in task order)."""
    runs: Mapping[str, int]
    """Task → finished runs."""
    overall: Interval | None
    """Mean over the normalised tasks (None where there are none or one has no run)."""
    overall_runs: int
    """The fewest finished runs of any normalised task."""
    planned: int = 0
    """The seeds the suite plans per task."""

    @property
    def partial(self) -> bool:
        """Whether some task has fewer finished runs than planned."""
        return any(self.runs.get(t, 0) < self.planned for t in self.runs) or (
            self.overall is not None and self.overall_runs < self.planned
        )

    def values_rows(self, keys: Iterable[str]) -> list[tuple[Value, ...]]:
        """Its rows of tables/sweep.csv: one per task, then the mean over tasks.

        Args:
            keys: every swept key of every sweep (the table's hyperparameter columns).
        """
        head = (self.algorithm, self.sweep, self.label, *(self.values.get(k) for k in keys))
        rows = [
            (*head, task, self.runs[task], *interval_values(interval))
            for task, interval in self.per_task.items()
        ]
        if self.overall is not None:
            overall = interval_values(self.overall)
            rows.append((*head, "mean over normalised tasks", self.overall_runs, *overall))
        return rows

    def shown(
        self, keys: Iterable[str], tasks: Iterable[str], with_overall: bool
    ) -> tuple[str, ...]:
        """The row of its sweep's table: the point, each task's score, the mean over tasks.

        Args:
            keys: the sweep's keys.
            tasks: every task, in order.
            with_overall: whether the table has the mean over tasks (more than one normalised).
        """
        point = "base" if self.is_base else _overrides_text(self.values, keys)
        row = (
            point,
            *(shown_seeds(self.per_task.get(t), self.runs.get(t, 0), self.planned) for t in tasks),
        )
        if not with_overall:
            return row
        overall = shown_interval(self.overall)
        if self.overall is not None:
            overall += seeds_mark(self.overall_runs, self.planned)
        return (*row, overall)


@dataclass(frozen=True)
class SweepGroup:
    """One sweep of one algorithm: its keys and its entries (the base first, if in the suite)."""

    algorithm: str
    name: str
    keys: tuple[str, ...]
    entries: tuple[SweepEntry, ...]


def _sweep_entry(
    context: ReportContext, algorithm: str, sweep: str, method: str, values: Mapping[str, Any]
) -> SweepEntry:
    """A method's scores per task and over the normalised tasks, as a sweep entry."""
    per_task = {}
    runs = {}
    for task in context.tasks:
        interval = task_interval(context, method, task)
        if interval is not None:
            per_task[task] = interval
            runs[task] = len(context.runs(method, task))
    columns = [np.array([r.score for r in context.runs(method, t)]) for t in context.normalised]
    overall = None
    if context.normalised and all(len(c) for c in columns):
        overall = agg.bootstrap_task_mean(
            columns, context.seed("sweep", method), context.options.task_reps
        )
    return SweepEntry(
        algorithm=algorithm,
        sweep=sweep,
        label=context.variant_of[method].label,
        values=values,
        is_base=method == method_label(algorithm, BASE_VARIANT),
        per_task=per_task,
        runs=runs,
        overall=overall,
        overall_runs=min(len(c) for c in columns) if overall is not None else 0,
        planned=max((context.planned(method, t) for t in context.tasks), default=0),
    )


def _sweep_groups(context: ReportContext) -> list[SweepGroup]:
    """The suite's sweeps, each with its points in suite order after its algorithm's base."""
    methods_of: dict[tuple[str, str], list[str]] = {}
    for method in context.methods:
        variant = context.variant_of[method]
        if variant.is_sweep:
            methods_of.setdefault((context.algorithm_of[method], variant.name), []).append(method)
    groups = []
    for (algorithm, name), methods in methods_of.items():
        keys = dict.fromkeys(k for m in methods for k in context.variant_of[m].overrides)
        base = method_label(algorithm, BASE_VARIANT)
        entries: list[tuple[str, Mapping[str, Any]]] = (
            [(base, {})] if base in context.methods else []
        )
        entries += [(m, context.variant_of[m].overrides) for m in methods]
        scored = tuple(_sweep_entry(context, algorithm, name, m, v) for m, v in entries)
        groups.append(SweepGroup(algorithm, name, tuple(keys), scored))
    return groups


def _task_axes(context: ReportContext) -> list[tuple[str, list[str]]]:
    """Tasks sharing a y axis in sweep plots: the normalised ones, then each raw one alone."""
    axes: list[tuple[str, list[str]]] = []
    if context.normalised:
        axes.append(("normalised final score", list(context.normalised)))
    axes += [(f"{t}: raw return", [t]) for t in context.tasks if t not in context.normalised]
    return axes


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def _sweep_figure(context: ReportContext, group: SweepGroup) -> PendingFigure | None:
    """The figure of one sweep: score against each key (None if it has no points)."""
    points = [
        fig.SweepPoint(e.values, e.per_task, e.overall) for e in group.entries if not e.is_base
    ]
    if not points:
        return None
    base = next((e for e in group.entries if e.is_base), None)
    draw = functools.partial(
        fig.sweep_plot,
        f"{group.name} ({group.algorithm})",
        list(group.keys),
        points,
        base.per_task if base is not None else {},
        base.overall if base is not None else None,
        _task_axes(context),
    )
    return PendingFigure(f"sweep_{_slug(group.algorithm)}_{_slug(group.name)}.png", draw)


def _sweep_section(context: ReportContext, group: SweepGroup) -> Section:
    """One sweep's heading, table and figure."""
    with_overall = len(context.normalised) > 1
    headers = ("point", *context.tasks, *(("mean over tasks",) if with_overall else ()))
    rows = [e.shown(group.keys, context.tasks, with_overall) for e in group.entries]
    blocks: list[Block] = [
        Heading(f"{group.name} ({group.algorithm}): {', '.join(group.keys)}", 3),
        Table(
            headers,
            text_rows(rows),
            f"Sweep {group.name}: final score [95% CI]",
            "tables/sweep.csv",
        ),
        *([Paragraph(PARTIAL_NOTE)] if any(e.partial for e in group.entries) else []),
    ]
    figure = _sweep_figure(context, group)
    if figure is None:
        return Section(tuple(blocks))
    caption = (
        f"Sweep {group.name}: final score against each swept hyperparameter (per task, "
        "95% CI; dotted: the base configuration)"
    )
    blocks.append(FigureBlock(f"figures/{figure.name}", caption))
    return Section(tuple(blocks), figures=(figure,))


def sweeps(context: ReportContext) -> Section:
    """Every sweep: each point's final score per task and over the normalised tasks.

    Args:
        context: the scored results.

    Returns:
        A table and figure per sweep and the sweep table of every point (nothing without sweeps).
    """
    groups = _sweep_groups(context)
    if not groups:
        return Section()
    intro = Section(
        blocks=(
            Heading("Sweeps"),
            Paragraph(
                "Each sweep point's final score per task (mean over runs, bootstrap 95% CI) and "
                "the mean over the normalised tasks (runs resampled within each task); the base "
                "row is the suite's configuration without the variant. Sweep points are not in "
                "the aggregates above."
            ),
        )
    )
    keys = list(dict.fromkeys(k for g in groups for e in g.entries for k in e.values))
    table = DataTable(
        "sweep",
        ("algorithm", "sweep", "point", *keys, "task", "runs", *interval_columns("mean")),
        tuple(row for g in groups for e in g.entries for row in e.values_rows(keys)),
    )
    return joined(intro, *(_sweep_section(context, g) for g in groups), Section(tables=(table,)))
