"""The Ray launcher (`benchmark run --launcher ray`): one remote task per run, past one machine.

It joins the cluster at `RAY_ADDRESS` when that is set, and otherwise starts a local one with a CPU
per core. Each run is a task needing one CPU; a task whose worker is lost is retried (up to
`MAX_RETRIES` times) and resumes from the run's last checkpoint, as any resumed run does, so the
results folder must be on a filesystem every node sees. The missing artifacts the runs need
(`benchmark.artifacts.plan`) are built first, on the driver (independent chains in parallel over its
cores, as the local launcher does, after importing the skill models the results folder carries),
into the artifact store, which must be on such a filesystem too: the runs only load them (and copy
them into the results folder, `benchmark.artifacts.carried`). Ctrl-C behaves as with the local
launcher: once asks every run to checkpoint at its next episode start and stop, twice cancels at
once.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import ArtifactStore
from benchmark.cost import planned_work
from benchmark.launchers.builds import build_artifacts
from benchmark.launchers.display import Display
from benchmark.launchers.local import (
    TORCH_THREADS,
    Summary,
    _StopSignal,
    default_workers,
    record_result,
    show_progress,
    skip_finished,
)
from benchmark.resolved import ResolvedRun
from benchmark.runner import RunOptions, RunResult, run_cell

MAX_RETRIES = 3


def _remote_run(
    resolved: ResolvedRun,
    folder: str,
    name: str,
    options: RunOptions,
    progress: Any,
    stop: Any,
) -> RunResult:
    """Runs on a Ray worker."""
    import ray
    import torch

    torch.set_num_threads(TORCH_THREADS)
    if ray.get(stop.is_set.remote()):
        return RunResult(Path(folder), "interrupted")
    from benchmark.store import RunFolder

    resumed = RunFolder(Path(folder)).checkpoint.exists()
    progress.put_nowait((name, {"event": "resumed" if resumed else "started"}))
    return run_cell(
        resolved,
        Path(folder),
        progress=lambda msg: progress.put_nowait((name, dict(msg))),
        should_stop=lambda: bool(ray.get(stop.is_set.remote())),
        options=options,
    )


def _collect(
    pending: dict[Any, ResolvedRun],
    progress: Any,
    display: Display,
    summary: Summary,
    results: Path,
) -> None:
    """Show the runs' progress and record each result as its task ends, until none is left."""
    import ray
    from ray.util.queue import Empty

    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
        while True:
            try:
                name, message = progress.get_nowait()
            except Empty:
                break
            show_progress(display, name, message)
        for ref in ready:

            def fetch(ref: Any = ref) -> RunResult:
                result: RunResult = ray.get(ref)
                return result

            record_result(summary, display, pending.pop(ref), results, fetch, "ray task lost")


class _StopFlag:
    """A tiny actor every run asks at each episode start whether to stop."""

    def __init__(self) -> None:
        self.flag = False

    def set(self) -> None:
        self.flag = True

    def is_set(self) -> bool:
        return self.flag


def launch_ray(
    cells: Sequence[ResolvedRun], results: Path, options: RunOptions, display: Display
) -> Summary:
    try:
        import ray
        from ray.util.queue import Queue
    except ImportError:
        raise RuntimeError("the Ray launcher needs ray: pip install -e '.[ray]'") from None

    summary = Summary()
    results = results.resolve()
    todo = skip_finished(cells, results, summary, display)
    if not todo:  # nothing to do: no cluster to start
        return summary
    started_here = not ray.is_initialized()
    if started_here:
        address = os.environ.get("RAY_ADDRESS")
        ray.init(
            address=address or None,
            num_cpus=None if address else default_workers(),
            include_dashboard=False,
            log_to_driver=False,
            # workers import this project from the same checkout (a shared filesystem on clusters)
            runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).resolve().parents[2])}},
        )
    cpus = int(ray.cluster_resources().get("CPU", default_workers()))
    store = ArtifactStore(options.artifacts)
    display.expect(planned_work(todo, results, store, cpus), cpus)
    options = dataclasses.replace(options, build_artifacts=False)  # built on the driver first
    progress = Queue()
    stop: Any = ray.remote(num_cpus=0)(_StopFlag).remote()

    def request_stop() -> None:
        stop.set.remote()
        display.stopping()

    remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_remote_run)
    pending: dict[Any, ResolvedRun] = {}
    try:
        with display:
            # on the driver, once, in parallel over its own cores; every node loads them
            build_artifacts(todo, store, display, default_workers(), results)
            with _StopSignal(request_stop) as signal_:
                for cell in todo:
                    ref = remote.remote(
                        cell,
                        str(cell.folder(results)),
                        cell.folder_name,
                        options,
                        progress,
                        stop,
                    )
                    pending[ref] = cell
                _collect(pending, progress, display, summary, results)
                summary.interrupted = signal_.requested
    except KeyboardInterrupt:
        summary.interrupted = True
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
    return summary
