"""Demonstration datasets of ReSkill's scripted controllers (`data/collect_demos.py`), as artifacts.

Per episode `i` of a dataset with seed `s`, a generator seeded by `SeedSequence(s, spawn_key=(i,))`
draws the env's reset seed, the controller (blocks: pick-and-place or push, at random; hook: the
hook
controller) and the Perlin noise. Each step stores the observation (observation + goal, float32)
and the
action (controller output + noise, unclipped, as the original stores it); the episode stops when the
controller reports success or at the horizon; episodes of 11 steps or fewer are dropped
(sub-sequence
length 10). The result depends on (family, episodes, seed, noise) only, not on the number of
workers:
same arguments, byte-identical files.

Files: `observations.npy` (steps × obs_dim float32), `actions.npy` (steps × 4 float32),
`episode_bounds.npy` (kept episodes × 2 int64, [start, end) rows into the step arrays),
`episode_info.npy` (kept episodes × 3 int64: episode index, controller index, controller success),
`metadata.json`.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.tasks.reskill import controllers as ctl
from benchmark.tasks.reskill.tasks import DATA_TASKS, TASK_CLASSES, VERSION

COLLECTOR_VERSION = "1"
DEFAULT_EPISODES = 40_000
"""ReSkill's README collects 40,000 trajectories."""
SUBSEQ_LEN = 10
"""Episodes of SUBSEQ_LEN + 1 steps or fewer are dropped."""
FAMILIES = tuple(DATA_TASKS)


@dataclass
class Episode:
    index: int
    controller: int
    success: bool
    observations: np.ndarray
    actions: np.ndarray


def episode_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def run_episode(env: Any, family: str, seed: int, index: int, noise: bool = True) -> Episode:
    """One scripted episode (see the module docstring)."""
    rng = episode_rng(seed, index)
    env_seed = int(rng.integers(2**31 - 1))
    names = ctl.FAMILY_CONTROLLERS[family]
    which = int(rng.integers(len(names)))
    controller = ctl.CONTROLLERS[names[which]]
    horizon = env.horizon
    added = ctl.action_noise(rng, horizon) if noise else np.zeros((horizon, 4))
    obs, _ = env.reset(seed=env_seed)
    observations = np.empty((horizon, obs.shape[0]), dtype=np.float32)
    actions = np.empty((horizon, 4), dtype=np.float32)
    success = False
    n = 0
    for t in range(horizon):
        action, success = controller(obs)
        action = action + added[t]
        observations[t] = obs
        actions[t] = action
        n = t + 1
        obs, _, _, _, _ = env.step(action)
        if success:
            break
    return Episode(index, which, bool(success), observations[:n], actions[:n])


def _run_chunk(args: tuple[str, int, list[int], bool]) -> list[Episode]:
    family, seed, indices, noise = args
    env = TASK_CLASSES[DATA_TASKS[family]]()
    return [run_episode(env, family, seed, i, noise) for i in indices]


def _chunks(episodes: int, size: int) -> Iterator[list[int]]:
    for start in range(0, episodes, size):
        yield list(range(start, min(start + size, episodes)))


def dataset_key(family: str, episodes: int, seed: int, noise: bool = True) -> dict[str, Any]:
    """Everything that determines a dataset (the artifact's content address)."""
    if family not in DATA_TASKS:
        raise ValueError(f"unknown dataset family {family!r}; choose from {', '.join(FAMILIES)}")
    task = DATA_TASKS[family]
    return {
        "kind": "reskill-demos",
        "collector_version": COLLECTOR_VERSION,
        "family": family,
        "task": task,
        "task_version": VERSION,
        "episodes": int(episodes),
        "seed": int(seed),
        "controllers": list(ctl.FAMILY_CONTROLLERS[family]),
        "noise": (
            {
                "kind": "perlin-1d",
                "octaves": ctl.NOISE_OCTAVES,
                "step_divisor": ctl.NOISE_STEP_DIVISOR,
                "scale": ctl.NOISE_SCALE,
                "axes": "xyz (none on the gripper)",
            }
            if noise
            else None
        ),
        "drop_episodes_up_to_steps": SUBSEQ_LEN + 1,
    }


def generate(
    family: str,
    episodes: int,
    seed: int,
    workers: int = 1,
    noise: bool = True,
    progress: bool = True,
) -> list[Episode]:
    """All kept episodes, in episode order."""
    chunk = max(1, min(50, episodes // max(1, 4 * workers) or 1))
    jobs = [(family, seed, idx, noise) for idx in _chunks(episodes, chunk)]
    from tqdm import tqdm

    bar = tqdm(total=episodes, desc=f"reskill {family} demos", unit="ep", disable=not progress)
    results: list[Episode] = []
    try:
        if workers <= 1:
            for job in jobs:
                part = _run_chunk(job)
                results.extend(part)
                bar.update(len(part))
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                for part in pool.imap(_run_chunk, jobs):
                    results.extend(part)
                    bar.update(len(part))
    finally:
        bar.close()
    return [ep for ep in results if len(ep.actions) > SUBSEQ_LEN + 1]


def write_dataset(folder: Path, key: dict[str, Any], kept: list[Episode]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    lengths = np.array([len(ep.actions) for ep in kept], dtype=np.int64)
    ends = np.cumsum(lengths)
    bounds = np.stack([ends - lengths, ends], axis=1) if len(kept) else np.zeros((0, 2), np.int64)
    obs_dim = TASK_CLASSES[key["task"]].obs_dim
    obs = (
        np.concatenate([ep.observations for ep in kept])
        if kept
        else np.zeros((0, obs_dim), np.float32)
    )
    act = np.concatenate([ep.actions for ep in kept]) if kept else np.zeros((0, 4), np.float32)
    info = np.array(
        [[ep.index, ep.controller, int(ep.success)] for ep in kept], dtype=np.int64
    ).reshape(-1, 3)
    np.save(folder / "observations.npy", np.ascontiguousarray(obs, dtype=np.float32))
    np.save(folder / "actions.npy", np.ascontiguousarray(act, dtype=np.float32))
    np.save(folder / "episode_bounds.npy", bounds.astype(np.int64))
    np.save(folder / "episode_info.npy", info)
    by_controller = {
        name: {
            "episodes": int((info[:, 1] == i).sum()),
            "successes": int(((info[:, 1] == i) & (info[:, 2] == 1)).sum()),
        }
        for i, name in enumerate(key["controllers"])
    }
    meta = {
        **key,
        "episodes_kept": len(kept),
        "episodes_dropped": key["episodes"] - len(kept),
        "steps": int(lengths.sum()),
        "obs_dim": int(obs_dim),
        "action_dim": 4,
        "by_controller": by_controller,
        "files": {
            "observations.npy": "float32 (steps, obs_dim): observation + goal before each action",
            "actions.npy": "float32 (steps, 4): controller action + noise, unclipped",
            "episode_bounds.npy": "int64 (episodes, 2): [start, end) step rows per kept episode",
            "episode_info.npy": "int64 (episodes, 3): episode index, controller index, success",
        },
        "source": "ReSkill data/collect_demos.py and utils/controllers/*.py (krishanrana/reskill)",
    }
    (folder / "metadata.json").write_text(json.dumps(meta, sort_keys=True, indent=2) + "\n")


def collect(
    family: str,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    workers: int = 1,
    out_dir: Path | str = "artifacts",
    noise: bool = True,
    progress: bool = True,
) -> Path:
    """Build (or find) the dataset artifact under `out_dir` (an artifact store root); return its
    folder."""
    from benchmark.artifacts import ArtifactStore

    key = dataset_key(family, episodes, seed, noise)

    def build(tmp: Path) -> None:
        kept = generate(family, episodes, seed, workers, noise, progress)
        write_dataset(tmp, key, kept)

    return ArtifactStore(Path(out_dir)).get_or_build("datasets", key, build)


def load(folder: Path | str) -> dict[str, Any]:
    """A dataset's arrays and metadata."""
    folder = Path(folder)
    out: dict[str, Any] = {
        name: np.load(folder / f"{name}.npy")
        for name in ("observations", "actions", "episode_bounds", "episode_info")
    }
    out["metadata"] = json.loads((folder / "metadata.json").read_text())
    return out
