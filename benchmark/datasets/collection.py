"""What every data family's collector shares: per-episode seeding and running episodes in chunks,
in one process or a pool, with the results in episode order whatever the number of workers.

A collection can be kept chunk by chunk (`keeping_chunks`, which the dataset stage sets around a
family's collection): each finished chunk is written to a folder, checksummed, and a later run of
the same collection loads it instead of running it again (its episodes are seeded by index, so
they are the same), and the collection can stop between chunks (`CollectionStopped`) to go on
later. A family's collector knows nothing of it.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import multiprocessing as mp
import os
import pickle
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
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


class CollectionStopped(RuntimeError):
    """A kept collection stopped between chunks (its `should_stop` said so); what it ran is kept."""

    def __init__(self, kept: int, episodes: int, folder: Path) -> None:
        super().__init__(f"{kept:,} of {episodes:,} episodes collected, kept in {folder}")
        self.kept, self.episodes, self.folder = kept, episodes, folder


@dataclass(frozen=True)
class _Keeping:
    folder: Path
    should_stop: Callable[[float], bool] | None
    on_progress: Callable[[int, int], None] | None = None


_KEEPING: contextvars.ContextVar[_Keeping | None] = contextvars.ContextVar("keeping", default=None)


@contextlib.contextmanager
def keeping_chunks(
    folder: Path,
    should_stop: Callable[[float], bool] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> Iterator[None]:
    """Within it, `run_in_chunks` keeps each finished chunk in `folder` (one folder per
    collection: its name must say which) and loads the ones already there; with `should_stop`
    (asked after each chunk with that chunk's seconds) it may stop early (`CollectionStopped`);
    `on_progress` is told (episodes kept, episodes in all) after each chunk."""
    token = _KEEPING.set(_Keeping(Path(folder), should_stop, on_progress))
    try:
        yield
    finally:
        _KEEPING.reset(token)


def kept_episodes(folder: Path) -> int:
    """How many episodes the kept chunks in `folder` hold (0 if none; by their names)."""
    if not folder.is_dir():
        return 0
    total = 0
    for path in folder.glob("*.pkl"):
        first, last, _ = path.stem.split("-")
        total += int(last) - int(first) + 1
    return total


def _chunk_stem(indices: Sequence[int]) -> str:
    """The first and last episode of a chunk, as its file names begin (`kept_episodes` reads it)."""
    return f"{indices[0]:07d}-{indices[-1]:07d}"


def _chunk_name(indices: Sequence[int], digest: str) -> str:
    return _chunk_stem(indices) + f"-{digest[:16]}.pkl"


def _load_chunk(folder: Path, indices: Sequence[int]) -> list[Any] | None:
    """A kept chunk's results, or None where there is none or it does not match its checksum
    (then it is deleted, to be run again)."""
    for path in folder.glob(_chunk_stem(indices) + "-*.pkl"):
        data = path.read_bytes()
        if _chunk_name(indices, hashlib.sha256(data).hexdigest()) == path.name:
            return list(pickle.loads(data))
        path.unlink()
    return None


def _load_kept(folder: Path, index_lists: Sequence[Sequence[int]]) -> dict[int, list[Any]]:
    """The kept chunks' results, by chunk number (those not kept, or corrupt, left out)."""
    parts = {}
    for i, indices in enumerate(index_lists):
        loaded = _load_chunk(folder, indices)
        if loaded is not None:
            parts[i] = loaded
    return parts


def _save_chunk(folder: Path, indices: Sequence[int], part: list[Any]) -> None:
    data = pickle.dumps(part, protocol=pickle.HIGHEST_PROTOCOL)
    folder.mkdir(parents=True, exist_ok=True)
    final = folder / _chunk_name(indices, hashlib.sha256(data).hexdigest())
    partial = final.with_suffix(".partial")
    partial.write_bytes(data)
    os.replace(partial, final)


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
    index_lists = list(chunks(episodes, size))
    keeping = _KEEPING.get()
    parts: dict[int, list[T]] = {} if keeping is None else _load_kept(keeping.folder, index_lists)
    pending = [i for i in range(len(index_lists)) if i not in parts]
    jobs = [job_args(index_lists[i]) for i in pending]
    from tqdm import tqdm

    bar = tqdm(total=episodes, desc=desc, unit="ep", disable=not progress)
    bar.update(sum(len(index_lists[i]) for i in parts))
    try:
        with contextlib.ExitStack() as stack:
            if workers <= 1:
                done: Iterator[list[T]] = map(run_chunk, jobs)
            else:
                pool = stack.enter_context(mp.get_context("spawn").Pool(workers))
                done = pool.imap(run_chunk, jobs)
            started = time.monotonic()
            for i, part in zip(pending, done, strict=False):
                parts[i] = part
                bar.update(len(index_lists[i]))
                if keeping is None:
                    continue
                _save_chunk(keeping.folder, index_lists[i], part)
                seconds, started = time.monotonic() - started, time.monotonic()
                if keeping.on_progress is not None:
                    keeping.on_progress(sum(len(index_lists[j]) for j in parts), episodes)
                if (
                    len(parts) < len(index_lists)
                    and keeping.should_stop
                    and keeping.should_stop(seconds)
                ):
                    kept = sum(len(index_lists[j]) for j in parts)
                    raise CollectionStopped(kept, episodes, keeping.folder)
    finally:
        bar.close()
    return [result for i in range(len(index_lists)) for result in parts[i]]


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
