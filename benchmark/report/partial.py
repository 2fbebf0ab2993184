"""Marks of a partial suite in the report's tables and figures: a number from fewer finished seeds
than the suite plans carries `†n/m seeds` beside it, a group without any shows as missing.

How the aggregates treat unequal groups (stated in the report, `AGGREGATE_POLICY`): each method's
aggregate takes the same number of runs on every task (the fewest it has finished on any), as
rliable's pooled IQM and stratified bootstrap need; methods are not cut to the fewest runs of any
method (each is resampled on its own, so fewer runs widen its interval rather than bias it), but
every method and comparison with fewer runs than planned, or with unequal runs, is marked.
"""

from __future__ import annotations

from collections.abc import Mapping

from benchmark.completeness import PARTIAL_MARK, seeds_mark
from benchmark.report import figures as fig
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext
from benchmark.report.tables import shown_interval

PARTIAL_NOTE = (
    f"{PARTIAL_MARK}n/m seeds: from the n seeds finished of the m the suite plans (a partial "
    "group, whose estimate may move as the rest finish); a group with no finished seed shows "
    "as missing."
)
"""The footnote of a table with partial groups."""

AGGREGATE_POLICY = (
    "Partial suite: each method's aggregates take the same number of runs on every task, the "
    "fewest it has finished on any task (its first n finished seeds in seed order; the runs left "
    "out are counted in Provenance), so that no task weighs more than another. Methods are not "
    "cut to the fewest runs of any method: the bootstrap resamples each method on its own, so "
    "fewer runs give a wider interval, not a biased one. A method with fewer runs per task than "
    f"the suite's seeds is marked {PARTIAL_MARK} with its count, and so is every P(X > Y) "
    "between methods with unequal runs (both counts); such comparisons may change as the "
    "suite finishes."
)
"""How the aggregates treat unequal groups (shown where some group is partial)."""


def shown_seeds(interval: Interval | None, runs: int, planned: int) -> str:
    """An estimate from `runs` of `planned` seeds.

    Args:
        interval: the estimate (None without runs).
        runs: the finished seeds it is computed from.
        planned: the seeds the suite plans.

    Returns:
        `shown_interval` with `†n/m seeds` beside it where seeds are missing, and
        `missing (0/m seeds)` without any.
    """
    if runs == 0 or interval is None:
        return f"missing (0/{planned} seeds)"
    return shown_interval(interval) + seeds_mark(runs, planned)


def curve_notes(
    context: ReportContext, curves: Mapping[str, Mapping[str, fig.Curve]]
) -> dict[str, str]:
    """What each panel of a curves figure says about its partial and missing methods.

    Args:
        context: the scored results.
        curves: task → method → its curve (the main methods that have one).

    Returns:
        task → `†seeds: dsr 2/3; missing: sac` (only the panels with such methods).
    """
    notes = {}
    for task, drawn in curves.items():
        partial = [
            f"{m} {c.runs}/{context.planned(m, task)}"
            for m, c in drawn.items()
            if c.runs < context.planned(m, task)
        ]
        missing = [m for m in context.main if context.cells(m, task) and m not in drawn]
        parts = [f"{PARTIAL_MARK}seeds: " + ", ".join(partial)] if partial else []
        parts += ["missing: " + ", ".join(missing)] if missing else []
        if parts:
            notes[task] = "; ".join(parts)
    return notes


CURVE_NOTE = (
    f" A panel's {PARTIAL_MARK} line names the methods whose curve averages fewer finished "
    "seeds than the suite plans there (finished/planned), and the methods with none (missing)."
)
"""Added to a curves figure's caption where some panel has a note."""


def aggregate_mark(context: ReportContext, method: str) -> str:
    """` †2/3 seeds` where the method's aggregate has fewer runs per task than planned."""
    return seeds_mark(context.matrices[method].shape[0], context.planned(method))


def pair_mark(context: ReportContext, x: str, y: str) -> str:
    """` †3 vs 2 runs per task` where X and Y have unequal runs or fewer than planned."""
    nx, ny = context.matrices[x].shape[0], context.matrices[y].shape[0]
    if nx == ny and not (aggregate_mark(context, x) or aggregate_mark(context, y)):
        return ""
    return f" {PARTIAL_MARK}{nx} vs {ny} runs per task"
