"""The local launcher: a spawn-context process pool, one run per worker, with a live display.

First it builds the missing datasets and skill models the cells need, each once, independent
chains in parallel over the workers (`benchmark.launchers.builds`); then the runs start, and each
only loads the ones it needs.

Ctrl-C once: every running run checkpoints at its next episode start and stops; cells not started
yet are not started. Ctrl-C twice: the workers are killed at once (their last checkpoints remain).
Either way the next `benchmark run` of the suite resumes where this one left off.

With a time limit (`benchmark.launchers.time_limit`) a cell or a build starts only where it is
predicted to end inside the limit, the longest fitting cell first; at the limit the running cells
stop as at a Ctrl-C, and the launch ends normally.

With `workers=1` the runs go in this process (no pool), with the same stop behaviour.

With `builds_only` the launch ends after its build phase: the skill models a later launch (or
another machine, from the results folder) needs are trained, and no cell starts.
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

from benchmark.artifacts.plan import plan_artifacts
from benchmark.artifacts.skills import build_progress
from benchmark.artifacts.store import MANIFEST, ArtifactStore
from benchmark.cost import (
    PlannedCell,
    estimate_suite,
    format_duration,
    planned_work,
    schedule_makespan,
)
from benchmark.launchers.builds import build_artifacts
from benchmark.launchers.display import Display
from benchmark.launchers.time_limit import TimeLimit, next_cell, why_not_started
from benchmark.resolved import ResolvedRun
from benchmark.runner import RunOptions, RunResult, run_cell
from benchmark.store import RunFolder


@dataclass
class Summary:
    """What a launch did, cell by cell."""

    results: list[tuple[ResolvedRun, RunResult]] = field(default_factory=list)
    interrupted: bool = False
    """Stopped by a signal (Ctrl-C, SIGTERM)."""
    time_limit: TimeLimit | None = None
    limit_reached: bool = False
    """The running cells were stopped at the time limit."""
    not_started: list[tuple[ResolvedRun, str]] = field(default_factory=list)
    """Cells left for a later launch, never started, with why (the time limit, or a stop that
    came before their turn)."""
    seconds_left: float | None = None
    """Predicted wall seconds of the work left after this launch, on this machine."""
    builds_only: bool = False
    """The launch built artifacts and started no cell (`run --builds-only`)."""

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
    time_limit: TimeLimit | None = None,
    builds_only: bool = False,
) -> Summary:
    """Run every cell not done yet (with a time limit: what fits); return what happened.

    With `builds_only`, build the artifacts those cells need and start none of them."""
    workers = max(1, min(workers or default_workers(), max(len(cells), 1)))
    display = display or Display(len(cells))
    options = options or RunOptions()
    summary = Summary(time_limit=time_limit, builds_only=builds_only)
    todo = skip_finished(cells, results, summary, display)
    store = ArtifactStore(options.artifacts)
    if time_limit is None:
        work = planned_work(todo, results, store, workers)
    else:
        work, todo = _plan_within_limit(todo, results, store, workers, time_limit, summary)
    display.expect(work, workers, time_limit)
    options = dataclasses.replace(options, build_artifacts=False)  # built here, before the cells
    with display:
        deadline = None
        if time_limit is not None:  # as a wall-clock time: the build workers are processes
            deadline = time.time() + time_limit.left() - time_limit.reserve
        build_artifacts(todo, store, display, workers, results, deadline)
        if time_limit is not None:
            todo = _with_skill_models(todo, store, results, summary)
        if builds_only:
            summary.not_started += [(cell, BUILDS_ONLY) for cell in todo]
            todo = []
        queue = _CellQueue(todo, work, time_limit)
        if workers == 1:
            _launch_here(queue, results, options, display, summary)
        else:
            _launch_pool(queue, results, workers, options, display, summary)
    if time_limit is not None:
        _record_left_over(queue, summary, workers)
    return summary


def _with_skill_models(
    todo: Sequence[ResolvedRun], store: ArtifactStore, results: Path, summary: Summary
) -> list[ResolvedRun]:
    """The cells whose skill model (if they need one) is built; the others, whose model's
    training was stopped at the time limit or failed, go to the summary."""
    models = plan_artifacts(todo, store).skill_models
    ready = []
    for cell in todo:
        model = models.get(cell.folder_name)
        if model is None or (model.path / MANIFEST).exists():
            ready.append(cell)
            continue
        progress = build_progress(results, model.hash)
        why = (
            f"its skill model {model.hash} is not finished: its training goes on in the next "
            f"launch, from {progress}"
            if progress.exists()
            else f"its skill model {model.hash} was not built (see the build lines above)"
        )
        summary.not_started.append((cell, why))
    return ready


def _plan_within_limit(
    todo: Sequence[ResolvedRun],
    results: Path,
    store: ArtifactStore,
    workers: int,
    limit: TimeLimit,
    summary: Summary,
) -> tuple[list[PlannedCell], list[ResolvedRun]]:
    """The cells' predictions (probing what is not known yet: a limit needs them) and the cells
    whose missing artifacts can be built inside the limit; the others go to the summary.

    Returns:
        The planned cells and the cells to run, both in suite order.
    """
    estimate = estimate_suite(todo, results, store, workers)
    share = estimate.core_share(idle=True)
    seconds = {
        c.cell.folder_name: None if c.seconds is None else c.seconds / share for c in estimate.cells
    }
    # A skill model's training stops at the limit and goes on in the next launch, anywhere; a
    # dataset's collection keeps its chunks on this disk only, so one that does not fit starts
    # only with --fill, and the cells whose dataset does not fit wait for a longer limit.
    datasets = {
        b.build.path: b.seconds if b.seconds is not None else float("inf")
        for b in estimate.builds
        if b.build.kind == "datasets" and not b.build.exists
    }
    collected: list[float] = []
    skipped: dict[Path, float] = {}
    for dataset, dataset_seconds in sorted(datasets.items(), key=lambda item: item[1]):
        if limit.fill or limit.fits_makespan([*collected, dataset_seconds], workers):
            collected.append(dataset_seconds)
        else:
            skipped[dataset] = dataset_seconds
    models = plan_artifacts(todo, store).skill_models
    runnable = []
    for cell in todo:
        model = models.get(cell.folder_name)
        if model is not None and model.dataset.path in skipped:
            need = limit.needed(skipped[model.dataset.path])
            summary.not_started.append(
                (
                    cell,
                    f"its dataset {model.dataset.hash} is not collected and its collection "
                    f"needs a --time-limit of at least ~{format_duration(need)}",
                )
            )
        else:
            runnable.append(cell)
    unbuilt = [b.seconds or 0.0 for b in estimate.builds if not b.build.exists]
    summary.seconds_left = sum(unbuilt) / workers
    return [
        PlannedCell(c.folder_name, c.budget, seconds.get(c.folder_name)) for c in runnable
    ], runnable


def _record_left_over(queue: _CellQueue, summary: Summary, workers: int) -> None:
    """After a time-limited launch: why each cell left in the queue was not started, and the
    predicted time of all the work left (stopped cells counted whole: elsewhere they restart)."""
    assert summary.time_limit is not None
    for planned in queue.queued():
        summary.not_started.append(
            (queue.cells[planned.name], why_not_started(planned, summary.time_limit))
        )
    unfinished = {r.folder.name for _, r in summary.results if r.status in ("interrupted",)}
    unfinished |= {
        c.folder_name
        for c, why in summary.not_started
        if why in (NOT_STARTED_AFTER_STOP, BUILDS_ONLY)
    }
    left = [p.seconds or 0.0 for p in queue.planned.values() if p.name in unfinished]
    left += [p.seconds or 0.0 for p in queue.queued()]
    summary.seconds_left = (summary.seconds_left or 0.0) + schedule_makespan(
        sorted(left, reverse=True), workers
    )


class _CellQueue:
    """The cells a launch has not started yet; `take` hands out the next one to start."""

    def __init__(
        self, cells: Sequence[ResolvedRun], work: Sequence[PlannedCell], limit: TimeLimit | None
    ) -> None:
        self.cells = {cell.folder_name: cell for cell in cells}
        self.planned = {p.name: p for p in work}
        self._order = [cell.folder_name for cell in cells]
        self.limit = limit

    def queued(self) -> list[PlannedCell]:
        return [self.planned.get(n, PlannedCell(n, self.cells[n].budget)) for n in self._order]

    def take(self, slowdown: float = 1.0) -> ResolvedRun | None:
        """The next cell to start (see `time_limit.next_cell`), or None: none (fits)."""
        chosen = next_cell(self.queued(), self.limit, slowdown)
        if chosen is None:
            return None
        self._order.remove(chosen.name)
        return self.cells[chosen.name]

    def drop_all(self) -> None:
        """Start nothing more (a stop was requested)."""
        self._order.clear()


def _launch_here(
    queue: _CellQueue,
    results: Path,
    options: RunOptions,
    display: Display,
    summary: Summary,
) -> None:
    torch.set_num_threads(TORCH_THREADS)
    limit = queue.limit

    def should_stop() -> bool:
        if limit is not None and limit.stop_due() and not summary.limit_reached:
            summary.limit_reached = True
            display.stopping("the time limit is near")
        return stop.requested or summary.limit_reached

    with _StopSignal(display.stopping) as stop:
        while not should_stop():
            cell = queue.take(display.slowdown())
            if cell is None:
                break
            name = cell.folder_name
            display.started(name, resumed=RunFolder(cell.folder(results)).checkpoint.exists())
            result = run_cell(
                cell,
                cell.folder(results),
                progress=functools.partial(display.update, name),
                should_stop=should_stop,
                options=options,
            )
            summary.results.append((cell, result))
            display.finished(name, result.status, result.reason)
        summary.interrupted = stop.requested
        if stop.requested:
            _not_started_after_stop(queue, summary)


NOT_STARTED_AFTER_STOP = "the launch was stopped before its turn"
BUILDS_ONLY = "--builds-only: the launch builds artifacts and starts no cell"


def _not_started_after_stop(queue: _CellQueue, summary: Summary) -> None:
    """After Ctrl-C: the cells not started are recorded as not started (they start next time),
    not as interrupted: nothing of theirs ran."""
    for planned in queue.queued():
        summary.not_started.append((queue.cells[planned.name], NOT_STARTED_AFTER_STOP))
    queue.drop_all()


# -- the pool ------------------------------------------------------------------------------------

_worker_queue: Any = None
_worker_stop: Any = None


def _init_worker(progress_queue: Any, stop_event: Any, threads: int) -> None:
    global _worker_queue, _worker_stop
    _worker_queue, _worker_stop = progress_queue, stop_event
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; runs stop at safe points
    torch.set_num_threads(threads)


def _run_in_worker(resolved: ResolvedRun, folder: str, name: str, options: RunOptions) -> RunResult:
    if _worker_stop.is_set():  # stopped before it began: nothing of it ran
        return RunResult(Path(folder), "interrupted", 0, NOT_STARTED_AFTER_STOP)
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
    queue: _CellQueue,
    results: Path,
    workers: int,
    options: RunOptions,
    display: Display,
    summary: Summary,
) -> None:
    """Run the queue's cells over a process pool, starting one whenever a worker is free (and,
    with a time limit, only one that fits in the time left)."""
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue()
    stop_event = context.Event()
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(progress_queue, stop_event, TORCH_THREADS),
    )

    def request_stop(reason: str = "") -> None:
        stop_event.set()
        display.stopping(reason)

    pending: dict[Future[RunResult], ResolvedRun] = {}
    try:
        with _StopSignal(request_stop) as stop:
            while True:
                limit = queue.limit
                if limit is not None and limit.stop_due() and not stop_event.is_set():
                    summary.limit_reached = True
                    request_stop("the time limit is near")
                while len(pending) < workers and not stop_event.is_set():
                    cell = queue.take(display.slowdown())
                    if cell is None:
                        break
                    future = pool.submit(
                        _run_in_worker, cell, str(cell.folder(results)), cell.folder_name, options
                    )
                    pending[future] = cell
                if not pending:
                    break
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
            if stop.requested:
                _not_started_after_stop(queue, summary)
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
