"""The probes: short timed runs of an algorithm's training, a task's env, a demonstration
family's collection, a skill model's training and a process start, each on one core.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsFloat

import gymnasium as gym

from benchmark.cost.rates import AlgorithmCost, DatasetRate, SkillTrainingRate, one_torch_thread
from benchmark.resolved import ResolvedRun

if TYPE_CHECKING:
    import torch

    from algorithms.base import Algorithm

ENV_ALONE_STEPS = 300
"""Env steps of random actions that time the env alone (beside the training probe)."""
DATASET_PROBE_EPISODES = 20
"""Scripted episodes that time a demonstration family's collection."""
SKILL_PROBE_BATCHES = 15
"""Minibatches per epoch (two epochs) that time a skill model's training."""
SKILL_PROBE_VALIDATION_SEGMENTS = 2048
"""Held-out segments that time a skill model's per-epoch validation."""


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
    """Time a cell's algorithm with a short probe on its task (see `benchmark.cost`), the env's
    own time left out.

    Args:
        resolved: the cell's resolved run.

    Returns:
        The algorithm's core seconds per env step. Raises whatever the algorithm's construction
        or `train` raises.
    """
    from algorithms.registry import get_algorithm
    from benchmark.runner import build_algorithm, resolve_device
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
    with one_torch_thread(), preserved_rng(), flushed_denormals():  # as a run trains
        seed_everything(seed)
        setup_start = time.process_time()
        env, eval_env = EnvClock(task.make_env()), EnvClock(task.make_env())
        algo = build_algorithm(
            entry.cls,
            probe_config,
            task.name,
            env,
            seed,
            device,
            lambda: stand_in_skill_model(config, env),
        )
        _time_harness_setup(seed, str(device))
        setup_s = time.process_time() - setup_start
        warm, steady = _time_training(algo, env, warmup, hint.probe_steps, seed, device)
        eval_s = _time_evaluation(algo, eval_env, seed)
    return AlgorithmCost(warm, steady, eval_s, setup_s, task.name, time.perf_counter() - started)


def _time_training(
    algo: Algorithm, env: EnvClock, warmup: int, probe_steps: int, seed: int, device: torch.device
) -> tuple[float, float]:
    """Train for `warmup + probe_steps` env steps, timing the warm-up and the steps after it
    apart (a cell's warm-up may be longer or shorter than the probe's).

    Args:
        algo: the freshly built algorithm.
        env: its training env (its clock gives the env's share, left out).
        warmup: env steps of the probe config's warm-up.
        probe_steps: env steps timed after it.
        seed: the run's seed.
        device: where the algorithm computes.

    Returns:
        (core seconds per env step in the warm-up, in the steady state); without a warm-up, the
        steady one twice.
    """
    from benchmark.context import BudgetEnv, RunContext

    steps = warmup + probe_steps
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

    steady = own_seconds(warmup, steps) / probe_steps
    warm = own_seconds(0, warmup) / warmup if warmup else steady
    return warm, steady


def _time_evaluation(algo: Algorithm, eval_env: EnvClock, seed: int) -> float:
    """Core seconds per env step of the algorithm's deterministic policy in one evaluation
    episode, the env's left out."""
    from benchmark.evaluation import evaluate

    eval_start = time.process_time()
    result = evaluate(algo.eval_policy(), eval_env, 1, seed)
    eval_own = max(time.process_time() - eval_start - eval_env.seconds, 0.0)
    return eval_own / max(result["episode_length"], 1.0)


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
    from benchmark.artifacts.skill_training import open_segments, train_skill_model

    started = time.perf_counter()
    length = 3 * config.horizon
    windows = 1 if config.epoch_samples == "window_per_episode" else length - config.horizon + 1
    batch = config.batch_size
    episodes = max(2, math.ceil(SKILL_PROBE_BATCHES * batch / windows))
    probe_config = type(config).model_validate(
        {
            **config.model_dump(),
            "epochs": 2,
            "epoch_cycles": 1,
            "min_iterations": None,  # the build's floor of gradient steps is not the probe's
            "validation_fraction": 0.0,
        }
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
    from algorithms.skills.config import minibatches_per_epoch

    if config.epoch_samples == "window_per_episode":
        per_epoch = sum(1 for w in train_windows if w > 0)
    else:
        per_epoch = int(sum(train_windows))
    if per_epoch < 2:
        return 0, 0
    iterations = config.epochs * minibatches_per_epoch(config, per_epoch)
    return iterations, min(config.validation_segments, validation_windows)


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
