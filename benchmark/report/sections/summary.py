"""The opening summary: whether the suite is complete, the suite's description, its cells by
status, the final-score rule and, for a partial suite, the cells not finished per method × task."""

from __future__ import annotations

from collections import Counter

from benchmark.completeness import PARTIAL_MARK, pending_groups
from benchmark.report.context import ReportContext
from benchmark.report.render import Block, Paragraph, Table
from benchmark.report.section import Section
from benchmark.report.tables import text_rows


def summary(context: ReportContext) -> Section:
    """The report's first paragraphs.

    Args:
        context: the scored results.

    Returns:
        `complete: M of M cells` or `partial: N of M cells` (then what a partial report shows),
        the description (if the suite has one), the count of cells by status and, if some cells
        are not finished, a table of them per method × task with their states.
    """
    results = context.results
    counts = Counter(c.status for c in results.cells)
    description = str(results.suite.get("description") or "").strip()
    text = (
        f"{len(results.cells)} cells ({len(context.methods)} methods × {len(context.tasks)} tasks "
        f"× {len(results.suite.get('seeds', []))} seeds): "
        + ", ".join(f"{counts[s]} {s}" for s in ("done", "failed", "unfinished", "missing"))
        + f". Final score: {context.rule.describe()}."
    )
    blocks: list[Block] = [Paragraph(_completeness_text(context))]
    if description:
        blocks.append(Paragraph(description))
    blocks.append(Paragraph(text))
    if not context.complete:
        blocks.append(_pending_table(context))
    return Section(blocks=tuple(blocks))


def _completeness_text(context: ReportContext) -> str:
    """The summary line: complete, or partial and what that means for every number below."""
    line = f"{context.completeness()} finished."
    if context.complete:
        return line
    return (
        f"{line} The suite has not finished: every number below comes from the finished cells "
        f"only, and a method × task with fewer finished seeds than the suite plans is marked "
        f"{PARTIAL_MARK} with its count (finished/planned seeds); one with none shows as "
        "missing. The cells not finished are listed below (with their reasons in the Provenance "
        "section)."
    )


def _pending_table(context: ReportContext) -> Table:
    """The cells not finished, a row per method × task: its finished seeds, then each cell."""
    groups = pending_groups(context.progress)
    return Table(
        ("method", "task", "seeds", "not finished: seed, state (folder)"),
        text_rows((g.method, g.task, g.seeds(), g.cells()) for g in groups),
        "Cells not finished, per method × task",
        "tables/cells.csv",
    )
