"""What the finished runs cost: per method, the wall time done.json records and the rate it gives.

A run trains on one torch thread in one process, so its wall time is about its CPU time on a
core of its own, and more where the machine was shared (the report cannot tell: what ran beside
a cell is not recorded). A resumed run's wall time adds its sessions', work lost to a stop
included. This is what a suite's findings compare with the dry-run's estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.files import read_json
from benchmark.report.context import ReportContext
from benchmark.report.render import Heading, Table
from benchmark.report.section import Section
from benchmark.report.tables import text_rows
from benchmark.store import RunFolder


@dataclass(frozen=True)
class MethodTime:
    """The finished runs of one method: how many, their wall seconds and env steps."""

    method: str
    runs: int
    seconds: list[float]
    steps: int

    def shown(self) -> tuple[str, ...]:
        total = sum(self.seconds)
        return (
            self.method,
            str(self.runs),
            f"{total / 3600:.2f}",
            f"{min(self.seconds) / 60:.0f}-{max(self.seconds) / 60:.0f}",
            f"{self.steps / total:.0f}" if total > 0 else "–",
        )


def method_times(context: ReportContext) -> list[MethodTime]:
    """Per method (in report order), its finished runs' wall times from their done.json (a run
    whose done.json cannot be read, or records no time, is left out)."""
    seconds: dict[str, list[float]] = {}
    steps: dict[str, int] = {}
    for cell in context.results.cells:
        if cell.status != "done":
            continue
        try:
            done = read_json(RunFolder(context.results.path / cell.folder).done)
            wall, ran = float(done["wall_time"]), int(done["steps"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        seconds.setdefault(cell.method, []).append(wall)
        steps[cell.method] = steps.get(cell.method, 0) + ran
    return [MethodTime(m, len(s), s, steps[m]) for m, s in seconds.items()]


def runtime(context: ReportContext) -> Section:
    """The run-time subsection of Provenance.

    Args:
        context: the scored results.

    Returns:
        A table of each method's finished runs, their hours in all, minutes per run and env
        steps per second; empty where no run finished.
    """
    rows = method_times(context)
    if not rows:
        return Section()
    return Section(
        (
            Heading("Run time", 3),
            Table(
                ("method", "finished runs", "hours in all", "minutes per run", "env steps/s"),
                text_rows(r.shown() for r in rows),
                "Wall time of the finished runs (done.json; one torch thread each, so about their "
                "CPU time where a run had a core to itself, more where it shared one; a resumed "
                "run adds its sessions')",
            ),
        )
    )
