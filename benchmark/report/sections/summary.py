"""The opening summary: the suite's description, its cells by status and the final-score rule."""

from __future__ import annotations

from collections import Counter

from benchmark.report.context import ReportContext
from benchmark.report.render import Block, Paragraph
from benchmark.report.section import Section


def summary(context: ReportContext) -> Section:
    """The report's first paragraphs.

    Args:
        context: the scored results.

    Returns:
        The description (if the suite has one), the count of cells by status and, if some cells
        are not scored, a pointer to the Provenance section.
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
    blocks: list[Block] = [Paragraph(description)] if description else []
    blocks.append(Paragraph(text))
    not_done = counts["failed"] + counts["unfinished"] + counts["missing"]
    if not_done:
        blocks.append(
            Paragraph(
                f"{not_done} cells are not in the scores; the Provenance section names each "
                "with its reason."
            )
        )
    return Section(blocks=tuple(blocks))
