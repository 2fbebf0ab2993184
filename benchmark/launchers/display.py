"""The live progress display of a launch: cells done / running / failed, and per running run its
env steps and steps per second. A live table on a terminal; plain lines in logs (CI, pipes)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

PLAIN_SUMMARY_PERIOD_S = 30.0


class Display:
    def __init__(self, total: int, console: Console | None = None) -> None:
        self.total = total
        self.console = console or Console(stderr=True)
        self.running: dict[str, dict[str, Any]] = {}
        self.counts = {"done": 0, "skipped": 0, "failed": 0, "interrupted": 0}
        self.stop_requested = False
        self._live: Live | None = None
        self._last_plain = time.monotonic()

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

    def started(self, name: str) -> None:
        self.running[name] = {"steps": 0, "budget": None, "steps_per_s": 0.0}
        self._plain(f"started  {name}")
        self._refresh()

    def update(self, name: str, message: Mapping[str, Any]) -> None:
        self.running.setdefault(name, {}).update(message)
        self._refresh()
        if self._live is None and time.monotonic() - self._last_plain > PLAIN_SUMMARY_PERIOD_S:
            self._last_plain = time.monotonic()
            self.console.print(self._header())

    def finished(self, name: str, status: str, reason: str = "") -> None:
        self.running.pop(name, None)
        self.counts[status] = self.counts.get(status, 0) + 1
        if status != "skipped":
            self._plain(f"{status:<8} {name}" + (f": {reason}" if reason else ""))
        self._refresh()

    def stopping(self) -> None:
        self.stop_requested = True
        self.console.print(
            "[yellow]stopping: each running run checkpoints at its next episode start "
            "(Ctrl-C again to kill at once)[/yellow]"
        )
        self._refresh()

    # -- rendering --------------------------------------------------------------------------

    def _plain(self, line: str) -> None:
        if self._live is not None:
            self._live.console.print(line, highlight=False, markup=False)
        else:
            self.console.print(line, highlight=False, markup=False)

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
