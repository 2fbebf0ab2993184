"""The report stage: `python -m benchmark report RESULTS [--out DIR]`.

`generate_report(results, out, ReportOptions(...))` turns a results folder written by `run` into
`index.html` (self-contained), `report.md`, `figures/` and `tables/`, following Agarwal et al.
(2021, rliable) and Henderson et al. (2018): normalised per-task scores, a stated final-score rule,
aggregates across tasks with stratified bootstrap CIs, performance profiles, probability of
improvement, sample-efficiency curves, ablation and sweep tables, and a provenance section that
names every failed, unfinished or missing cell.
"""

from typing import Any

# Imported on first use: the CLI builds its parser from this package, and plotting libraries are
# slow to import.
_EXPORTS = {
    "ReportOptions": "benchmark.report.context",
    "ReportOutput": "benchmark.report.build",
    "generate_report": "benchmark.report.build",
    "add_report_command": "benchmark.report.cli",
    "ResultsError": "benchmark.report.load",
    "load_results": "benchmark.report.load",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'benchmark.report' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_EXPORTS[name]), name)
