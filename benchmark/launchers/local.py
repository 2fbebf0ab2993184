"""The local launcher: a spawn-context process pool, one run per worker, with a live display.

First it builds the missing datasets and skill models the cells need, each once, independent
chains in parallel over the workers (`benchmark.launchers.builds`); then the runs start, and each
only loads the ones it needs.

Ctrl-C once: every running run checkpoints at its next episode start and stops; cells not started
yet are not started. Ctrl-C twice: the workers are killed at once (their last checkpoints remain).
Either way the next `benchmark run` of the suite resumes where this one left off.

With `workers=1` the runs go in this process (no pool), with the same stop behaviour.
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import torch

from benchmark.artifacts import ArtifactStore
from benchmark.cost import planned_work
from benchmark.launchers.builds import build_artifacts
from benchmark.launchers.display import Display
from benchmark.resolved import ResolvedRun
from benchmark.runner import RunOptions, RunResult, run_cell
from benchmark.store import RunFolder


@dataclass
class Summary:
    """What a launch did, cell by cell."""

    results: list[tuple[ResolvedRun, RunResult]] = field(default_factory=list)
    interrupted: bool = False

    def count(self, status: str) -> int:
        return sum(1 for _, r in self.results if r.status == status)

    @property
    def failed(self) -> list[tuple[ResolvedRun, RunResult]]:
        return [(c, r) for c, r in self.results if r.status == "failed"]


def default_workers() -> int:
    return os.cpu_count() or 1


TORCH_THREADS = 1
"""Torch intra-op threads of every run. One: the small networks of these methods gain little from
more, runs do not oversubscribe the cores, and a run's numbers do not depend on `--workers`
(float reductions can differ with the thread count)."""


class _StopSignal:
    """First SIGINT/SIGTERM: ask runs to stop at their next safe point. Second: raise."""

    def __init__(self, on_first: Callable[[], None]) -> None:
        self.requested = False
        self._on_first = on_first
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        self._on_first()


def skip_finished(
    cells: Sequence[ResolvedRun], results: Path, summary: Summary, display: Display
) -> list[ResolvedRun]:
    """Record finished cells as skipped; return the others (the work left)."""
    todo = []
    for cell in cells:
        folder = cell.folder(results)
        if RunFolder(folder).is_done():
            summary.results.append((cell, RunResult(folder, "skipped")))
            display.finished(cell.folder_name, "skipped")
        else:
            todo.append(cell)
    return todo


def record_result(
    summary: Summary,
    display: Display,
    cell: ResolvedRun,
    results: Path,
    fetch: Callable[[], RunResult],
    lost: str,
) -> None:
    """Record a finished cell. If `fetch` raises, its worker was lost (killed, out of memory,
    retries exhausted): the cell is recorded as failed, in its folder too."""
    try:
        result = fetch()
    except Exception as error:
        reason = f"{lost}: {type(error).__name__}: {error}"
        result = RunResult(cell.folder(results), "failed", 0, reason)
        RunFolder(result.folder).mark_failed(reason, "", 0)
    summary.results.append((cell, result))
    display.finished(cell.folder_name, result.status, result.reason)


def show_progress(display: Display, name: str, message: Mapping[str, Any]) -> None:
    """Pass a run's progress message (sent from wherever it runs) to the display."""
    if message.get("event") in ("started", "resumed"):
        display.started(name, resumed=message["event"] == "resumed")
    else:
        display.update(name, message)


def launch(
    cells: Sequence[ResolvedRun],
    results: Path,
    workers: int | None = None,
    options: RunOptions | None = None,
    display: Display | None = None,
) -> Summary:
    """Run every cell not done yet; return what happened to each."""
    workers = max(1, min(workers or default_workers(), max(len(cells), 1)))
    display = display or Display(len(cells))
    options = options or RunOptions()
    summary = Summary()
    todo = skip_finished(cells, results, summary, display)
    store = ArtifactStore(options.artifacts)
    display.expect(planned_work(todo, results, store, workers), workers)
    options = dataclasses.replace(options, build_artifacts=False)  # built here, before the cells
    with display:
        build_artifacts(todo, store, display, workers)
        if workers == 1:
            _launch_here(todo, results, options, display, summary)
        else:
            _launch_pool(todo, results, workers, options, display, summary)
    return summary


def _launch_here(
    cells: Sequence[ResolvedRun],
    results: Path,
    options: RunOptions,
    display: Display,
    summary: Summary,
) -> None:
    torch.set_num_threads(TORCH_THREADS)
    with _StopSignal(display.stopping) as stop:
        for cell in cells:
            if stop.requested:
                summary.interrupted = True
                break
            name = cell.folder_name
            display.started(name, resumed=RunFolder(cell.folder(results)).checkpoint.exists())
            result = run_cell(
                cell,
                cell.folder(results),
                progress=functools.partial(display.update, name),
                should_stop=lambda: stop.requested,
                options=options,
            )
            summary.results.append((cell, result))
            display.finished(name, result.status, result.reason)
        summary.interrupted = summary.interrupted or stop.requested


# -- the pool ------------------------------------------------------------------------------------

_worker_queue: Any = None
_worker_stop: Any = None


def _init_worker(progress_queue: Any, stop_event: Any, threads: int) -> None:
    global _worker_queue, _worker_stop
    _worker_queue, _worker_stop = progress_queue, stop_event
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; runs stop at safe points
    torch.set_num_threads(threads)


def _run_in_worker(resolved: ResolvedRun, folder: str, name: str, options: RunOptions) -> RunResult:
    if _worker_stop.is_set():
        return RunResult(Path(folder), "interrupted")
    resumed = RunFolder(Path(folder)).checkpoint.exists()
    _worker_queue.put((name, {"event": "resumed" if resumed else "started"}))
    return run_cell(
        resolved,
        Path(folder),
        progress=lambda msg: _worker_queue.put((name, dict(msg))),
        should_stop=_worker_stop.is_set,
        options=options,
    )


def _launch_pool(
    cells: Sequence[ResolvedRun],
    results: Path,
    workers: int,
    options: RunOptions,
    display: Display,
    summary: Summary,
) -> None:
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue()
    stop_event = context.Event()
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(progress_queue, stop_event, TORCH_THREADS),
    )

    def request_stop() -> None:
        stop_event.set()
        display.stopping()

    pending: dict[Future[RunResult], ResolvedRun] = {}
    try:
        with _StopSignal(request_stop) as stop:
            for cell in cells:
                future = pool.submit(
                    _run_in_worker,
                    cell,
                    str(cell.folder(results)),
                    cell.folder_name,
                    options,
                )
                pending[future] = cell
            while pending:
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress_queue, display)
                for future in done:
                    record_result(
                        summary,
                        display,
                        pending.pop(future),
                        results,
                        future.result,
                        "worker process lost",
                    )
            summary.interrupted = stop.requested
    except KeyboardInterrupt:
        summary.interrupted = True
        for process in list(getattr(pool, "_processes", {}).values()):
            process.kill()  # second Ctrl-C: no waiting; the last checkpoints remain
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        _drain(progress_queue, display)


def _drain(progress_queue: Any, display: Display) -> None:
    deadline = time.monotonic() + 0.1
    while time.monotonic() < deadline:
        try:
            name, message = progress_queue.get_nowait()
        except queue.Empty:
            return
        show_progress(display, name, message)
