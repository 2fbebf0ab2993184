"""One run of the check through the harness's `run_cell` (with a time limit), and the algorithm
as the runner builds it for a run."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.check.subject import Subject


class RunTimeout(Exception):
    """A run of the check took longer than its time limit (recorded as the run's failure)."""


@dataclass
class Run:
    """One run of the check: its folder and how it ended."""

    folder: Path
    status: str
    reason: str = ""
    resets: int = 0
    """Episode starts the harness saw (calls of `should_stop`)."""

    @property
    def ok(self) -> bool:
        return self.status == "done"

    def why(self) -> str:
        return f"{self.status}" + (f": {self.reason}" if self.reason else "")


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise `RunTimeout` in the block after `seconds` (main thread only; elsewhere no limit)."""
    import threading

    if threading.current_thread() is not threading.main_thread() or seconds <= 0:
        yield
        return

    def expire(signum: int, frame: Any) -> None:
        raise RunTimeout(f"the run took longer than {seconds:g} s (does train() return?)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_once(
    subject: Subject,
    label: str,
    seed_index: int = 0,
    should_stop: Callable[[], bool] | None = None,
) -> Run:
    """Run (or resume) one cell of the subject with `run_cell`, counting its episode starts.

    Args:
        subject: what is checked.
        label: the run's results folder under the scratch folder.
        seed_index: 0 for seed 0, 1 for the other seed.
        should_stop: asked at every episode start (default: never stop).

    Returns:
        How the run ended.
    """
    from benchmark.runner import RunOptions, run_cell

    resets = 0

    def counting_stop() -> bool:
        nonlocal resets
        resets += 1
        return should_stop() if should_stop is not None else False

    folder = subject.folder(label, seed_index)
    with time_limit(subject.timeout_s):
        result = run_cell(
            subject.cells[seed_index],
            folder,
            should_stop=counting_stop,
            options=RunOptions(artifacts=subject.artifacts),
        )
    return Run(folder, result.status, result.reason, resets)


def build_fresh(subject: Subject, folder: Path, seed_index: int = 0) -> Any:
    """The algorithm as the runner builds it for a run (seeded, with its skill model), before it
    trains or loads anything.

    Args:
        subject: what is checked.
        folder: a run folder of the subject (its results folder keeps the skill model's copy).
        seed_index: which seed.

    Returns:
        The algorithm.
    """
    import torch

    from benchmark.runner import RunOptions, _Session
    from benchmark.store import RunFolder

    # The runner's own build (seeding, envs, skill model), not a copy of it.
    session = _Session(
        subject.cells[seed_index],
        RunFolder(folder),
        None,
        lambda: False,
        RunOptions(artifacts=subject.artifacts),
    )
    session._build(torch.device("cpu"))
    return session.algo
