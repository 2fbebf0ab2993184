"""`python -m benchmark status RESULTS [--json]`: where every cell of a results folder stands,
read from the run folders alone (no report is built, nothing is written).

A cell is
- `done`: done.json is there (`modified` too, naming the files, where a file changed after it
  finished: its checksum in done.json no longer matches; `run --rerun-modified` reruns it);
- `failed`: failed.json is there (with its reason);
- `running`: it has a checkpoint or evaluations and wrote a file in the last `RUNNING_WINDOW_S`
  seconds (a heuristic: a run writes its episode log at every episode end);
- `interrupted`: it has a checkpoint or evaluations but wrote nothing for longer (the same `run`
  command resumes it);
- `missing`: no run folder, or one without any evaluation (never started).

Run folders on disk that the folder's current suite.json does not list (from an earlier version of
the suite: see `suite-history/`) are listed apart, as `not in suite`.

Below the table: `complete: M of M cells`, or `partial: N of M cells` with the cells not finished
grouped per method × task (`benchmark.completeness`), each with its state.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmark.completeness import CellProgress, completeness, pending_groups, state_text
from benchmark.files import read_json
from benchmark.store import RunFolder, SuiteRecord, SuiteRecordError
from benchmark.variants import BASE_VARIANT

RUNNING_WINDOW_S = 120.0
"""A run folder written to within this many seconds counts as running."""

EXIT_OK, EXIT_BAD_INPUT = 0, 2


class StatusError(ValueError):
    """A folder that is not a results folder (no readable suite.json)."""


@dataclass
class CellStatus:
    folder: str
    status: str
    """done, failed, running, interrupted or missing (see the module docstring)."""
    algorithm: str = ""
    task: str = ""
    variant: str = ""
    seed: int | None = None
    reason: str = ""
    """failed.json's reason; for a done cell whose files changed, which ones."""
    modified: list[str] = field(default_factory=list)
    last_step: int | None = None
    """The env step of the last evaluation on disk."""
    budget: int | None = None
    final_return: float | None = None
    """Return of the last evaluation on disk (the final score of a done run)."""
    final_success: float | None = None
    in_suite: bool = True
    state: str = ""
    """The status in words: finished, not started, interrupted at step S, failed: reason."""

    def progress(self) -> CellProgress:
        """The cell as `benchmark.completeness` groups it."""
        variant = self.variant or BASE_VARIANT
        method = self.algorithm if variant == BASE_VARIANT else f"{self.algorithm}:{variant}"
        return CellProgress(method, self.task, self.seed, self.folder, self.state)


def read_suite_record(results: Path) -> SuiteRecord:
    """The suite.json of a results folder.

    Args:
        results: the results folder.

    Returns:
        Its record; raises StatusError saying what is wrong if it has none.
    """
    try:
        return SuiteRecord.read(results)
    except FileNotFoundError:
        raise StatusError(
            f"{results}: no suite.json here (not a results folder from `run`)"
        ) from None
    except SuiteRecordError as error:
        raise StatusError(f"{Path(results) / 'suite.json'}: {error}") from None


def _last_eval(path: Path) -> dict[str, str] | None:
    try:
        with path.open(newline="") as handle:
            rows = [r for r in csv.DictReader(handle) if r.get("step") not in (None, "")]
    except (OSError, csv.Error, UnicodeDecodeError):
        return None
    return rows[-1] if rows else None


def _number(text: Any) -> float | None:
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _newest_write(folder: Path) -> float:
    try:
        return max((p.stat().st_mtime for p in folder.iterdir() if p.is_file()), default=0.0)
    except OSError:
        return 0.0


def cell_status(folder: Path, now: float | None = None) -> CellStatus:
    """The status of one run folder (which need not exist)."""
    run = RunFolder(folder)
    out = CellStatus(folder.name, "missing", state=state_text("missing", None))
    if not folder.is_dir():
        return out
    try:  # as much as config.yaml tells, whatever its layout
        config = run.read_config() if run.config.is_file() else {}
    except (OSError, ValueError):
        config = {}
    out.algorithm = str(config.get("algorithm", ""))
    out.task = str(config.get("task", ""))
    out.variant = str(config.get("variant", ""))
    seed, budget = config.get("seed"), config.get("budget")
    out.seed = seed if isinstance(seed, int) else None
    out.budget = budget if isinstance(budget, int) else None
    last = _last_eval(run.evals) if run.evals.is_file() else None
    if last is not None:
        step = _number(last.get("step"))
        out.last_step = int(step) if step is not None else None
        out.final_return = _number(last.get("return"))
        out.final_success = _number(last.get("success"))
    if run.done.exists():
        out.status = "done"
        out.modified = run.modified_files()
        if out.modified:
            out.reason = f"modified after it finished: {', '.join(out.modified)}"
    elif run.failed.exists():
        out.status = "failed"
        try:
            out.reason = str(read_json(run.failed).get("reason", ""))
        except (OSError, ValueError, AttributeError):
            out.reason = "failed.json cannot be read"
    elif run.checkpoint.exists() or last is not None:
        age = (now if now is not None else time.time()) - _newest_write(folder)
        out.status = "running" if age <= RUNNING_WINDOW_S else "interrupted"
    out.state = state_text(out.status, out.last_step, out.reason)
    return out


def results_status(results: Path) -> list[CellStatus]:
    """Every cell suite.json lists, then every run folder on disk that it does not list."""
    results = Path(results)
    record = read_suite_record(results)
    now = time.time()
    cells: list[CellStatus] = []
    listed: set[str] = set()
    for entry in record.cells:
        name = Path(entry.folder).name
        listed.add(name)
        status = cell_status(results / name, now)
        status.algorithm = status.algorithm or entry.algorithm
        status.task = status.task or entry.task
        status.variant = status.variant or entry.variant
        if status.seed is None:
            status.seed = entry.seed
        cells.append(status)
    for folder in sorted(p for p in results.iterdir() if p.is_dir() and p.name not in listed):
        if (folder / "config.yaml").is_file():
            status = cell_status(folder, now)
            status.in_suite = False
            cells.append(status)
    return cells


def _shown(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def format_table(cells: list[CellStatus]) -> str:
    rows = [("status", "last step", "return", "success", "cell", "")]
    for c in cells:
        step = "-" if c.last_step is None else f"{c.last_step:,}"
        if c.budget is not None:
            step += f"/{c.budget:,}"
        status = c.status + (" (modified)" if c.modified else "")
        if not c.in_suite:
            status += " (not in suite)"
        rows.append(
            (status, step, _shown(c.final_return), _shown(c.final_success), c.folder, c.reason)
        )
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = [
        "  ".join(r[i].ljust(widths[i]) if i != 1 else r[i].rjust(widths[i]) for i in range(5))
        + (f"  {r[5]}" if r[5] else "")
        for r in rows
    ]
    counts: dict[str, int] = {}
    for c in cells:
        if c.in_suite:
            counts[c.status] = counts.get(c.status, 0) + 1
    listed = sum(1 for c in cells if c.in_suite)
    summary = f"{listed} cells: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    extra = len(cells) - listed
    if extra:
        summary += f"; {extra} more run folders on disk not in the current suite.json"
    modified = sum(1 for c in cells if c.modified)
    if modified:
        summary += f"; {modified} finished runs modified since (run --rerun-modified reruns them)"
    return "\n".join([*(line.rstrip() for line in lines), summary, *format_completeness(cells)])


def format_completeness(cells: list[CellStatus]) -> list[str]:
    """`complete: M of M cells`, or `partial: N of M cells` and the cells not finished.

    Args:
        cells: the cells, those not in the suite among them (left out here).

    Returns:
        The lines: the completeness, then per method × task its finished seeds and each cell
        not finished with its state and folder.
    """
    planned = [c.progress() for c in cells if c.in_suite]
    groups = pending_groups(planned)
    lines = [completeness(planned) + (" (not finished, per method × task:)" if groups else "")]
    lines += [f"  {g.method} on {g.task}: {g.seeds()}: {g.cells()}" for g in groups]
    return lines


def add_status_command(subparsers: Any) -> argparse.ArgumentParser:
    status = subparsers.add_parser(
        "status",
        help="where every cell of a results folder stands (done, running, failed, missing)",
        description="A table of the cells of a results folder: done, running, interrupted, "
        "failed (with its reason) or missing, the last evaluated step and the final (last "
        "evaluated) return and success, read from the run folders without building the report. "
        "Finished runs whose files changed since are marked modified.",
    )
    status.add_argument("results", type=Path, help="results folder holding suite.json")
    status.add_argument("--json", action="store_true", help="machine-readable output")
    status.set_defaults(handler=run_status_command)
    return status


def run_status_command(args: argparse.Namespace) -> int:
    try:
        cells = results_status(args.results)
    except StatusError as error:
        print(f"status: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps([asdict(c) for c in cells], indent=2))
    else:
        print(format_table(cells))
    return EXIT_OK
