"""How complete a suite is: the words `status` and the report share for a results folder whose
planned cells (suite.json) have not all finished, and the cells not finished grouped per
method × task, so that the missing cells of a 72-cell suite stay readable.

A long suite runs in time-limited chunks and its report is rebuilt after each one: both commands
say "partial: N of M cells" until every planned cell has finished ("complete: M of M cells"), and
name each cell not finished with its state (not started, interrupted at step S, failed, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

FINISHED = "finished"
NOT_STARTED = "not started"

PARTIAL_MARK = "†"
"""Beside a number computed from fewer finished seeds than the suite plans."""


def state_text(status: str, last_step: int | None, reason: str = "") -> str:
    """A cell's state in words.

    Args:
        status: `status`'s (done, failed, running, interrupted, missing) or the report's (done,
            failed, unfinished, missing) word for the cell.
        last_step: the env step of its last evaluation on disk (None: no evaluation).
        reason: failed.json's reason, for a failed cell.

    Returns:
        "finished", "not started", "interrupted at step S", "running, at step S" or
        "failed: reason".
    """
    at = f"at step {last_step:,}" if last_step is not None else "before its first evaluation"
    if status == "done":
        return FINISHED
    if status == "missing":
        return NOT_STARTED
    if status == "failed":
        return f"failed: {reason}" if reason else "failed"
    if status == "running":
        return f"running, {at}"
    return f"interrupted {at}"


@dataclass(frozen=True)
class CellProgress:
    """One planned cell: which group it belongs to and how far it got."""

    method: str
    """`algorithm`, or `algorithm:variant` for a variant."""
    task: str
    seed: int | None
    folder: str
    state: str
    """`state_text`'s words."""

    @property
    def finished(self) -> bool:
        return self.state == FINISHED


@dataclass(frozen=True)
class PendingGroup:
    """A method × task with cells not finished."""

    method: str
    task: str
    finished: int
    planned: int
    pending: tuple[CellProgress, ...]

    def seeds(self) -> str:
        """`2 of 3 seeds finished`."""
        return f"{self.finished} of {self.planned} seeds finished"

    def cells(self) -> str:
        """Each cell not finished: `seed 2 interrupted at step 4,000 (folder)`, `; `-joined."""
        return "; ".join(f"seed {c.seed} {c.state} ({c.folder})" for c in self.pending)


def completeness(cells: Sequence[CellProgress]) -> str:
    """`complete: M of M cells` or `partial: N of M cells` (N finished of the M planned)."""
    finished = sum(c.finished for c in cells)
    word = "complete" if finished == len(cells) else "partial"
    return f"{word}: {finished} of {len(cells)} cells"


def pending_groups(cells: Sequence[CellProgress]) -> list[PendingGroup]:
    """The method × task groups with cells not finished, in the order of their first cell.

    Args:
        cells: every planned cell.

    Returns:
        One group per method × task that has a cell not finished.
    """
    groups: dict[tuple[str, str], list[CellProgress]] = {}
    for cell in cells:
        groups.setdefault((cell.method, cell.task), []).append(cell)
    out = []
    for (method, task), members in groups.items():
        pending = tuple(c for c in members if not c.finished)
        if pending:
            finished = len(members) - len(pending)
            out.append(PendingGroup(method, task, finished, len(members), pending))
    return out


def seeds_mark(runs: int, planned: int) -> str:
    """What goes beside a number from `runs` of `planned` seeds: "" if none is missing,
    else ` †2/3 seeds`."""
    return "" if runs >= planned else f" {PARTIAL_MARK}{runs}/{planned} seeds"
