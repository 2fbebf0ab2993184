"""`generate_report`: a results folder → `index.html`, `report.md`, `figures/`, `tables/`.

The steps: load the cells (`load`), score them once into a `ReportContext` (`context`), compute each
section from it (`sections/`: aggregates, per-task scores and curves, training curves, ablations
and sweeps, published numbers, provenance and the audit), then draw the figures, write the tables
and render the blocks (`render`). Everything is seeded from `ReportOptions.seed`: the same results
give byte-identical tables and Markdown (and, on the same matplotlib, identical figures).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark.files import atomic_write_text
from benchmark.report.aggregates import Interval
from benchmark.report.context import ReportContext, ReportOptions
from benchmark.report.load import Results, ResultsError, load_results
from benchmark.report.render import render_html, render_markdown
from benchmark.report.section import Section
from benchmark.report.sections.aggregates import AggregatesSection, aggregates
from benchmark.report.sections.audit import audit
from benchmark.report.sections.diagnostics import diagnostics
from benchmark.report.sections.per_task import final_scores, sample_efficiency
from benchmark.report.sections.provenance import provenance
from benchmark.report.sections.references import references
from benchmark.report.sections.returns import returns_on_success_tasks
from benchmark.report.sections.summary import summary
from benchmark.report.sections.training import training_curves
from benchmark.report.sections.variants import ablations, sweeps
from benchmark.report.tables import DataTable


@dataclass
class ReportOutput:
    """What `generate_report` wrote and computed."""

    out: Path
    index: Path
    markdown: Path
    figures: list[Path]
    tables: dict[str, DataTable]
    aggregates: dict[str, dict[str, Interval]]
    results: Results
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


def left_out(context: ReportContext, sections: Sequence[Section]) -> list[str]:
    """What the scores and the sections leave out, and why, in report order."""
    return [*context.notes, *(n for s in sections for n in s.notes)]


def report_sections(context: ReportContext) -> tuple[list[Section], AggregatesSection]:
    """Every section of the report, in the order it is shown.

    Args:
        context: the scored results.

    Returns:
        The sections (the headline aggregates first, then the per-task detail, the variants,
        the published numbers and the provenance), and the aggregates section among them.
    """
    headline = aggregates(context)
    body: list[Section] = [
        headline,
        final_scores(context),
        sample_efficiency(context),
        returns_on_success_tasks(context),
        training_curves(context),
        diagnostics(context),
        ablations(context),
        sweeps(context),
        references(context),
    ]
    closing = [provenance(context, left_out(context, body)), audit(context)]
    return [summary(context), *body, *closing], headline


def _output_folder(source: Path, out: Path | str | None) -> Path:
    """Where the report goes: `out`, or reports/<results folder's name>/ unless that holds the
    report of another results folder (ResultsError: pass `out`)."""
    out_dir = Path(out) if out is not None else Path("reports") / source.name
    recorded = out_dir / "source.json"
    if out is None and recorded.is_file():
        try:
            earlier = json.loads(recorded.read_text()).get("results")
        except (OSError, ValueError, AttributeError):
            earlier = None
        if earlier not in (None, str(source)):
            raise ResultsError(
                f"{out_dir} holds the report of another results folder ({earlier}); "
                "choose a folder for this one with --out"
            )
    return out_dir


def _unlisted_runs(source: Path, results: Results) -> list[str]:
    """Run folders in the results folder that suite.json does not list, by name."""
    listed = {Path(c.folder).name for c in results.cells}
    return sorted(
        p.name
        for p in source.iterdir()
        if p.is_dir() and p.name not in listed and (p / "config.yaml").is_file()
    )


def _cells_record(context: ReportContext) -> dict[str, Any]:
    """source.json's `cells`: complete or partial, the counts and every cell not finished.

    Args:
        context: the scored results.

    Returns:
        `{"completeness": "partial: N of M cells", "complete": bool, "finished": N,
        "planned": M, "not_finished": [{folder, method, task, seed, state}, ...]}`.
    """
    cells = context.progress
    return {
        "completeness": context.completeness(),
        "complete": context.complete,
        "finished": sum(c.finished for c in cells),
        "planned": len(cells),
        "not_finished": [dataclasses.asdict(c) for c in cells if not c.finished],
    }


def _write(
    out_dir: Path, title: str, sections: Sequence[Section]
) -> tuple[list[Path], dict[str, DataTable]]:
    """Draw the sections' figures, write their tables, then render report.md and index.html.

    Args:
        out_dir: the report folder (figures/ and tables/ exist).
        title: the report's title.
        sections: the sections in report order.

    Returns:
        The figure paths and the tables by name, in report order.
    """
    figures = [f.draw(out_dir / "figures" / f.name) for s in sections for f in s.figures]
    tables = {t.name: t for s in sections for t in s.tables}
    for table in tables.values():
        table.write(out_dir / "tables")
    blocks = [b for s in sections for b in s.blocks]
    atomic_write_text(out_dir / "report.md", render_markdown(title, blocks))
    atomic_write_text(out_dir / "index.html", render_html(title, blocks, out_dir))
    return figures, tables


def generate_report(
    results_dir: Path | str, out: Path | str | None = None, options: ReportOptions | None = None
) -> ReportOutput:
    """Write the report of a results folder (default out: reports/<results folder's name>/, which
    is reports/<suite name>/ for the default results/<suite name>). The report records the folder
    it was built from in source.json, with the run folders on disk that suite.json does not list
    (earlier versions of the suite: not scored, and named so in its Provenance section, beside the
    `benchmark verify` audits of RESULTS/verify.json if there are any); a default out that
    holds the report of another results folder is refused (ResultsError: pass `out`). source.json
    also says whether the suite is complete (`cells`: `partial: N of M cells` and every cell not
    finished, with its state); a partial suite's title says so too."""
    start = time.perf_counter()
    options = options or ReportOptions()
    results = load_results(results_dir, options.lookup)
    source = Path(results_dir).resolve()
    out_dir = _output_folder(source, out)
    unlisted = _unlisted_runs(source, results)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    (out_dir / "tables").mkdir(parents=True, exist_ok=True)
    context = ReportContext.create(results, options, unlisted)
    sections, headline = report_sections(context)
    title = f"Report: suite {results.name}"
    if not context.complete:
        title += f" ({context.completeness()})"
    figures, tables = _write(out_dir, title, sections)
    record = {
        "results": str(source),
        "suite": results.name,
        "runs_not_in_suite": unlisted,
        "cells": _cells_record(context),
    }
    atomic_write_text(out_dir / "source.json", json.dumps(record, indent=2) + "\n")
    return ReportOutput(
        out=out_dir,
        index=out_dir / "index.html",
        markdown=out_dir / "report.md",
        figures=figures,
        tables=tables,
        aggregates={m: dict(metrics) for m, metrics in headline.intervals.items()},
        results=results,
        seconds=time.perf_counter() - start,
        notes=left_out(context, sections),
    )
