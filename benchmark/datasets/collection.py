"""What every data family's collector shares: per-episode seeding and running episodes in chunks,
in one process or a pool, with the results in episode order whatever the number of workers."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import numpy as np

from benchmark.datasets.format import Demonstrations, Episode, describe_files

T = TypeVar("T")


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of episode `index` of a collection with seed `seed` (independent streams)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def chunks(episodes: int, size: int) -> Iterator[list[int]]:
    """Episode indices 0..episodes-1 in consecutive lists of at most `size`."""
    for start in range(0, episodes, size):
        yield list(range(start, min(start + size, episodes)))


def run_in_chunks(
    run_chunk: Callable[[Any], list[T]],
    job_args: Callable[[list[int]], Any],
    episodes: int,
    workers: int,
    desc: str,
    progress: bool,
) -> list[T]:
    """Run `episodes` episodes as chunked jobs and return their results in episode order.

    Args:
        run_chunk: a picklable function from one job's arguments to its episodes' results.
        job_args: the arguments of the job that runs the given episode indices.
        episodes: how many episodes.
        workers: processes (1: in this process; more: a spawned pool).
        desc: the progress bar's label.
        progress: whether to show the bar.

    Returns:
        Every job's results, concatenated in episode order.
    """
    size = max(1, min(50, episodes // max(1, 4 * workers) or 1))
    jobs = [job_args(indices) for indices in chunks(episodes, size)]
    from tqdm import tqdm

    bar = tqdm(total=episodes, desc=desc, unit="ep", disable=not progress)
    results: list[T] = []
    try:
        if workers <= 1:
            for job in jobs:
                part = run_chunk(job)
                results.extend(part)
                bar.update(len(part))
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                for part in pool.imap(run_chunk, jobs):
                    results.extend(part)
                    bar.update(len(part))
    finally:
        bar.close()
    return results


def record_until_success(
    env: Any,
    act: Callable[[np.ndarray], np.ndarray],
    added: np.ndarray,
    reset_seed: int,
    index: int,
    controller: int,
) -> Episode:
    """One demonstration: from `env.reset(seed=reset_seed)`, each step stores the observation
    (float32) and the executed action `clip(act(obs) + added[t], -1, 1)`, until the env's first
    `info["success"]` or `len(added)` steps.

    Args:
        env: a gymnasium env.
        act: the scripted controller (observation to action).
        added: the noise added to each step's action, one row per step the episode may last.
        reset_seed: the env's reset seed.
        index: the episode's index in its collection.
        controller: the controller's index in the family's list.

    Returns:
        The episode, with whether it succeeded.
    """
    obs, _ = env.reset(seed=reset_seed)
    observations = np.empty((len(added), *np.shape(obs)), dtype=np.float32)
    actions = np.empty(added.shape, dtype=np.float32)
    success, n = False, 0
    for t in range(len(added)):
        action = np.clip(act(obs) + added[t], -1.0, 1.0)
        observations[t], actions[t] = obs, action
        n = t + 1
        obs, _, _, _, info = env.step(action.astype(np.float32))
        if info["success"]:
            success = True
            break
    return Episode(index, controller, success, observations[:n], actions[:n])


def collection_counts(
    kept: Sequence[Episode], tried: int, controllers: Sequence[str]
) -> dict[str, Any]:
    """What every family's metadata.json records about a collection.

    Args:
        kept: the kept episodes.
        tried: how many episodes were run (kept and dropped).
        controllers: the family's controller names (an episode's `controller` indexes them).

    Returns:
        episodes kept and dropped, steps, and per controller its episodes and successes.
    """
    return {
        "episodes_kept": len(kept),
        "episodes_dropped": tried - len(kept),
        "steps": sum(len(ep.actions) for ep in kept),
        "by_controller": {
            name: {
                "episodes": sum(ep.controller == i for ep in kept),
                "successes": sum(ep.controller == i and ep.success for ep in kept),
            }
            for i, name in enumerate(controllers)
        },
    }


def scripted_demonstrations(
    kept: Sequence[Episode],
    tried: int,
    controllers: Sequence[str],
    dims: tuple[int, int],
    files: tuple[str, str],
    source: str,
) -> Demonstrations:
    """A scripted collection's kept episodes with the metadata every family records.

    Args:
        kept: the kept episodes.
        tried: how many episodes were run (kept and dropped).
        controllers: the family's controller names (an episode's `controller` indexes them).
        dims: the observation and action sizes.
        files: what an observation and what an action is (for metadata.json's `files`).
        source: where the controllers come from.

    Returns:
        The demonstrations (the dataset stage adds the dataset key to the metadata).
    """
    obs_dim, act_dim = dims
    meta = {
        **collection_counts(kept, tried, controllers),
        "obs_dim": int(obs_dim),
        "action_dim": int(act_dim),
        "files": describe_files(observations=files[0], actions=files[1], act_dim=act_dim),
        "source": source,
    }
    return Demonstrations(list(kept), int(obs_dim), int(act_dim), meta)
