"""A launch's time limit (`run --time-limit 2h30m`): which work may start, and when to stop.

A cell or an artifact build starts only where the cost model (`benchmark.cost`) predicts that it
ends inside the limit: its predicted seconds times `SAFETY_FACTOR` (and times how much slower than
predicted this launch's cells have gone so far), plus a reserve (`STOP_RESERVE_S`) for the
checkpoints and the exit. Of the cells that fit, the longest starts first, so the limit fills with
little idle time. A cell predicted to need more than the whole limit is never started, to be thrown
away: the summary names it with the limit it needs. The cost probes a launch runs first (about a
minute, once per machine: they are cached) count inside the limit.

With `fill` (`run --fill`), a worker that nothing fits any more starts the queued cell with the
least predicted time anyway, where at least `MIN_FILL_S` are left: it is stopped at the limit
like the others, and its checkpoint carries it on in the next launch on the same disk (elsewhere
it starts again), so a chunk of a long suite leaves no core idle.

At the limit less that reserve, every running cell is asked to stop: it checkpoints at its next
episode start and the command exits 0 after its summary. Running the same command again resumes:
a stopped cell from its checkpoint where that file is still there, from its start where it is not
(another machine); the same rows either way on the same CPU platform.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from benchmark.cost import PlannedCell, format_duration, schedule_makespan

SAFETY_FACTOR = 1.2
"""Predictions are scaled by this before they are compared with the time left (the cost model is
typically within 10-20% on an idle machine)."""
STOP_RESERVE_S = 120.0
"""Seconds kept at the end of the limit for the running cells' checkpoints and the exit (a tenth
of the limit where that is less)."""

MIN_FILL_S = 600.0
"""With `fill`, the least time left (after the reserve) in which a cell that cannot finish is still
started: less would checkpoint little more than its warm-up."""

_DURATION = re.compile(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m)?(?:(\d+(?:\.\d+)?)s)?")


def parse_duration(text: str) -> float:
    """Seconds of a duration written as `90m`, `2h30m`, `1h`, `45s` or plain seconds (`5400`).

    Args:
        text: the duration.

    Returns:
        Its length in seconds (> 0).

    Raises:
        ValueError: not a duration, or not positive.
    """
    text = text.strip().lower()
    match = _DURATION.fullmatch(text)
    try:
        seconds = float(text)
    except ValueError:
        if not text or match is None:
            raise ValueError(
                f"{text!r} is not a duration: write e.g. 90m, 2h30m, 45s or 5400 (seconds)"
            ) from None
        hours, minutes, secs = (float(g) if g else 0.0 for g in match.groups())
        seconds = 3600 * hours + 60 * minutes + secs
    if seconds <= 0:
        raise ValueError(f"a time limit must be positive, got {text!r}")
    return seconds


@dataclass
class TimeLimit:
    """The wall-clock limit of one launch, counted from its creation."""

    seconds: float
    fill: bool = False
    """Start cells that will not finish where nothing else fits (see the module docstring)."""
    started: float = field(default_factory=time.monotonic)

    @property
    def text(self) -> str:
        return format_duration(self.seconds)

    @property
    def reserve(self) -> float:
        """Seconds kept at the end for the checkpoints and the exit."""
        return min(STOP_RESERVE_S, self.seconds / 10)

    def left(self) -> float:
        """Seconds until the limit."""
        return self.seconds - (time.monotonic() - self.started)

    def stop_due(self) -> bool:
        """Whether the running cells must be asked to stop now."""
        return self.left() <= self.reserve

    def needed(self, predicted: float, slowdown: float = 1.0) -> float:
        """The seconds of limit a piece of work predicted to take `predicted` needs."""
        return predicted * SAFETY_FACTOR * max(slowdown, 1.0) + self.reserve

    def fits(self, predicted: float | None, slowdown: float = 1.0) -> bool:
        """Whether work predicted to take `predicted` seconds ends inside the limit (unknown
        predictions never fit)."""
        return predicted is not None and self.needed(predicted, slowdown) <= self.left()

    def fits_makespan(self, durations: Sequence[float], workers: int) -> bool:
        """Whether jobs of these predicted seconds, greedily over the workers, end in time."""
        return self.fits(schedule_makespan(durations, workers))


def next_cell(
    queued: Sequence[PlannedCell], limit: TimeLimit | None, slowdown: float = 1.0
) -> PlannedCell | None:
    """The cell to start next: the first queued one without a limit; with one, the longest
    that fits in the time left; where none fits and the limit has `fill`, the shortest, if
    `MIN_FILL_S` are left (None: none to start).

    Args:
        queued: the cells not started yet, in suite order.
        limit: the launch's time limit, if any.
        slowdown: measured over predicted seconds of this launch's cells so far (1: as
            predicted).

    Returns:
        The cell, or None.
    """
    if limit is None:
        return queued[0] if queued else None
    fitting = [c for c in queued if limit.fits(c.seconds, slowdown)]
    if fitting or not limit.fill or limit.left() - limit.reserve < MIN_FILL_S:
        return max(fitting, key=lambda c: c.seconds or 0.0, default=None)
    return min(queued, key=lambda c: float("inf") if c.seconds is None else c.seconds, default=None)


def why_not_started(cell: PlannedCell, limit: TimeLimit) -> str:
    """Why a cell was left for a later launch, in the summary's words."""
    if cell.seconds is None:
        return "no estimate of its time (see `run --dry-run`)"
    need = limit.needed(cell.seconds)
    if need > limit.seconds:
        return f"needs ~{format_duration(cell.seconds)}: run it with --time-limit of at least " + (
            format_duration(need)
        )
    return f"needs ~{format_duration(cell.seconds)}, did not fit in what was left"
