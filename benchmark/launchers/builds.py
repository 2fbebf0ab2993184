"""A launch's build phase: the missing datasets and skill models its cells need, before any cell.

The missing artifacts (`benchmark.artifacts.plan`) form chains: a dataset, then the skill models
trained on it (a chain whose dataset exists holds only models). Chains are independent, so with
more than one worker they are built in parallel, one chain per worker process, as the cost model
schedules them (`benchmark.cost.SuiteEstimate.build_wall_seconds`); within a chain they go in
order, and a lone chain's dataset is collected by all the workers. Every build runs on one torch
thread, as the runs do (the thread count shapes the floats),
so an artifact's bytes do not depend on the number of workers. A failed build is shown and the
launch goes on: the cells needing it fail at their start, saying that it is missing.

Before any build, the skill models the store lacks and the results folder carries
(`benchmark.artifacts.carried`) are imported from it: a results folder from a git clone resumes its
suite with a fresh store, training and collecting nothing. A corrupt copy is shown as failed and
not used (the cells needing it fail at their start, naming it).
"""

from __future__ import annotations

import functools
import multiprocessing
import queue
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from algorithms.skills.training import TrainingInterrupted
from benchmark.artifacts.carried import carried_copy, import_carried
from benchmark.artifacts.plan import (
    ArtifactPlan,
    PlannedArtifact,
    PlannedDataset,
    PlannedSkillModel,
    build_artifact,
    plan_artifacts,
)
from benchmark.artifacts.store import ArtifactStore, CorruptArtifact
from benchmark.cost import counted, format_duration, one_torch_thread
from benchmark.datasets.collection import CollectionStopped
from benchmark.launchers.display import Display
from benchmark.resolved import ResolvedRun

Report = Callable[[str, str, str], None]
"""Receives a build event: ("started", name, what), ("progress", name, how far) or
("built" | "failed" | "stopped", name, detail)."""

BUILD_PROGRESS_PERIOD_S = 60.0
"""Seconds between a build's progress events (a dataset takes minutes to an hour, a model too)."""


class ProgressReport:
    """Turns a build's (done, in all) calls into a "progress" event at most every `period`
    seconds: '1,250 of 10,000 episodes, ~36 min left', the time left at this session's rate
    (what a resumed build did before is not counted in it)."""

    def __init__(self, report: Report, name: str, unit: str, period: float) -> None:
        self.report, self.name, self.unit, self.period = report, name, unit, period
        self.first: tuple[float, int] | None = None
        """(when, done) at the first call: the rate is measured from there."""
        self.last_shown = time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if self.first is None:
            self.first = (now, done)
        if now - self.last_shown < self.period or done >= total:
            return
        self.last_shown = now
        text = f"{done:,} of {total:,} {self.unit}"
        since, done_then = self.first
        if done > done_then and now > since:
            left = (total - done) * (now - since) / (done - done_then)
            text += f", ~{format_duration(left)} left"
        self.report("progress", self.name, text)


def artifact_chains(missing: Sequence[PlannedArtifact]) -> list[list[PlannedArtifact]]:
    """The missing artifacts grouped by dataset, in build order.

    Args:
        missing: the plan's missing artifacts (each dataset before the models trained on it).

    Returns:
        One list per dataset: the dataset if missing, then its missing skill models.
    """
    chains: dict[Path, list[PlannedArtifact]] = {}
    for artifact in missing:
        root = artifact.path if isinstance(artifact, PlannedDataset) else artifact.dataset.path
        chains.setdefault(root, []).append(artifact)
    return list(chains.values())


def build_chain(
    chain: Sequence[PlannedArtifact],
    store_root: str,
    users: Mapping[Path, int],
    report: Report,
    collectors: int = 1,
    results: Path | None = None,
    deadline: float | None = None,
) -> None:
    """Build one chain's artifacts in order, reporting each and its progress; a skill model
    whose dataset failed fails too.

    Args:
        chain: a dataset and the skill models on it (`artifact_chains`).
        store_root: the artifact store's folder.
        users: per artifact folder, how many cells need it (for the report).
        report: receives each build's start and end.
        collectors: processes the chain's dataset collection may use.
        results: the launch's results folder (skill models keep their training state there
            and are carried there when built).
        deadline: wall-clock time (`time.time()`) by which a skill model's training stops at
            its last whole epoch, its state kept, and a dataset's collection at its last whole
            chunk, its chunks kept in the store (None: no limit).
    """
    store = ArtifactStore(store_root)
    failed: dict[Path, str] = {}
    """The artifacts not built, each with its event: "stopped" (at the time limit) or "failed"."""
    for artifact in chain:
        name = f"{artifact.kind}/{artifact.hash}"
        if isinstance(artifact, PlannedSkillModel) and artifact.dataset.path in failed:
            event = failed[artifact.path] = failed[artifact.dataset.path]
            report(event, name, f"not started: its dataset {artifact.dataset.hash} is not built")
            continue
        report("started", name, f"{artifact.what} (for {counted(users[artifact.path], 'cell')})")
        started = time.monotonic()
        unit = "episodes" if isinstance(artifact, PlannedDataset) else "epochs"
        progress = ProgressReport(report, name, unit, BUILD_PROGRESS_PERIOD_S)
        try:
            with one_torch_thread():
                build_artifact(
                    artifact,
                    store,
                    collectors,
                    results=results,
                    should_stop=_by(deadline),
                    on_progress=progress,
                )
        except TrainingInterrupted as stopped:
            failed[artifact.path] = "stopped"
            kept = f"; its state is kept in {results}" if results is not None else ""
            report("stopped", name, f"at the time limit: {stopped}{kept}")
        except CollectionStopped as stopped:
            failed[artifact.path] = "stopped"
            report("stopped", name, f"at the time limit: {stopped} (on this disk only)")
        except Exception as error:
            failed[artifact.path] = "failed"
            report("failed", name, f"{type(error).__name__}: {error}")
        else:
            report("built", name, f"in {time.monotonic() - started:.1f} s")


def _by(deadline: float | None) -> Callable[[float], bool] | None:
    """A training's stop rule for a deadline: stop unless one more epoch as long as the last
    ends before it."""
    if deadline is None:
        return None
    return lambda epoch_seconds: time.time() + epoch_seconds > deadline


def show_build(display: Display, event: str, name: str, detail: str) -> None:
    """Pass a build event to the display."""
    if event == "started":
        display.build_started(name, detail)
    elif event == "progress":
        display.build_progress(name, detail)
    else:
        display.build_finished(name, event, detail)


def build_artifacts(
    cells: Sequence[ResolvedRun],
    store: ArtifactStore,
    display: Display,
    workers: int = 1,
    results: Path | None = None,
    deadline: float | None = None,
) -> None:
    """Build the missing artifacts the cells need, each once, before any cell starts; first
    import the skill models the results folder carries and the store lacks.

    Args:
        cells: the cells the launch runs.
        store: the artifact store.
        display: shows each import and build.
        workers: processes to build independent chains in (1: in this process).
        results: the results folder the cells run into (None: import nothing); skill models
            keep their training state there and are carried there once built.
        deadline: wall-clock time (`time.time()`) at which skill-model training stops at its
            last whole epoch, its state kept in `results` (None: no limit).
    """
    plan = plan_artifacts(cells, store)
    if results is not None:
        import_carried_models(plan, store, results, display)
    chains = artifact_chains(plan.missing(results))
    users = {path: len(names) for path, names in plan.users.items()}
    if workers <= 1 or len(chains) <= 1:
        show = functools.partial(show_build, display)
        for chain in chains:  # at most one chain when there are workers to spare
            build_chain(chain, str(store.root), users, show, max(1, workers), results, deadline)
        return
    pool_workers = min(workers, len(chains))
    _build_in_pool(chains, str(store.root), users, pool_workers, display, results, deadline)


def import_carried_models(
    plan: ArtifactPlan, store: ArtifactStore, results: Path, display: Display
) -> None:
    """Import the planned skill models the store lacks from the results folder's copies,
    showing each; a corrupt copy is shown as failed and left alone.

    Args:
        plan: the launch's artifact plan.
        store: the artifact store.
        results: the results folder.
        display: shows each import.
    """
    for model in plan.importable(results):
        name = f"{model.kind}/{model.hash}"
        try:
            import_carried(store, model.path, results)
        except CorruptArtifact as error:
            display.build_finished(name, "failed", f"not imported: {error}")
        else:
            display.build_finished(name, "imported", f"from {carried_copy(results, model.hash)}")


def import_from_folders(
    cells: Sequence[ResolvedRun], store: ArtifactStore, folders: Sequence[Path], display: Display
) -> None:
    """Import the skill models the cells need and the store lacks from other results folders
    that carry them (`run --skills-from`): another suite's trained models, reused without
    collecting or training; a corrupt copy is shown as failed and not used.

    Args:
        cells: the cells the launch runs.
        store: the artifact store.
        folders: results folders, searched in order (the first copy of a model is taken).
        display: shows each import.
    """
    plan = plan_artifacts(cells, store)
    for folder in folders:
        import_carried_models(plan, store, folder, display)


_events: Any = None


def _init_build_worker(events: Any) -> None:
    global _events
    _events = events


def _build_chain_in_worker(
    chain: Sequence[PlannedArtifact],
    store_root: str,
    users: Mapping[Path, int],
    results: Path | None,
    deadline: float | None,
) -> None:
    def report(*event: str) -> None:
        _events.put(event)

    build_chain(chain, store_root, users, report, 1, results, deadline)


def _build_in_pool(
    chains: Sequence[Sequence[PlannedArtifact]],
    store_root: str,
    users: Mapping[Path, int],
    workers: int,
    display: Display,
    results: Path | None = None,
    deadline: float | None = None,
) -> None:
    context = multiprocessing.get_context("spawn")
    events = context.Queue()
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_build_worker, initargs=(events,)
    ) as pool:
        pending = {
            pool.submit(_build_chain_in_worker, chain, store_root, users, results, deadline): chain
            for chain in chains
        }
        while pending:
            done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(events, display)
            for future in done:
                chain = pending.pop(future)
                if future.exception() is not None:  # the worker was lost, not a build failing
                    _drain(events, display)
                    name = f"{chain[-1].kind}/{chain[-1].hash}"
                    show_build(display, "failed", name, f"worker lost: {future.exception()}")
    _drain(events, display)


def _drain(events: Any, display: Display) -> None:
    while True:
        try:
            event = events.get(timeout=0.05)
        except queue.Empty:
            return
        show_build(display, *event)
