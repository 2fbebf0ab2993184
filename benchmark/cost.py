"""The cost model of a suite: how long each cell and each artifact build takes on this machine.

    estimate = estimate_suite(cells, results, ArtifactStore("artifacts"), workers=2)
    print(describe(estimate))        # what `benchmark run --dry-run` prints

A cell's time is its setup, its training and its evaluations:

    setup_s + warm-up steps / warm-up rate + other steps / steady rate + eval steps / eval rate

The rates are env steps per CPU second of the probing process on one torch thread, i.e. per
second of one core of its own (so a probe on a busy machine measures what it would on an idle one),
from one of two sources:
- finished runs of this machine in the results folder (and its sibling suite folders) with the
  same resolved config but the seed: their measured wall time (done.json) is the cell's estimate
  (as measured, under the load of then);
- otherwise a short probe: the algorithm's own `train` on the task's env for
  `warmup_env_steps(probe config) + probe_steps` env steps (the registry's `CostHint`: config
  overrides that reach the steady state quickly), with an untrained stand-in skill model of the
  cell's `SkillConfig` where the algorithm needs skills (the same networks, so the same compute;
  no artifact is built). The probe also times one evaluation episode, the setup (envs, algorithm,
  provenance, TensorBoard writer) and the env alone with random actions.

Artifact builds: a dataset costs its episodes at the collection rate of a 20-episode probe of its
family; a skill model costs its iterations (epochs × epoch_cycles × training windows // batch,
as `algorithms.skills.training` counts them) at the rate of a few iterations of its config
on synthetic data, plus its per-epoch validation.

Probe results are cached in the artifact store (`<store>/cost/<hash>/rates.json`, keyed by
what was probed, the probe's settings, this host's name and the torch thread count), so a
second estimate is instant; nothing is written anywhere else.

Wall time for N workers: the builds first (each dataset with the skill models trained on it is
one chain; chains greedily over the workers), then the cells in suite order, each on the worker
that frees up first, plus the start of the worker processes; every job's core seconds divided by
the share of a core each worker gets: min(1, cores / N) on an idle machine, and at the present
load what N processes spinning together for a moment get (`measure_core_share`; the load average
is no guide: processes waiting on I/O count in it). The live display
of a launch uses the same model (`planned_work`, `remaining_seconds`), corrected by the rates it
measures.
"""

from __future__ import annotations

import contextlib
import functools
import heapq
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym

from benchmark.artifacts import MANIFEST, ArtifactStore, content_hash
from benchmark.resolved import ResolvedRun
from benchmark.store import RunFolder, read_eval_rows, read_json

PROBE_VERSION = "1"
"""Part of every probe's cache key: bump it when a probe measures differently."""
COST_KIND = "cost"
"""The artifact-store folder of the cached probe results."""
RATES_FILE = "rates.json"
ENV_ALONE_STEPS = 300
"""Env steps of random actions that time the env alone (beside the training probe)."""
DATASET_PROBE_EPISODES = 20
"""Scripted episodes that time a demonstration family's collection."""
SKILL_PROBE_BATCHES = 15
"""Minibatches per epoch (two epochs) that time a skill model's training."""
SKILL_PROBE_VALIDATION_SEGMENTS = 2048
"""Held-out segments that time a skill model's per-epoch validation."""
PROBE_BUDGET_S = 45.0
"""Seconds of probing after which variant configs are no longer probed (they borrow the rates of
their algorithm's first config); every algorithm's first config is always probed."""
PARALLEL_PROBES_FROM = 4
"""With more workers than one, probes run in that many processes once there are this many."""
NON_RESULT_KEYS = ("seed", "variant", "variant_overrides", "format")
"""Resolved-config entries that do not change a cell's cost (finished runs that differ only in
these tell the cost of a cell)."""

Report = Callable[[str], None]


# ---- rates ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class AlgorithmCost:
    """What a training probe measured: the algorithm's own core seconds per env step, the env's
    excluded, so that it holds for every task with the same spaces and horizon."""

    warmup_s_per_step: float
    """During the warm-up (before the steady state)."""
    steady_s_per_step: float
    """In the steady state (updates included)."""
    eval_s_per_step: float
    """Of the deterministic policy in an evaluation episode."""
    setup_s: float
    """Core seconds before the first env step: envs, algorithm, provenance, TensorBoard."""
    probed_task: str
    """The task the probe ran on."""
    probe_s: float
    """Wall seconds the probe took."""


@dataclass(frozen=True)
class TrainingRates:
    """A cell's rates: its algorithm's cost with its task's env, in env steps per core second."""

    warmup_steps_per_s: float
    steady_steps_per_s: float
    eval_steps_per_s: float
    env_steps_per_s: float
    """The env alone (uniform random actions)."""
    setup_s: float

    @classmethod
    def of(cls, cost: AlgorithmCost, env_steps_per_s: float) -> TrainingRates:
        """The rates of an algorithm's cost on an env of the given speed.

        Args:
            cost: the algorithm's probe.
            env_steps_per_s: the task's env alone, steps per core second.

        Returns:
            The combined rates.
        """
        env_s = 1.0 / env_steps_per_s
        return cls(
            1.0 / (cost.warmup_s_per_step + env_s),
            1.0 / (cost.steady_s_per_step + env_s),
            1.0 / (cost.eval_s_per_step + env_s),
            env_steps_per_s,
            cost.setup_s,
        )


@dataclass(frozen=True)
class DatasetRate:
    """What a collection probe measured for one demonstration family."""

    episodes_per_s: float
    kept_lengths: list[int]
    """Step counts of the probe's kept episodes (short ones are dropped, as in a real dataset)."""
    episodes: int
    """Episodes the probe ran."""
    probe_s: float


@dataclass(frozen=True)
class SkillTrainingRate:
    """What a skill-training probe measured for one `SkillConfig` and data dimensions."""

    iterations_per_s: float
    validation_segments_per_s: float
    probe_s: float


def host_name() -> str:
    """The machine the rates belong to (part of every cache key)."""
    return socket.gethostname()


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run a block on one torch thread, as every run of a launch does."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


# ---- probes --------------------------------------------------------------------------------
class EnvClock(gym.Wrapper[Any, Any, Any, Any]):
    """Adds up the core seconds its env spends in `step` and `reset`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.seconds = 0.0

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        start = time.process_time()
        try:
            return self.env.step(action)
        finally:
            self.seconds += time.process_time() - start

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        start = time.process_time()
        try:
            return self.env.reset(seed=seed, options=options)
        finally:
            self.seconds += time.process_time() - start


def probe_algorithm(resolved: ResolvedRun) -> AlgorithmCost:
    """Time a cell's algorithm with a short probe on its task (see the module docstring), the
    env's own time left out.

    Args:
        resolved: the cell's resolved run.

    Returns:
        The algorithm's core seconds per env step. Raises whatever the algorithm's construction
        or `train` raises.
    """
    from algorithms.registry import get_algorithm
    from benchmark.context import BudgetEnv, RunContext
    from benchmark.evaluation import evaluate
    from benchmark.runner import resolve_device
    from benchmark.seeding import flushed_denormals, preserved_rng, seed_everything
    from benchmark.tasks import get_task

    started = time.perf_counter()
    task = get_task(resolved.task)
    entry = get_algorithm(resolved.algorithm)
    config = entry.config_class.model_validate(resolved.algorithm_config)
    hint = entry.cost_hint
    probe_config = hint.probe_config(config)
    device = resolve_device(resolved.device)
    seed = resolved.seed
    warmup = int(hint.warmup_env_steps(probe_config))
    steps = warmup + hint.probe_steps
    with one_torch_thread(), preserved_rng(), flushed_denormals():  # as a run trains
        seed_everything(seed)
        setup_start = time.process_time()
        env, eval_env = EnvClock(task.make_env()), EnvClock(task.make_env())
        extra: dict[str, Any] = {}
        if entry.cls.needs_skills:
            extra["skills"] = stand_in_skill_model(config, env)
        obs_space, act_space = env.observation_space, env.action_space
        if not (isinstance(obs_space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)):
            raise TypeError(f"task {task.name!r} must have Box spaces")
        algo = entry.cls(probe_config, obs_space, act_space, seed, device, **extra)
        _time_harness_setup(seed, str(device))
        setup_s = time.process_time() - setup_start

        marks: dict[int, tuple[float, float]] = {}  # step -> (core seconds, of them the env's)
        budget_env = BudgetEnv(env, steps, seed)

        def mark(step: int) -> None:
            if step in (warmup, steps):
                marks[step] = (time.process_time(), env.seconds)

        budget_env.after_step = mark
        marks.setdefault(0, (time.process_time(), env.seconds))
        algo.train(RunContext(budget_env, seed, device))
        if steps not in marks:
            raise RuntimeError(f"the probe's train() returned after {budget_env.steps} steps")

        def own_seconds(first: int, last: int) -> float:
            (start, env_start), (end, env_end) = marks[first], marks[last]
            return max((end - start) - (env_end - env_start), 0.0)

        steady = own_seconds(warmup, steps) / hint.probe_steps
        warm = own_seconds(0, warmup) / warmup if warmup else steady

        eval_start = time.process_time()
        result = evaluate(algo.eval_policy(), eval_env, 1, seed)
        eval_own = max(time.process_time() - eval_start - eval_env.seconds, 0.0)
    return AlgorithmCost(
        warm,
        steady,
        eval_own / max(result["episode_length"], 1.0),
        setup_s,
        task.name,
        time.perf_counter() - started,
    )


def probe_env(task_name: str) -> float:
    """Time a task's env alone with uniform random actions (`ENV_ALONE_STEPS` steps).

    Args:
        task_name: a registered task.

    Returns:
        Env steps per core second.
    """
    from benchmark.tasks import get_task

    return env_alone_rate(get_task(task_name).make_env(), ENV_ALONE_STEPS, seed=0)


def stand_in_skill_model(config: Any, env: Any) -> Any:
    """An untrained `SkillModel` of the config's skill selection for the env's spaces (eval mode):
    it computes what the trained one would, at the same cost.

    Args:
        config: an algorithm config with a `skills: SkillSelection` field.
        env: the task's env (its Box spaces give the model's dimensions).

    Returns:
        The model.
    """
    from algorithms.skills.config import SkillSelection
    from algorithms.skills.model import SkillModel

    selection = getattr(config, "skills", None)
    if not isinstance(selection, SkillSelection):
        raise TypeError(
            f"{type(config).__name__} needs skills but has no `skills: SkillSelection` field"
        )
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return SkillModel(obs_dim, act_dim, selection.resolve()).eval()


def _time_harness_setup(seed: int, device: str) -> None:
    """Do what the runner does before a run's first step besides building the env and the
    algorithm (provenance, a TensorBoard writer), in a temporary folder, to time it."""
    from benchmark import provenance

    provenance.collect(seed, "probe", device)
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return
    with tempfile.TemporaryDirectory() as folder:
        SummaryWriter(folder).close()


def env_alone_rate(env: Any, steps: int, seed: int) -> float:
    """Env steps per second of `env` with uniform random actions (seeded).

    Args:
        env: a fresh gymnasium env with a Box action space.
        steps: how many steps to time (after one untimed first step).
        seed: seeds the reset and the actions.

    Returns:
        Steps per core second.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, (steps + 1, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    # One untimed step first: a simulator's one-off work on its first step (robosuite compiles
    # its controller with numba there, ~10 s in a fresh install) is not its step rate.
    env.step(actions[0])
    start = time.process_time()
    for action in actions[1:]:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / max(time.process_time() - start, 1e-9)


def probe_dataset(family: str) -> DatasetRate:
    """Time the scripted collection of a demonstration family (one process, as a run builds it).

    Args:
        family: a data family, e.g. "blocks".

    Returns:
        Episodes per core second and the kept episodes' lengths.
    """
    from benchmark.datasets.families import get_data_family

    collect = get_data_family(family).collect
    collect(1, 1, noise=True, workers=1, progress=False)  # untimed: first-call compilation
    start = time.process_time()
    kept = collect(DATASET_PROBE_EPISODES, 0, noise=True, workers=1, progress=False).episodes
    elapsed = time.process_time() - start
    return DatasetRate(
        DATASET_PROBE_EPISODES / max(elapsed, 1e-9),
        [len(episode.actions) for episode in kept],
        DATASET_PROBE_EPISODES,
        elapsed,
    )


def probe_skill_training(config: Any, obs_dim: int, act_dim: int) -> SkillTrainingRate:
    """Time a skill model's training iterations and validation on synthetic data of the given
    dimensions (the speed does not depend on the values), with `train_skill_model` itself.

    Args:
        config: the build's `SkillConfig`.
        obs_dim: observation size of the family's data.
        act_dim: action size of the family's data.

    Returns:
        Iterations and validation segments per core second.
    """
    import numpy as np

    from algorithms.skills.model import SkillModel
    from algorithms.skills.training import evaluate
    from benchmark.skills import open_segments, train_skill_model

    started = time.perf_counter()
    length = 3 * config.horizon
    windows = 1 if config.epoch_samples == "window_per_episode" else length - config.horizon + 1
    batch = config.batch_size
    episodes = max(2, math.ceil(SKILL_PROBE_BATCHES * batch / windows))
    probe_config = type(config).model_validate(
        {**config.model_dump(), "epochs": 2, "epoch_cycles": 1, "validation_fraction": 0.0}
    )
    with tempfile.TemporaryDirectory() as folder, one_torch_thread():
        data_dir = Path(folder) / "data"
        _write_random_segments(data_dir, episodes, length, obs_dim, act_dim)
        start = time.process_time()
        train_skill_model(data_dir, probe_config, Path(folder) / "out", progress=False, plot=False)
        train_s = time.process_time() - start
        iterations, _ = skill_iterations(probe_config, [windows] * episodes, 0)

        data = open_segments(data_dir)
        starts = data.segment_starts(np.arange(data.episodes), config.horizon)
        starts = starts[:SKILL_PROBE_VALIDATION_SEGMENTS]
        model = SkillModel(obs_dim, act_dim, config)
        start = time.process_time()
        evaluate(model, data, starts, seed=0)
        validation_rate = len(starts) / max(time.process_time() - start, 1e-9)
    return SkillTrainingRate(
        iterations / max(train_s, 1e-9), validation_rate, time.perf_counter() - started
    )


def _write_random_segments(
    folder: Path, episodes: int, length: int, obs_dim: int, act_dim: int
) -> None:
    import numpy as np

    from benchmark.datasets.format import Demonstrations, Episode, write_dataset

    rng = np.random.default_rng(0)
    steps = episodes * length
    obs = rng.normal(size=(steps, obs_dim)).astype(np.float32)
    act = rng.uniform(-1, 1, (steps, act_dim)).astype(np.float32)
    rows = [slice(i * length, (i + 1) * length) for i in range(episodes)]
    kept = [Episode(i, 0, True, obs[r], act[r]) for i, r in enumerate(rows)]
    write_dataset(folder, Demonstrations(kept, obs_dim, act_dim))


def process_start_seconds() -> float:
    """Core seconds a fresh Python process takes to import what a run needs (a pool worker's
    start).

    Returns:
        The measured CPU seconds of the child process.
    """
    import resource

    code = "import benchmark.runner, benchmark.launchers.local, torch.utils.tensorboard"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, timeout=300)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


# ---- the probe cache -----------------------------------------------------------------------
def algorithm_key(resolved: ResolvedRun, env_shape: Mapping[str, Any]) -> dict[str, Any]:
    """What determines an algorithm probe's result (its cache key): not the task itself, only
    what the algorithm sees of it.

    Args:
        resolved: the cell's resolved run.
        env_shape: `env_shape(task)` of its task.

    Returns:
        The key: algorithm, its config, device, the task's spaces and horizon, the probe's
        settings, the host.
    """
    from algorithms.registry import get_algorithm

    hint = get_algorithm(resolved.algorithm).cost_hint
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
    }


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
    }


def dataset_rate_key(family: str) -> dict[str, Any]:
    """The cache key of a family's collection probe."""
    from benchmark.datasets.artifact import dataset_key

    return {
        "kind": "dataset-rate",
        "version": PROBE_VERSION,
        "collector": dataset_key(family, DATASET_PROBE_EPISODES, 0),
        "host": host_name(),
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
) -> tuple[dict[str, dict[str, Any] | str], float]:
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
    results: dict[str, dict[str, Any] | str] = {}
    root = str(store.root)

    def too_late(job: ProbeJob) -> bool:
        return (
            job.optional
            and optional_after_s is not None
            and time.perf_counter() - started > optional_after_s
        )

    def record(job: ProbeJob, get: Callable[[], dict[str, Any]]) -> None:
        try:
            results[content_hash(job.key)] = get()
        except Exception as error:
            results[content_hash(job.key)] = f"{type(error).__name__}: {error}"

    if workers > 1 and len(jobs) >= PARALLEL_PROBES_FROM:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            min(workers, len(jobs)), mp_context=context, initializer=_init_probe_worker
        ) as pool:
            futures = {pool.submit(run_probe_job, job, root): job for job in jobs}
            for future, job in futures.items():
                if too_late(job) and future.cancel():
                    continue
                record(job, future.result)
                if report:
                    report(f"probed {job.label}")
    else:
        for job in jobs:
            if too_late(job):
                continue
            if report:
                report(f"probing {job.label}")
            record(job, functools.partial(run_probe_job, job, root))
    return results, time.perf_counter() - started


# ---- finished runs -------------------------------------------------------------------------
def cost_key(resolved: ResolvedRun) -> str:
    """The hash of everything in a resolved run that changes a cell's cost."""
    return content_hash({k: v for k, v in resolved.dump().items() if k not in NON_RESULT_KEYS})


def results_folders(results: Path) -> list[Path]:
    """The suite's results folder and its siblings that hold suite results (a `suite.json`)."""
    folders = [results] if results.is_dir() else []
    parent = results.parent
    if parent.is_dir():
        folders += sorted(
            p for p in parent.iterdir() if p != results and (p / "suite.json").is_file()
        )
    return folders


def finished_run_seconds(folders: Sequence[Path]) -> dict[str, list[float]]:
    """Measured wall times of the finished runs of this host (on one torch thread), by cost key.

    Args:
        folders: results folders to read (each holds run folders).

    Returns:
        Wall seconds of each finished run, grouped by `cost_key` of its config.
    """
    measured: dict[str, list[float]] = defaultdict(list)
    host = host_name()
    for folder in folders:
        for run_path in sorted(p for p in folder.iterdir() if (p / "done.json").is_file()):
            run = RunFolder(run_path)
            try:
                done = read_json(run.done)
                sessions = read_json(run.provenance)["sessions"]
                resolved = run.read_run()
            except (OSError, ValueError, KeyError, TypeError):
                continue
            if not sessions or any(
                s.get("host") != host or s.get("torch_threads") != 1 for s in sessions
            ):
                continue
            if "wall_time" in done and done.get("steps") == resolved.budget:
                measured[cost_key(resolved)].append(float(done["wall_time"]))
    return dict(measured)


# ---- artifacts -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Build:
    """An artifact some cells need: a demonstration dataset or a skill model."""

    kind: str
    """'datasets' or 'skills' (the artifact store's folder)."""
    path: Path
    what: str
    exists: bool
    """Whether it needs no build: it is in the store, or (a skill model) the results folder
    carries it, or (a dataset) every skill model on it is in the store or carried."""
    family: str
    skill_config: Any
    """The `SkillConfig` (of the skill model, or of the first skill model needing the dataset)."""
    dataset: Path
    """The dataset artifact's folder (for a skill model: the one it is trained on)."""
    obs_dim: int
    act_dim: int
    cells: int = 0

    @property
    def hash(self) -> str:
        return self.path.name


def required_builds(
    cells: Sequence[ResolvedRun], store: ArtifactStore, results: Path | None = None
) -> list[Build]:
    """The datasets and skill models the cells need, in the order cells first need them: the
    launch's artifact plan (`benchmark.artifact_plan`), with what pricing each build takes.

    Args:
        cells: the cells to run.
        store: the artifact store the runs take artifacts from.
        results: the results folder, whose carried skill models are imported, not built (None:
            none).

    Returns:
        One `Build` per artifact, with how many of the cells need it and whether it needs no
        build (`ArtifactPlan.missing`).
    """
    from benchmark.artifact_plan import PlannedSkillModel, plan_artifacts

    plan = plan_artifacts(cells, store)
    to_build = {a.path for a in plan.missing(results)}
    first_model: dict[Path, PlannedSkillModel] = {}
    for model in plan.skill_models.values():
        first_model.setdefault(model.dataset.path, model)
    task_of = {cell.folder_name: cell.task for cell in cells}
    spaces: dict[str, tuple[int, int]] = {}
    builds = []
    for artifact in plan.artifacts:
        model = artifact if isinstance(artifact, PlannedSkillModel) else first_model[artifact.path]
        task = task_of[plan.users[artifact.path][0]]  # the first cell needing it, as it runs
        if task not in spaces:
            shape = env_shape(task)
            spaces[task] = (int(shape["observation"][0]), int(shape["action"][0]))
        builds.append(
            Build(
                artifact.kind,
                artifact.path,
                artifact.what,
                artifact.path not in to_build,
                family=model.family,
                skill_config=model.config,
                dataset=model.dataset.path,
                obs_dim=spaces[task][0],
                act_dim=spaces[task][1],
                cells=len(plan.users[artifact.path]),
            )
        )
    return builds


def skill_iterations(
    config: Any, train_windows: Sequence[int], validation_windows: int
) -> tuple[int, int]:
    """A skill build's training iterations and held-out segments per epoch, as
    `algorithms.skills.training.setup_training` counts them.

    Args:
        config: the `SkillConfig`.
        train_windows: H-step window count of each training episode.
        validation_windows: H-step windows of all validation episodes.

    Returns:
        (iterations in all, validation segments scored per epoch).
    """
    if config.epoch_samples == "window_per_episode":
        per_epoch = sum(1 for w in train_windows if w > 0)
    else:
        per_epoch = int(sum(train_windows))
    if per_epoch < 2:
        return 0, 0
    batch = min(config.batch_size, per_epoch)
    iterations = config.epochs * (config.epoch_cycles * per_epoch // batch)
    return iterations, min(config.validation_segments, validation_windows)


def _windows(lengths: Sequence[int], config: Any) -> list[int]:
    return [max((n - config.horizon) // config.segment_stride + 1, 0) for n in lengths]


def build_seconds(
    build: Build, dataset_rate: Mapping[str, Any] | None, skill_rate: Mapping[str, Any] | None
) -> float | None:
    """A build's estimated seconds (None when a rate it needs is unknown).

    Args:
        build: the artifact.
        dataset_rate: the family's `DatasetRate` (as a dict).
        skill_rate: the skill config's `SkillTrainingRate` (as a dict), for a skill model.

    Returns:
        Seconds.
    """
    config = build.skill_config
    if build.kind == "datasets":
        if dataset_rate is None:
            return None
        return float(config.dataset_episodes / dataset_rate["episodes_per_s"])
    if skill_rate is None:
        return None
    if (build.dataset / MANIFEST).exists():
        from benchmark.skills import open_segments

        data = open_segments(build.dataset)
        train_eps, val_eps = data.split(config.validation_fraction, config.seed)
        train = data.window_counts(train_eps, config.horizon, config.segment_stride).tolist()
        val = int(data.window_counts(val_eps, config.horizon, config.segment_stride).sum())
    elif dataset_rate is not None and dataset_rate["kept_lengths"]:
        lengths = dataset_rate["kept_lengths"]
        kept = round(config.dataset_episodes * len(lengths) / dataset_rate["episodes"])
        n_val = round(config.validation_fraction * kept)
        if config.validation_fraction > 0 and kept > 1:
            n_val = min(max(n_val, 1), kept - 1)
        windows = _windows(lengths, config)
        mean = sum(windows) / len(windows)
        share = sum(1 for w in windows if w > 0) / len(windows)
        # each training episode as the probe's average one (its window count, or 0 if short)
        if config.epoch_samples == "window_per_episode":
            train = [1] * round((kept - n_val) * share)
        else:
            train = [round(mean * (kept - n_val))]
        val = round(mean * n_val)
    else:
        return None
    iterations, validation = skill_iterations(config, train, val)
    return float(
        iterations / skill_rate["iterations_per_s"]
        + config.epochs * validation / skill_rate["validation_segments_per_s"]
    )


# ---- the estimate --------------------------------------------------------------------------
@dataclass(frozen=True)
class CellEstimate:
    """One cell's predicted cost."""

    cell: ResolvedRun
    seconds: float | None
    """Predicted wall seconds of what is left of the cell on one core (None: unknown)."""
    source: str
    """Where its rates come from: 'probe', 'cached probe', 'N finished runs', 'done', or why it
    has no estimate."""
    done: bool = False
    resume_step: int = 0
    """The step an interrupted run resumes from (its last evaluation)."""
    rates: TrainingRates | None = None


@dataclass(frozen=True)
class BuildEstimate:
    build: Build
    seconds: float | None
    """Predicted seconds of building it (0 if it exists, None: unknown)."""


@dataclass
class SuiteEstimate:
    """A suite's predicted cost on this machine."""

    cells: list[CellEstimate]
    builds: list[BuildEstimate]
    workers: int
    probe_seconds: float = 0.0
    """What measuring the missing rates took now (0 when all were known)."""
    probes_run: int = 0
    process_start_s: float = 0.0
    """Start of a Python process with what a run imports: the launch's own, and once more (in
    parallel) for the workers when the runs go to a pool."""
    problems: list[str] = field(default_factory=list)
    cores: int = 1
    present_share: float = 1.0
    """The share of a core each of `workers` processes got when the estimate was made."""

    @property
    def todo(self) -> list[CellEstimate]:
        return [c for c in self.cells if not c.done]

    def core_share(self, idle: bool = False) -> float:
        """The share of a core each worker gets: at the present load, or on an idle machine."""
        return min(1.0, self.cores / self.workers) if idle else self.present_share

    def build_wall_seconds(self, idle: bool = False) -> float:
        """The missing builds, each dataset with the skill models on it as one chain, greedily
        over the workers; a lone chain's dataset is collected by all of them (as the launcher
        does: `benchmark.launchers.builds`)."""
        missing = [b for b in self.builds if not b.build.exists]
        collectors = self.workers if len({b.build.dataset for b in missing}) == 1 else 1
        chains: dict[Path, float] = defaultdict(float)
        for b in missing:
            share = collectors if b.build.kind == "datasets" else 1
            chains[b.build.dataset] += (b.seconds or 0.0) / share
        makespan = schedule_makespan(list(chains.values()), self.workers)
        return makespan / self.core_share(idle)

    def cell_wall_seconds(self, idle: bool = False) -> float:
        """The cells left, in suite order, greedily over the workers (unknown ones count 0)."""
        makespan = schedule_makespan([c.seconds or 0.0 for c in self.todo], self.workers)
        return makespan / self.core_share(idle)

    def wall_seconds(self, idle: bool = False) -> float:
        """The launch's start, builds, then cells (probing not included)."""
        if not self.todo:
            return 0.0
        starts = 2 if self.workers > 1 else 1
        start = starts * self.process_start_s / self.core_share(idle)
        return start + self.build_wall_seconds(idle) + self.cell_wall_seconds(idle)


def measure_core_share(processes: int, seconds: float = 0.3) -> float:
    """The share of a core each of `processes` processes gets now: that many forked children
    spin together for `seconds` and report their CPU time (1.0 where fork is missing).

    Args:
        processes: how many run at once (the launch's workers).
        seconds: how long they spin.

    Returns:
        Mean CPU seconds per wall second of the children, at most 1.
    """
    if not hasattr(os, "fork"):
        return 1.0
    children = []
    for _ in range(processes):
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: spin, report, leave at once (no cleanup of the parent's state)
            os.close(read)
            start, cpu = time.perf_counter(), time.process_time()
            while time.perf_counter() - start < seconds:
                pass
            used = (time.process_time() - cpu) / (time.perf_counter() - start)
            os.write(write, f"{used}".encode())
            os._exit(0)
        os.close(write)
        children.append((pid, read))
    shares = []
    for pid, read in children:
        with os.fdopen(read) as pipe:
            text = pipe.read()
        os.waitpid(pid, 0)
        with contextlib.suppress(ValueError):
            shares.append(float(text))
    return min(1.0, sum(shares) / len(shares)) if shares else 1.0


def schedule_makespan(
    durations: Sequence[float], workers: int, busy_until: Sequence[float] = ()
) -> float:
    """When the last job ends if each job, in order, starts on the worker that frees up first.

    Args:
        durations: the jobs' seconds, in the order they are handed out.
        workers: parallel workers.
        busy_until: seconds until each already busy worker frees up (at most `workers`).

    Returns:
        Seconds from now until every job is done.
    """
    free = sorted(list(busy_until)[:workers] + [0.0] * max(workers - len(busy_until), 0))
    end = max(free, default=0.0)
    for seconds in durations:
        start = heapq.heappop(free)
        heapq.heappush(free, start + seconds)
        end = max(end, start + seconds)
    return end


def evaluation_count(budget: int, interval: int) -> int:
    """Evaluations of a run: at step 0, every `interval` steps and at the budget."""
    return 1 + budget // interval + (1 if budget % interval else 0)


def cell_seconds(
    resolved: ResolvedRun,
    rates: TrainingRates,
    warmup_steps: int,
    horizon: int,
    from_step: int = 0,
) -> float:
    """A cell's predicted wall seconds on one core from its probe's rates.

    Args:
        resolved: the cell's resolved run.
        rates: its training probe's rates.
        warmup_steps: env steps of its config before the steady state (the registry's hint).
        horizon: the task's episode length (an evaluation episode's at most).
        from_step: where a resumed run starts (0: from scratch).

    Returns:
        Seconds: setup, training, and the evaluations still to come.
    """
    budget = resolved.budget
    interval = resolved.eval.interval
    episodes = resolved.eval.episodes
    warm = max(min(budget, warmup_steps) - from_step, 0)
    steady = budget - max(from_step, min(budget, warmup_steps))
    train = warm / rates.warmup_steps_per_s + steady / rates.steady_steps_per_s
    evals = evaluation_count(budget, interval) - (
        evaluation_count(from_step, interval) if from_step else 0
    )
    return rates.setup_s + train + evals * episodes * horizon / rates.eval_steps_per_s


@dataclass
class _Rates:
    """The rates an estimate needs, by probe-key hash: known (cached or measured now: a dict, or
    the failure message of a probe) and the probes still to run."""

    store: ArtifactStore
    probe: bool
    known: dict[str, dict[str, Any] | str] = field(default_factory=dict)
    jobs: dict[str, ProbeJob] = field(default_factory=dict)
    cached_keys: set[str] = field(default_factory=set)

    def need(
        self,
        kind: str,
        key: dict[str, Any],
        args: tuple[Any, ...],
        label: str,
        optional: bool = False,
    ) -> str:
        """Name the rate of probe `key`: from the cache, else a probe job (when probing)."""
        name = content_hash(key)
        if name in self.known or name in self.jobs:
            return name
        value = cached(self.store, key)
        if value is not None:
            self.known[name] = value
            self.cached_keys.add(name)
        elif self.probe:
            self.jobs[name] = ProbeJob(kind, key, args, label, optional)
        return name

    def of(self, name: str | None) -> dict[str, Any] | None:
        """The measured rate of `name` (None: unknown or its probe failed)."""
        value = self.known.get(name) if name else None
        return value if isinstance(value, dict) else None

    def problems(self) -> list[str]:
        """One line per failed probe."""
        failed = {n: v for n, v in self.known.items() if isinstance(v, str)}
        return sorted({f"probe failed: {self.jobs[n].label}: {v}" for n, v in failed.items()})


@dataclass
class _CellRates:
    """Which probes give each cell's rates: (algorithm probe, env probe) per cell, and for a
    variant config's probe, the first config's (borrowed once the probe budget is spent)."""

    of_cell: dict[str, tuple[str, str]] = field(default_factory=dict)
    sibling_of: dict[str, str] = field(default_factory=dict)


def _need_cell_rates(
    todo: Sequence[ResolvedRun], measured: Mapping[str, list[float]], rates: _Rates
) -> _CellRates:
    """Name the algorithm and env probes of every cell without finished runs to go by.

    Args:
        todo: the cells not done yet.
        measured: finished-run seconds by cost key (those cells need no probe).
        rates: where the needs are recorded.

    Returns:
        The probes of each cell, and which variant configs may borrow their first config's rates.
    """
    shapes: dict[str, dict[str, Any]] = {}
    first_config: dict[str, str] = {}  # (algorithm, task shape) -> its first config's probe
    out = _CellRates()
    for cell in todo:
        if cost_key(cell) in measured:
            continue
        if cell.task not in shapes:
            shapes[cell.task] = env_shape(cell.task)
        family = content_hash([cell.algorithm, shapes[cell.task]])
        algorithm = rates.need(
            "algorithm",
            algorithm_key(cell, shapes[cell.task]),
            (cell,),
            f"{cell.algorithm} on {cell.task}"
            + ("" if cell.variant_kind == "base" else f" ({cell.variant})"),
            optional=family in first_config,
        )
        first_config.setdefault(family, algorithm)
        if algorithm != first_config[family]:
            out.sibling_of[algorithm] = first_config[family]
        env = rates.need("env", env_rate_key(cell.task), (cell.task,), f"{cell.task} env alone")
        out.of_cell[cell.folder_name] = (algorithm, env)
    return out


def _need_build_rates(
    builds: Sequence[Build], rates: _Rates
) -> dict[Path, tuple[str | None, str | None]]:
    """Name the collection and skill-training probes of every build still to do.

    Returns:
        (dataset probe, skill-training probe or None) by the build's artifact path.
    """
    out: dict[Path, tuple[str | None, str | None]] = {}
    for b in builds:
        if b.exists:
            continue
        config = b.skill_config
        data = rates.need(
            "dataset", dataset_rate_key(b.family), (b.family,), f"{b.family} collection"
        )
        skills = None
        if b.kind == "skills":
            skills = rates.need(
                "skills",
                skill_rate_key(config, b.obs_dim, b.act_dim),
                (config, b.obs_dim, b.act_dim),
                f"skill training ({b.what})",
            )
        out[b.path] = (data, skills)
    return out


def _estimate_cell(
    cell: ResolvedRun,
    results: Path,
    measured: Mapping[str, list[float]],
    cell_rates: _CellRates,
    rates: _Rates,
    horizons: dict[str, int],
) -> CellEstimate:
    """One unfinished cell's estimate: from its finished siblings, else from its probes.

    Args:
        cell: the cell.
        results: the results folder (where it may resume from a checkpoint).
        measured: finished-run seconds by cost key.
        cell_rates: which probes give the cell's rates.
        rates: the known rates.
        horizons: task horizons, filled as tasks are met.

    Returns:
        The cell's estimate (seconds None when no rate is known, with the reason).
    """
    from algorithms.registry import get_algorithm
    from benchmark.tasks import get_task

    resume = _resume_step(cell.folder(results))
    key = cost_key(cell)
    if key in measured:
        runs = measured[key]
        seconds = sum(runs) / len(runs) * (1 - resume / cell.budget)
        source = f"{len(runs)} finished run" + ("s" if len(runs) > 1 else "")
        return CellEstimate(cell, seconds, source, resume_step=resume)
    algorithm_name, env_name = cell_rates.of_cell[cell.folder_name]
    algorithm_cost, env_rate = rates.of(algorithm_name), rates.of(env_name)
    sibling = cell_rates.sibling_of.get(algorithm_name)
    borrowed = algorithm_cost is None and rates.of(sibling) is not None
    if borrowed:
        algorithm_cost = rates.of(sibling)
    if algorithm_cost is None or env_rate is None:
        why = "no cached rates (not probed)" if not rates.probe else "probe failed"
        return CellEstimate(cell, None, why, resume_step=resume)
    cost = AlgorithmCost(**algorithm_cost)
    training = TrainingRates.of(cost, float(env_rate["seconds"]))
    entry = get_algorithm(cell.algorithm)
    config = entry.config_class.model_validate(cell.algorithm_config)
    if cell.task not in horizons:
        horizons[cell.task] = get_task(cell.task).horizon
    warmup = int(entry.cost_hint.warmup_env_steps(config))
    seconds = cell_seconds(cell, training, warmup, horizons[cell.task], resume)
    source = "cached probe" if algorithm_name in rates.cached_keys else "probe"
    if cost.probed_task != cell.task:
        source += f" on {cost.probed_task}"
    if borrowed:
        source = "rates of the first config (probe budget spent)"
    return CellEstimate(cell, seconds, source, resume_step=resume, rates=training)


def estimate_suite(
    cells: Sequence[ResolvedRun],
    results: Path,
    store: ArtifactStore,
    workers: int,
    *,
    probe: bool = True,
    report: Report | None = None,
    probe_budget_s: float | None = PROBE_BUDGET_S,
) -> SuiteEstimate:
    """Predict what running the suite's cells costs here (see the module docstring).

    Every algorithm with every task shape is probed with its first config; its other configs
    (variants) too while the probing has taken less than `probe_budget_s` seconds, and after that
    their cells borrow the first config's rates (their source says so).

    Args:
        cells: every cell of the suite.
        results: its results folder (read only: finished and interrupted runs).
        store: the artifact store (existing artifacts; the probe cache is read and written).
        workers: parallel runs of the launch.
        probe: measure missing rates (False: use only cached probes and finished runs).
        report: called with a line per probe that runs.
        probe_budget_s: seconds after which no further variant config is probed (None: no
            limit).

    Returns:
        The estimate.
    """
    done = {c.folder_name: RunFolder(c.folder(results)).is_done() for c in cells}
    todo = [c for c in cells if not done[c.folder_name]]
    workers = max(1, min(workers, len(todo) or 1))
    share = measure_core_share(workers) if probe else min(1.0, (os.cpu_count() or 1) / workers)
    measured = finished_run_seconds(results_folders(results)) if todo else {}
    builds = required_builds(todo, store, results) if todo else []

    rates = _Rates(store, probe)
    cell_rates = _need_cell_rates(todo, measured, rates)
    build_rates = _need_build_rates(builds, rates)
    start_name = rates.need("process-start", process_start_key(), (), "process start")
    probe_seconds = 0.0
    if rates.jobs:
        ordered = sorted(rates.jobs.values(), key=lambda job: job.optional)  # required first
        measured_now, probe_seconds = run_probes(ordered, store, workers, report, probe_budget_s)
        rates.known.update(measured_now)

    horizons: dict[str, int] = {}
    estimates = [
        CellEstimate(cell, 0.0, "done", done=True)
        if done[cell.folder_name]
        else _estimate_cell(cell, results, measured, cell_rates, rates, horizons)
        for cell in cells
    ]
    build_estimates = [
        BuildEstimate(b, 0.0)
        if b.exists
        else BuildEstimate(b, build_seconds(b, *(rates.of(n) for n in build_rates[b.path])))
        for b in builds
    ]
    start = rates.of(start_name)
    return SuiteEstimate(
        estimates,
        build_estimates,
        workers,
        probe_seconds,
        len(rates.jobs),
        float(start["seconds"]) if start else 0.0,
        rates.problems(),
        os.cpu_count() or 1,
        share,
    )


def _resume_step(folder: Path) -> int:
    """The step an unfinished run resumes from: its last checkpoint, at its last evaluation."""
    run = RunFolder(folder)
    if not run.checkpoint.exists() or not run.evals.exists():
        return 0
    try:
        rows = read_eval_rows(run.evals)
    except (OSError, ValueError, KeyError):
        return 0
    return int(rows[-1]["step"]) if rows else 0


# ---- describing it -------------------------------------------------------------------------
def format_duration(seconds: float | None) -> str:
    """A duration for people: '45 s', '12 min', '3.4 h', '2.1 days'; '?' when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def counted(n: int, noun: str) -> str:
    """'1 cell', '3 cells' (a noun whose plural adds an s)."""
    return f"{n:,} {noun}" if n == 1 else f"{n:,} {noun}s"


def describe(estimate: SuiteEstimate, results: Path | None = None) -> str:
    """The dry-run's report: per algorithm, per (algorithm, task) rates, the artifacts, the wall
    time; or that nothing is left to do.

    Args:
        estimate: the suite's estimate.
        results: the results folder (named in the report).

    Returns:
        Text (lines).
    """
    if not estimate.todo:
        where = f" in {results}" if results is not None else ""
        return f"nothing is left to do: all {len(estimate.cells)} cells are done{where}"
    sections = (
        _algorithm_lines(estimate),
        _rate_lines(estimate),
        _artifact_lines(estimate),
        _total_lines(estimate),
    )
    return "\n\n".join("\n".join(section) for section in sections)


def _algorithm_lines(estimate: SuiteEstimate) -> list[str]:
    """Per algorithm: cells, done, env steps and CPU time left."""
    by_algorithm: dict[str, list[CellEstimate]] = defaultdict(list)
    for c in estimate.cells:
        by_algorithm[c.cell.algorithm].append(c)
    lines = [f"{'algorithm':<26} {'cells':>5} {'done':>5} {'env steps left':>15} {'CPU time':>10}"]
    for algorithm, group in by_algorithm.items():
        left = [c for c in group if not c.done]
        steps = sum(c.cell.budget - c.resume_step for c in left)
        unknown = sum(1 for c in left if c.seconds is None)
        shown = format_duration(sum(c.seconds or 0.0 for c in left)) + (
            f" (+{unknown} ?)" if unknown else ""
        )
        lines.append(
            f"{algorithm:<26} {len(group):>5} {len(group) - len(left):>5} {steps:>15,} {shown:>10}"
        )
    return lines


def _rate_lines(estimate: SuiteEstimate) -> list[str]:
    """Per (algorithm, task) left to run: its rates and where they came from."""
    lines = ["training rates, env steps/s on one core (steady / warm-up; env alone):"]
    seen: dict[tuple[str, str], list[CellEstimate]] = defaultdict(list)
    for c in estimate.todo:
        seen[(c.cell.algorithm, c.cell.task)].append(c)
    for (algorithm, task), group in seen.items():
        sources = sorted({c.source for c in group})
        rated = [c.rates for c in group if c.rates is not None]
        if rated:
            r = rated[0]
            text = (
                f"{r.steady_steps_per_s:7,.0f} / {r.warmup_steps_per_s:7,.0f}; "
                f"env {r.env_steps_per_s:7,.0f}"
            )
        else:
            per_cell = [c.seconds for c in group if c.seconds]
            mean = sum(per_cell) / len(per_cell) if per_cell else None
            text = f"{'':>7}   (~{format_duration(mean)} per cell)"
        lines.append(f"  {algorithm:<24} {task:<26} {text}  [{', '.join(sources)}]")
    return lines


def _artifact_lines(estimate: SuiteEstimate) -> list[str]:
    """The artifacts the suite needs: each built (with its time) or reused."""
    if not estimate.builds:
        return ["artifacts: none needed"]
    missing = sum(1 for b in estimate.builds if not b.build.exists)
    lines = [f"artifacts: {missing} to build, {len(estimate.builds) - missing} to reuse"]
    for b in estimate.builds:
        action = "reuse" if b.build.exists else "build"
        cost = "" if b.build.exists else f"  ~{format_duration(b.seconds)}"
        lines.append(
            f"  {action} {b.build.kind}/{b.build.hash}  {b.build.what} "
            f"(for {counted(b.build.cells, 'cell')}){cost}"
        )
    return lines


def _wall_time_line(estimate: SuiteEstimate, idle: bool) -> str:
    """The wall time under one load condition, with its builds and cells under the same one
    (a figure of the other condition on the same line would read as a part of this one)."""
    share = estimate.core_share(idle)
    condition = "on an idle machine" if idle else "at the present load"
    return (
        f"  {condition} (each worker gets {share:.0%} of a core of {estimate.cores}): "
        f"~{format_duration(estimate.wall_seconds(idle))}: builds "
        f"{format_duration(estimate.build_wall_seconds(idle))}, then "
        f"{counted(len(estimate.todo), 'cell')} "
        f"{format_duration(estimate.cell_wall_seconds(idle))}"
    )


def _total_lines(estimate: SuiteEstimate) -> list[str]:
    """Cells left, the wall time at the present load and idle, the probes, any warnings."""
    todo = estimate.todo
    done = len(estimate.cells) - len(todo)
    resumed = sum(1 for c in todo if c.resume_step)
    cpu = sum(c.seconds or 0.0 for c in todo)
    unknown = sum(1 for c in todo if c.seconds is None)
    lines = [
        f"cells: {done} of {len(estimate.cells)} already done, {len(todo)} to run"
        + (f" ({resumed} resume from a checkpoint)" if resumed else "")
        + f", {format_duration(cpu)} of CPU on one core in all"
        + (f"; {unknown} cells without an estimate" if unknown else ""),
        f"estimated wall time with --workers {estimate.workers}:",
        _wall_time_line(estimate, idle=False),
        _wall_time_line(estimate, idle=True),
    ]
    if estimate.probes_run:
        lines.append(
            f"probes: {estimate.probes_run} run now in {format_duration(estimate.probe_seconds)}"
            " (cached in the artifact store for the next estimate)"
        )
    else:
        lines.append("probes: none needed (cached rates and finished runs)")
    lines.extend(f"warning: {p}" for p in estimate.problems)
    return lines


# ---- the live display's model --------------------------------------------------------------
@dataclass(frozen=True)
class PlannedCell:
    """A cell a launch will run, as the live display tracks it."""

    name: str
    steps: int
    """Its env-step budget."""
    seconds: float | None = None
    """Predicted wall seconds on one core (None: unknown until measured)."""


def planned_work(
    cells: Sequence[ResolvedRun], results: Path, store: ArtifactStore, workers: int
) -> list[PlannedCell]:
    """The cells to run with their predicted wall seconds (on an idle machine: the display
    corrects them by the measured speed), from cached probes and finished runs only (no probe
    runs: a launch starts at once).

    Args:
        cells: the cells the launch will run.
        results: the results folder.
        store: the artifact store.
        workers: parallel runs.

    Returns:
        One `PlannedCell` per cell, in order.
    """
    seconds: dict[str, float | None] = {}
    try:
        estimate = estimate_suite(cells, results, store, workers, probe=False)
        share = estimate.core_share(idle=True)
        for c in estimate.cells:
            seconds[c.cell.folder_name] = None if c.seconds is None else c.seconds / share
    except Exception:  # an estimate must never stop a launch
        seconds = {}
    return [PlannedCell(c.folder_name, c.budget, seconds.get(c.folder_name)) for c in cells]


@dataclass(frozen=True)
class RunningCell:
    """A running cell as the display sees it."""

    steps: int
    budget: int
    steps_per_s: float
    """Its measured rate since its start (0 until known)."""
    elapsed_s: float
    predicted_s: float | None


def speed_factor(
    finished: Sequence[tuple[float, float | None]], running: Sequence[RunningCell]
) -> float | None:
    """Measured over predicted seconds, from finished and running cells with a prediction.

    Args:
        finished: (measured seconds, predicted seconds) of each finished cell.
        running: the running cells.

    Returns:
        The factor, or None while nothing predicted has been measured.
    """
    measured = predicted = 0.0
    for actual, guess in finished:
        if guess:
            measured, predicted = measured + actual, predicted + guess
    for r in running:
        if r.predicted_s and r.steps_per_s > 0 and r.steps > 0:
            measured += r.elapsed_s + (r.budget - r.steps) / r.steps_per_s
            predicted += r.predicted_s
    return measured / predicted if predicted > 0 else None


def remaining_seconds(
    running: Sequence[RunningCell],
    queued: Sequence[PlannedCell],
    finished: Sequence[tuple[float, float | None]],
    workers: int,
) -> float | None:
    """Wall seconds until the launch is done: the model's predictions corrected by the measured
    speed, the running cells at their measured rates, the queued ones greedily over the workers.

    Args:
        running: the running cells.
        queued: cells not started yet, in the order they will start.
        finished: (measured, predicted seconds) of the cells finished in this launch.
        workers: parallel runs.

    Returns:
        Seconds, or None when nothing measured or predicted tells the rate yet.
    """
    factor = speed_factor(finished, running) or 1.0
    measured_rates = [r.steps_per_s for r in running if r.steps_per_s > 0 and r.steps > 0]
    mean_rate = sum(measured_rates) / len(measured_rates) if measured_rates else None

    def left_of(steps: int, budget: int, rate: float, predicted: float | None) -> float | None:
        if rate > 0 and steps > 0:
            return (budget - steps) / rate
        if predicted is not None:
            return predicted * factor * (1 - steps / max(budget, 1))
        return budget / mean_rate if mean_rate else None

    busy = [left_of(r.steps, r.budget, r.steps_per_s, r.predicted_s) for r in running]
    later = [left_of(0, q.steps, 0.0, q.seconds) for q in queued]
    if any(b is None for b in busy) or any(q is None for q in later):
        return None
    return schedule_makespan(
        [q for q in later if q is not None], workers, [b for b in busy if b is not None]
    )
