"""The live progress display of a launch: cells done / running / failed, env steps done of the
launch's total, the steps per second of all running runs, the time left, and per running run its
env steps and steps per second. A live table on a terminal; plain lines in logs (CI, pipes): each
start and end of a run (and of each artifact built before the runs), and the progress line every
`PLAIN_SUMMARY_PERIOD_S` seconds.

The time left comes from the suite's cost model (`benchmark.cost`): the launcher hands the display
the cells it will run with their predicted seconds (`expect`); running cells count at their
measured rates, queued ones at their predictions corrected by how fast the measured ones go (or,
without predictions, at the running cells' mean rate), scheduled over the workers. The line
shows that estimate smoothed over `ETA_SMOOTHING_S` seconds of wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from benchmark.cost import (
    PlannedCell,
    RunningCell,
    format_duration,
    remaining_seconds,
    speed_factor,
)

if TYPE_CHECKING:
    from benchmark.launchers.time_limit import TimeLimit

PLAIN_SUMMARY_PERIOD_S = 30.0
ETA_SMOOTHING_S = 20.0
"""Time constant of the shown time left: the predicted end time is smoothed exponentially over
wall time, so a rate measured over a few seconds does not swing the estimate up and down."""


def smoothed_end(
    previous: tuple[float, float] | None, end: float, now: float, tau: float = ETA_SMOOTHING_S
) -> float:
    """The predicted end time moved toward a new prediction by the time passed.

    Args:
        previous: (smoothed end time, when it was computed), or None for the first prediction.
        end: the new prediction of the end time (`now` + seconds left).
        now: the time of the new prediction.
        tau: the smoothing's time constant in seconds.

    Returns:
        The smoothed end time: `end` itself at first, then a step toward it of 1 - exp(-dt/tau),
        so that the result does not depend on how often the display asks.
    """
    if previous is None:
        return end
    last_end, last_at = previous
    step = 1.0 - math.exp(-max(now - last_at, 0.0) / tau)
    return last_end + step * (end - last_end)


class Display:
    def __init__(self, total: int, console: Console | None = None) -> None:
        self.total = total
        self.console = console or Console(stderr=True)
        self.running: dict[str, dict[str, Any]] = {}
        self.counts = {"done": 0, "skipped": 0, "failed": 0, "interrupted": 0}
        self.stop_requested = False
        self._live: Live | None = None
        self._last_plain = time.monotonic()
        self.work: dict[str, PlannedCell] = {}
        """The cells this launch runs, in launch order, with their predictions (`expect`)."""
        self.workers = 1
        self._started_at: dict[str, float] = {}
        self._finished: dict[str, tuple[float, float | None]] = {}
        """Per cell finished in this launch: (measured seconds, predicted seconds)."""
        self._steps_done = 0
        """Env steps of the cells finished in this launch."""
        self._steps_dropped = 0
        """Env steps that failed or interrupted cells will not take in this launch."""
        self.building: str | None = None
        """The artifact being built before the cells start (`build_started`)."""
        self.time_limit: TimeLimit | None = None
        self.stop_reason = ""
        self._eta: tuple[float, float] | None = None
        """(smoothed end time, when) of the time left shown (`smoothed_end`)."""

    # -- context: start and stop the live view ----------------------------------------------

    def __enter__(self) -> Display:
        if self.console.is_terminal:
            self._live = Live(
                self._render(), console=self.console, refresh_per_second=4, transient=False
            )
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.update(self._render())
            self._live.__exit__(None, None, None)
            self._live = None

    # -- events -----------------------------------------------------------------------------

    def expect(
        self, work: Sequence[PlannedCell], workers: int, time_limit: TimeLimit | None = None
    ) -> None:
        """Announce the cells this launch will run (in the order they start), with their
        predicted seconds where known, and how many run at once.

        Args:
            work: the cells to run.
            workers: parallel runs.
            time_limit: the launch's time limit, if any (shown with what still fits).
        """
        self.work = {cell.name: cell for cell in work}
        self.workers = max(1, workers)
        self.time_limit = time_limit
        if time_limit is not None:
            self._plain(f"time limit {time_limit.text}: {self._limit_text()}")
        self._refresh()

    def started(self, name: str, resumed: bool = False) -> None:
        """A run began (`resumed`: from its checkpoint)."""
        budget = self.work[name].steps if name in self.work else None
        self.running[name] = {"steps": 0, "budget": budget, "steps_per_s": 0.0}
        self._started_at[name] = time.monotonic()
        self._plain(f"{'resumed' if resumed else 'started':<8} {name}")
        self._refresh()

    def update(self, name: str, message: Mapping[str, Any]) -> None:
        self.running.setdefault(name, {}).update(message)
        self._started_at.setdefault(name, time.monotonic())
        self._refresh()
        if self._live is None and time.monotonic() - self._last_plain > PLAIN_SUMMARY_PERIOD_S:
            self._last_plain = time.monotonic()
            self._print(self._header())

    def finished(self, name: str, status: str, reason: str = "") -> None:
        state = self.running.pop(name, None) or {}
        self.counts[status] = self.counts.get(status, 0) + 1
        if status != "skipped":
            planned = self.work.get(name)
            budget = planned.steps if planned else int(state.get("budget") or 0)
            if status == "done":
                self._steps_done += budget
                started = self._started_at.get(name)
                if started is not None:
                    predicted = planned.seconds if planned else None
                    self._finished[name] = (time.monotonic() - started, predicted)
            else:
                reached = int(state.get("steps", 0))
                self._steps_done += reached
                self._steps_dropped += max(budget - reached, 0)
            self._plain(f"{status:<8} {name}" + (f": {reason}" if reason else ""))
        self._refresh()

    def build_started(self, name: str, what: str) -> None:
        """An artifact's build began (`name`: kind/hash; `what`: what it is, for how many)."""
        self.building = name
        self._plain(f"{'building':<8} {name}  {what}")
        self._refresh()

    def build_progress(self, name: str, detail: str) -> None:
        """How far a running build is (`detail`: '1,250 of 10,000 episodes, ~36 min left')."""
        self._plain(f"{'building':<8} {name}: {detail}")

    def build_finished(self, name: str, status: str, detail: str) -> None:
        """An artifact's build ended (`status`: 'built' or 'failed'; `detail`: its time or why)."""
        self.building = None
        self._plain(f"{status:<8} {name}" + (" " if status == "built" else ": ") + detail)
        self._refresh()

    def stopping(self, reason: str = "") -> None:
        """Running runs were asked to stop (`reason`: why, if not a Ctrl-C)."""
        self.stop_requested = True
        self.stop_reason = reason
        why = f" ({reason})" if reason else ""
        self._print(
            Text(
                f"stopping{why}: each running run checkpoints at its next episode start "
                "(Ctrl-C again to kill at once)",
                style="yellow",
            )
        )
        self._refresh()

    # -- the estimate -------------------------------------------------------------------------

    def steps_done(self) -> tuple[int, int]:
        """(env steps done, env steps in all) of this launch's cells."""
        running = sum(int(state.get("steps", 0)) for state in self.running.values())
        total = sum(cell.steps for cell in self.work.values()) - self._steps_dropped
        if not self.work:  # no plan: what the running runs report
            total = self._steps_done + sum(
                int(state.get("budget") or 0) for state in self.running.values()
            )
        return self._steps_done + running, total

    def steps_per_s(self) -> float:
        """Env steps per second of all running runs together (each measured since its start)."""
        return sum(float(state.get("steps_per_s", 0.0)) for state in self.running.values())

    def slowdown(self) -> float:
        """Measured over predicted seconds of this launch's cells so far (1 until measured)."""
        return speed_factor(list(self._finished.values()), self._running_cells()) or 1.0

    def seconds_left(self) -> float | None:
        """Wall seconds until this launch is done (None: not known yet); see the module doc."""
        running = self._running_cells()
        queued = self._queued()
        if not running and not queued:
            return 0.0
        return remaining_seconds(running, queued, list(self._finished.values()), self.workers)

    def _running_cells(self) -> list[RunningCell]:
        now = time.monotonic()
        running = []
        for name, state in self.running.items():
            planned = self.work.get(name)
            budget = int(state.get("budget") or (planned.steps if planned else 0))
            running.append(
                RunningCell(
                    int(state.get("steps", 0)),
                    budget,
                    float(state.get("steps_per_s", 0.0)),
                    now - self._started_at.get(name, now),
                    planned.seconds if planned else None,
                )
            )
        return running

    def _queued(self) -> list[PlannedCell]:
        return [cell for name, cell in self.work.items() if name not in self._started_at]

    def _limit_text(self) -> str:
        """'1.2 h left, 3 of 7 queued cells short enough to start' (each alone: how many of
        them the rest of the limit holds together is the scheduler's to find out)."""
        assert self.time_limit is not None
        queued = self._queued()
        fit = sum(1 for cell in queued if self.time_limit.fits(cell.seconds, self.slowdown()))
        left = format_duration(max(self.time_limit.left(), 0.0))
        return f"{left} left, {fit} of {len(queued)} queued cells short enough to start"

    def shown_seconds_left(self) -> float | None:
        """`seconds_left` smoothed over wall time (`smoothed_end`), for the progress line."""
        left = self.seconds_left()
        if left is None or left == 0.0:
            return left
        now = time.monotonic()
        self._eta = (smoothed_end(self._eta, now + left, now), now)
        return max(self._eta[0] - now, 0.0)

    def progress_text(self) -> str:
        """'env steps 1,200/4,000, 350 steps/s, ~8 s left'."""
        done, total = self.steps_done()
        left = self.shown_seconds_left()
        when = f"~{format_duration(left)} left" if left is not None else "time left unknown"
        return f"env steps {done:,}/{total:,}, {self.steps_per_s():,.0f} steps/s, {when}"

    # -- rendering --------------------------------------------------------------------------

    def _plain(self, line: str) -> None:
        self._print(Text(line))

    def _print(self, line: Text) -> None:
        """One line above the live view; without one (a log, a pipe) unwrapped, whatever the
        console's width, so that each event stays one line a reader can grep."""
        if self._live is not None:
            self._live.console.print(line)
        else:
            self.console.print(line, soft_wrap=True)

    def _refresh(self) -> None:
        if self._live is not None:
            self._live.update(self._render())

    def _header(self) -> Text:
        done = self.counts["done"] + self.counts["skipped"]
        text = (
            f"cells {done}/{self.total} done ({self.counts['skipped']} earlier), "
            f"{len(self.running)} running, {self.counts['failed']} failed"
        )
        if self.counts["interrupted"]:
            text += f", {self.counts['interrupted']} interrupted"
        if self.building is not None:
            text += f"; building {self.building}"
        if self.running or self._queued():
            text += f"; {self.progress_text()}"
        if self.time_limit is not None:
            text += f"; limit {self.time_limit.text}: {self._limit_text()}"
        if self.stop_requested:
            text += "  [stopping]"
        return Text(text, style="bold")

    def _render(self) -> Group:
        table = Table(box=None, pad_edge=False)
        table.add_column("run")
        table.add_column("env steps", justify="right")
        table.add_column("steps/s", justify="right")
        for name, state in sorted(self.running.items()):
            budget = state.get("budget")
            steps = state.get("steps", 0)
            shown = f"{steps:,}/{budget:,}" if budget else f"{steps:,}"
            table.add_row(name, shown, f"{state.get('steps_per_s', 0.0):,.0f}")
        return Group(self._header(), table)
