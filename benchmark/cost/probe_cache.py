"""The probe cache: what determines each probe's result (its key), the cached results in the
artifact store, and running the missing probes into it.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from benchmark.artifacts.store import MANIFEST, ArtifactStore
from benchmark.cost.code_version import (
    LIBRARIES,
    TASKS_PACKAGE,
    code_version,
    top_level_package,
)
from benchmark.cost.probes import (
    DATASET_PROBE_EPISODES,
    ENV_ALONE_STEPS,
    probe_algorithm,
    probe_dataset,
    probe_env,
    probe_skill_training,
    process_start_seconds,
)
from benchmark.cost.rates import host_name
from benchmark.files import content_hash, read_json
from benchmark.resolved import ResolvedRun

PROBE_VERSION = "1"
"""Part of every probe's cache key: bump it when a probe measures differently."""
COST_KIND = "cost"
"""The artifact-store folder of the cached probe results."""
RATES_FILE = "rates.json"
PARALLEL_PROBES_FROM = 4
"""With more workers than one, probes run in that many processes once there are this many."""

Report = Callable[[str], None]
ProbeOutcome = dict[str, Any] | str
"""A probe's result, or the message of the error it failed with."""


def algorithm_key(resolved: ResolvedRun, env_shape: Mapping[str, Any]) -> dict[str, Any]:
    """What determines an algorithm probe's result (its cache key): not the task itself, only
    what the algorithm sees of it.

    Args:
        resolved: the cell's resolved run.
        env_shape: `env_shape(task)` of its task.

    Returns:
        The key: algorithm, its config, device, the task's spaces and horizon, the probe's
        settings, the host, the code (the algorithm's package and the task's).
    """
    from algorithms.registry import get_algorithm

    entry = get_algorithm(resolved.algorithm)
    hint = entry.cost_hint
    return {
        "kind": "algorithm-cost",
        "version": PROBE_VERSION,
        "algorithm": resolved.algorithm,
        "algorithm_config": resolved.algorithm_config,
        "device": resolved.device,
        "env": dict(env_shape),
        "probe": {"overrides": dict(hint.probe_overrides), "steps": hint.probe_steps},
        "host": host_name(),
        "torch_threads": 1,
        "code": code_version(top_level_package(entry.module), _task_package(resolved.task)),
    }


def _package_of(function: Any) -> str:
    """The package whose code a task's or a family's callable runs: the tasks' package for the
    built-ins, the top-level package of a plugin's module."""
    module = getattr(getattr(function, "func", function), "__module__", None) or ""
    package = top_level_package(module)
    # A library's own function (e.g. `gymnasium.make`) is covered by its version.
    return TASKS_PACKAGE if package in ("", "benchmark", *LIBRARIES) else package


def _task_package(task_name: str) -> str:
    from benchmark.tasks import get_task

    return _package_of(get_task(task_name).make_env)


@functools.cache
def _task_shape(task_name: str) -> tuple[tuple[int, ...], tuple[int, ...], int]:
    from benchmark.tasks import get_task

    task = get_task(task_name)
    env = task.make_env()
    observation, action = env.observation_space.shape or (), env.action_space.shape or ()
    env.close()
    return tuple(observation), tuple(action), task.horizon


def env_shape(task_name: str) -> dict[str, Any]:
    """What an algorithm sees of a task: its observation and action shapes and its horizon (the
    env is built once per process)."""
    observation, action, horizon = _task_shape(task_name)
    return {"observation": list(observation), "action": list(action), "horizon": horizon}


def env_rate_key(task_name: str) -> dict[str, Any]:
    """The cache key of a task's env-alone probe."""
    from benchmark.tasks import get_task

    return {
        "kind": "env-rate",
        "version": PROBE_VERSION,
        "task": task_name,
        "task_version": get_task(task_name).version,
        "steps": ENV_ALONE_STEPS,
        "host": host_name(),
        "code": code_version(_task_package(task_name)),
    }


def dataset_rate_key(family: str) -> dict[str, Any]:
    """The cache key of a family's collection probe."""
    from benchmark.artifacts.datasets import dataset_key
    from benchmark.datasets.families import get_data_family

    return {
        "kind": "dataset-rate",
        "version": PROBE_VERSION,
        "collector": dataset_key(family, DATASET_PROBE_EPISODES, 0),
        "host": host_name(),
        "code": code_version(_package_of(get_data_family(family).collect), "benchmark.datasets"),
    }


def skill_rate_key(config: Any, obs_dim: int, act_dim: int) -> dict[str, Any]:
    """The cache key of a skill-training probe (the data fields of the config do not matter)."""
    fields = config.model_dump(mode="json")
    for name in ("dataset_episodes", "dataset_seed", "epochs", "seed"):
        fields.pop(name, None)
    return {
        "kind": "skill-rate",
        "version": PROBE_VERSION,
        "config": fields,
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "host": host_name(),
        "torch_threads": 1,
        # The skill model's code and its training loop (`benchmark.artifacts.skill_training`).
        "code": code_version("algorithms", "benchmark.artifacts"),
    }


def process_start_key() -> dict[str, Any]:
    """The cache key of the process-start probe."""
    return {
        "kind": "process-start",
        "version": PROBE_VERSION,
        "python": sys.executable,
        "host": host_name(),
    }


def cached(store: ArtifactStore, key: Mapping[str, Any]) -> dict[str, Any] | None:
    """A probe's cached result, or None if it was never measured here."""
    folder = store.path(COST_KIND, key)
    if not (folder / MANIFEST).exists():
        return None
    try:
        value: dict[str, Any] = read_json(folder / RATES_FILE)
    except (OSError, ValueError):
        return None
    return value


def measure_cached(
    store: ArtifactStore, key: Mapping[str, Any], measure: Callable[[], Any]
) -> dict[str, Any]:
    """A probe's result from the cache, measuring (and caching) it if missing.

    Args:
        store: the artifact store that holds the cache.
        key: what determines the result.
        measure: runs the probe; returns a dataclass or a float.

    Returns:
        The result as a dict (a float comes back as {"seconds": value}).
    """

    def build(folder: Path) -> None:
        value = measure()
        payload = asdict(value) if hasattr(value, "__dataclass_fields__") else {"seconds": value}
        (folder / RATES_FILE).write_text(json.dumps(payload, sort_keys=True) + "\n")

    folder = store.get_or_build(COST_KIND, key, build)
    result: dict[str, Any] = read_json(folder / RATES_FILE)
    return result


@dataclass(frozen=True)
class ProbeJob:
    """One probe to run (in this process or in a pool worker)."""

    kind: str
    """'algorithm', 'env', 'dataset', 'skills' or 'process-start'."""
    key: dict[str, Any]
    args: tuple[Any, ...]
    label: str
    optional: bool = False
    """Skipped once the probe budget is spent (the estimate then borrows a sibling's rates)."""


def run_probe_job(job: ProbeJob, store_root: str) -> dict[str, Any]:
    """Run one probe into the cache and return its result (what pool workers call).

    Args:
        job: the probe.
        store_root: the artifact store's root folder.

    Returns:
        The probe's result as a dict.
    """
    measures: dict[str, Callable[..., Any]] = {
        "algorithm": probe_algorithm,
        "env": probe_env,
        "dataset": probe_dataset,
        "skills": probe_skill_training,
        "process-start": process_start_seconds,
    }
    return measure_cached(ArtifactStore(store_root), job.key, lambda: measures[job.kind](*job.args))


def _init_probe_worker() -> None:
    import torch

    torch.set_num_threads(1)


def run_probes(
    jobs: Sequence[ProbeJob],
    store: ArtifactStore,
    workers: int,
    report: Report | None = None,
    optional_after_s: float | None = None,
) -> tuple[dict[str, ProbeOutcome], float]:
    """Run the probes, `workers` at a time once there are `PARALLEL_PROBES_FROM` of them (each on
    one core, as the runs will be).

    Args:
        jobs: the probes, the required ones first; their results go into the cache.
        store: the artifact store.
        workers: processes to use.
        report: called with a line per probe (progress).
        optional_after_s: optional jobs (`ProbeJob.optional`) not started this many seconds
            after the start are skipped (None: none is).

    Returns:
        (result or error message by the hash of each job's key, for the jobs that ran; the
        seconds probing took).
    """
    started = time.perf_counter()

    def too_late(job: ProbeJob) -> bool:
        return (
            job.optional
            and optional_after_s is not None
            and time.perf_counter() - started > optional_after_s
        )

    root = str(store.root)
    if workers > 1 and len(jobs) >= PARALLEL_PROBES_FROM:
        results = _probe_in_pool(jobs, root, workers, too_late, report)
    else:
        results = _probe_here(jobs, root, too_late, report)
    return results, time.perf_counter() - started


def _probe_in_pool(
    jobs: Sequence[ProbeJob],
    root: str,
    workers: int,
    too_late: Callable[[ProbeJob], bool],
    report: Report | None,
) -> dict[str, ProbeOutcome]:
    """Run the probes in a pool of spawned processes, on one torch thread each.

    Args:
        jobs: the probes, in the order they are handed out.
        root: the artifact store's root folder.
        workers: at most this many processes.
        too_late: whether a job not started yet is skipped.
        report: called with a line per finished probe.

    Returns:
        The outcome of each job that ran, by the hash of its key.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    results: dict[str, ProbeOutcome] = {}
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=context, initializer=_init_probe_worker
    ) as pool:
        futures = {pool.submit(run_probe_job, job, root): job for job in jobs}
        for future, job in futures.items():
            if too_late(job) and future.cancel():
                continue
            results[content_hash(job.key)] = _outcome(future.result)
            if report:
                report(f"probed {job.label}")
    return results


def _probe_here(
    jobs: Sequence[ProbeJob],
    root: str,
    too_late: Callable[[ProbeJob], bool],
    report: Report | None,
) -> dict[str, ProbeOutcome]:
    """Run the probes one after the other in this process.

    Args:
        jobs: the probes, in order.
        root: the artifact store's root folder.
        too_late: whether a job not started yet is skipped.
        report: called with a line before each probe.

    Returns:
        The outcome of each job that ran, by the hash of its key.
    """
    results: dict[str, ProbeOutcome] = {}
    for job in jobs:
        if too_late(job):
            continue
        if report:
            report(f"probing {job.label}")
        results[content_hash(job.key)] = _outcome(functools.partial(run_probe_job, job, root))
    return results


def _outcome(get: Callable[[], dict[str, Any]]) -> ProbeOutcome:
    """A probe's result, or its error as a message: a failed probe leaves its cells unestimated
    (with the reason), it does not stop the estimate."""
    try:
        return get()
    except Exception as error:
        return f"{type(error).__name__}: {error}"
