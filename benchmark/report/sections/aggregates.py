"""Aggregates across tasks (rliable): median, IQM, mean and optimality gap with stratified
bootstrap CIs, performance profiles and probabilities of improvement."""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from benchmark.report import aggregates as agg
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.partial import AGGREGATE_POLICY, aggregate_mark, pair_mark
from benchmark.report.render import Block, FigureBlock, Heading, Paragraph, Table
from benchmark.report.section import PendingFigure, Section, joined
from benchmark.report.tables import (
    DataTable,
    interval_columns,
    interval_values,
    rows_of,
    shown_interval,
    text_rows,
)

Intervals = Mapping[str, Mapping[str, Interval]]
"""method → aggregate metric → estimate with its 95% CI."""


@dataclass(frozen=True)
class AggregatesSection(Section):
    """The section, with the aggregate intervals it shows (`ReportOutput.aggregates`)."""

    intervals: Intervals = field(default_factory=dict)


def aggregates(context: ReportContext) -> AggregatesSection:
    """The headline: aggregate scores of the main methods over the normalised tasks.

    Args:
        context: the scored results (its matrices: the methods with runs on every task).

    Returns:
        The heading and, where some method has a matrix, the aggregates table and figure, the
        performance profiles and the probabilities of improvement.
    """
    heading = Section(blocks=(Heading("Aggregates across tasks"),))
    if not context.normalised:
        text = "No task has a normalised score, so there are no aggregates."
        return AggregatesSection(blocks=(*heading.blocks, Paragraph(text)))
    if not context.matrices:
        text = "No method has finished runs on every normalised task."
        return AggregatesSection(blocks=(*heading.blocks, Paragraph(text)))
    options = context.options
    intervals = agg.aggregate_intervals(
        dict(context.matrices), reps=options.reps, seed=options.seed
    )
    parts = joined(
        heading,
        _aggregate_scores(context, intervals),
        _profiles(context),
        _improvements(context, intervals),
    )
    return AggregatesSection(
        blocks=parts.blocks, tables=parts.tables, figures=parts.figures, intervals=intervals
    )


def _aggregate_scores(context: ReportContext, intervals: Intervals) -> Section:
    """The aggregates table (every metric of every method) and its interval plot."""
    rows = []
    for method, metrics in intervals.items():
        shape = context.matrices[method].shape
        planned = context.planned(method)
        for metric, interval in metrics.items():
            rows.append((method, metric, *interval_values(interval), shape[0], shape[1], planned))
    table = DataTable(
        "aggregates",
        (
            "method",
            "metric",
            *interval_columns("estimate"),
            "runs_per_task",
            "tasks",
            "seeds_planned",
        ),
        rows_of(rows),
    )
    options = context.options
    shown_rows = [
        (
            m,
            "{} × {}".format(*context.matrices[m].shape) + aggregate_mark(context, m),
            *(shown_interval(intervals[m][k]) for k in agg.AGGREGATE_METRICS),
        )
        for m in intervals
    ]
    shown_rows += [
        (m, _missing_text(context, m), *("–" for _ in agg.AGGREGATE_METRICS))
        for m in _left_out(context)
    ]
    blocks: tuple[Block, ...] = (
        Paragraph(
            f"Over the {len(context.normalised)} normalised tasks ("
            + ", ".join(context.normalised)
            + "): median and mean of the per-task mean scores, IQM (the mean of the middle "
            "50% of all runs' scores) and optimality gap (1 − mean of min(score, 1)), each "
            f"with a stratified bootstrap percentile 95% CI (rliable, {options.reps} "
            f"replicates, runs resampled within each task, seeded: base seed "
            f"{options.seed})."
        ),
        Table(
            ("method", "runs × tasks", *agg.AGGREGATE_METRICS),
            text_rows(shown_rows),
            "Aggregate scores [95% CI]",
            "tables/aggregates.csv",
        ),
        *((Paragraph(AGGREGATE_POLICY),) if _partial(context) else ()),
        FigureBlock("figures/aggregates.png", "Aggregate metrics with 95% CIs"),
    )
    labels = _labels(context)
    draw = functools.partial(
        fig.aggregate_plot,
        {labels[m]: metrics for m, metrics in intervals.items()},
        {labels[m]: color for m, color in context.colors.items()},
    )
    return Section(blocks, (table,), (PendingFigure("aggregates.png", draw),))


def _labels(context: ReportContext) -> dict[str, str]:
    """Each main method's name in the figures: marked where its aggregate is partial."""
    return {
        m: m + (aggregate_mark(context, m) if m in context.matrices else "") for m in context.main
    }


def _left_out(context: ReportContext) -> list[str]:
    """The main methods without a finished run on some normalised task (no aggregate)."""
    return [m for m in context.main if m not in context.matrices]


def _missing_text(context: ReportContext, method: str) -> str:
    """Why a method has no aggregate: the normalised tasks it has no finished run on."""
    tasks = [t for t in context.normalised if not context.runs(method, t)]
    return f"missing (0/{context.planned(method)} seeds on {', '.join(tasks)})"


def _partial(context: ReportContext) -> bool:
    """Whether some main method's aggregate is partial or missing."""
    return bool(_left_out(context)) or any(aggregate_mark(context, m) for m in context.matrices)


def _profiles(context: ReportContext) -> Section:
    """Performance profiles over τ spanning [0, 1] and every score, with bootstrap bands."""
    matrices = dict(context.matrices)
    values = np.concatenate([m.ravel() for m in matrices.values()])
    low = min(0.0, math.floor(float(values.min()) * 10) / 10)
    high = max(1.0, math.ceil(float(values.max()) * 10) / 10)
    taus = np.linspace(low, high, 101)
    reps = context.options.profile_reps
    profiles = agg.performance_profiles(matrices, taus, reps=reps, seed=context.options.seed)
    rows = [
        (method, float(t), float(p), float(lo), float(hi))
        for method, (profile, lower, upper) in profiles.items()
        for t, p, lo, hi in zip(taus, profile, lower, upper, strict=True)
    ]
    table = DataTable(
        "performance_profiles", ("method", "tau", *interval_columns("fraction")), rows_of(rows)
    )
    block = FigureBlock(
        "figures/performance_profiles.png",
        "Performance profiles: the fraction of all runs (all normalised tasks) scoring "
        f"above τ, with stratified bootstrap 95% bands ({reps} replicates)",
    )
    labels = _labels(context)
    draw = functools.partial(
        fig.profile_plot,
        taus,
        {labels[m]: profile for m, profile in profiles.items()},
        {labels[m]: color for m, color in context.colors.items()},
    )
    return Section((block,), (table,), (PendingFigure("performance_profiles.png", draw),))


def _improvements(context: ReportContext, intervals: Intervals) -> Section:
    """P(X > Y) for every pair of methods with a matrix (none below two)."""
    # each pair reads P(better > worse): X is the one with the higher IQM (ties: suite order)
    methods = sorted(context.matrices, key=lambda m: -intervals[m]["IQM"].estimate)
    if len(methods) < 2:
        return Section()
    reps = context.options.profile_reps
    pairs = [
        (
            x,
            y,
            agg.improvement_interval(
                context.matrices[x],
                context.matrices[y],
                f"{x} > {y}",
                reps=reps,
                seed=context.options.seed,
            ),
        )
        for x, y in itertools.combinations(methods, 2)
    ]
    runs = {m: context.matrices[m].shape[0] for m in methods}
    table = DataTable(
        "probability_of_improvement",
        ("x", "y", *interval_columns("p_x_better"), "runs_x", "runs_y"),
        rows_of([(x, y, *interval_values(p), runs[x], runs[y]) for x, y, p in pairs]),
    )
    blocks = (
        Paragraph(
            "Probability of improvement P(X > Y): the chance that a run of X scores above "
            "a run of Y on the same task (ties count half), averaged over tasks (X: the one "
            "with the higher IQM), with an "
            f"independent stratified bootstrap 95% CI ({reps} replicates)."
        ),
        Table(
            ("X", "Y", "P(X > Y) [95% CI]"),
            text_rows([(x, y, shown_interval(p) + pair_mark(context, x, y)) for x, y, p in pairs]),
            "Probability of improvement",
            "tables/probability_of_improvement.csv",
        ),
        FigureBlock("figures/probability_of_improvement.png", "Probability of improvement"),
    )
    labels = _labels(context)
    draw = functools.partial(
        fig.improvement_plot,
        [(labels[x], labels[y], p) for x, y, p in pairs],
        {labels[m]: color for m, color in context.colors.items()},
    )
    return Section(blocks, (table,), (PendingFigure("probability_of_improvement.png", draw),))
