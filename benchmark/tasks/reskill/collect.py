"""ReSkill's demonstration data (`data/collect_demos.py`): the "blocks" and "hook" data families.

Per episode `i` of a dataset with seed `s`, a generator seeded by `SeedSequence(s, spawn_key=(i,))`
draws the env's reset seed, the controller (blocks: pick-and-place or push, at random; hook: the
hook controller) and the Perlin noise. Each step stores the observation (observation + goal,
float32) and the action (controller output + noise, unclipped, as the original stores it); the
episode stops when the controller reports success or at the horizon; episodes of 11 steps or fewer
are dropped (sub-sequence length 10). The result depends on (family, episodes, seed, noise) only,
not on the number of workers: same arguments, byte-identical files (`benchmark.datasets.format`;
`episode_info.npy`'s controller index counts in `FAMILY_CONTROLLERS[family]`).

Importing this module registers both families (`benchmark.datasets.families`); the dataset
artifact stage (`benchmark.artifacts.datasets`) collects them.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from benchmark.datasets.collection import episode_rng, run_in_chunks, scripted_demonstrations
from benchmark.datasets.families import DataFamily, register_data_family
from benchmark.datasets.format import Demonstrations, Episode
from benchmark.tasks.reskill import controllers as ctl
from benchmark.tasks.reskill.tasks import DATA_TASKS, TASK_CLASSES, VERSION

COLLECTOR_VERSION = "1"
DEFAULT_EPISODES = 40_000
"""ReSkill's README collects 40,000 trajectories."""
SUBSEQ_LEN = 10
"""Episodes of SUBSEQ_LEN + 1 steps or fewer are dropped."""
FAMILIES = tuple(DATA_TASKS)
ACTION_DIM = 4


def run_episode(env: Any, family: str, seed: int, index: int, noise: bool = True) -> Episode:
    """One scripted episode (see the module docstring)."""
    rng = episode_rng(seed, index)
    env_seed = int(rng.integers(2**31 - 1))
    names = ctl.FAMILY_CONTROLLERS[family]
    which = int(rng.integers(len(names)))
    controller = ctl.CONTROLLERS[names[which]]
    horizon = env.horizon
    added = ctl.action_noise(rng, horizon) if noise else np.zeros((horizon, ACTION_DIM))
    obs, _ = env.reset(seed=env_seed)
    observations = np.empty((horizon, obs.shape[0]), dtype=np.float32)
    actions = np.empty((horizon, ACTION_DIM), dtype=np.float32)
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
        "noise": ctl.noise_key(noise),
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
    results = run_in_chunks(
        _run_chunk,
        lambda indices: (family, seed, indices, noise),
        episodes,
        workers,
        f"reskill {family} demos",
        progress,
    )
    return [ep for ep in results if len(ep.actions) > SUBSEQ_LEN + 1]


def collect_demonstrations(
    family: str, episodes: int, seed: int, *, noise: bool, workers: int, progress: bool
) -> Demonstrations:
    """The family's kept episodes and their metadata (beside the dataset key, which the dataset
    stage adds): counts, per-controller successes, what the files hold."""
    kept = generate(family, episodes, seed, workers, noise, progress)
    return scripted_demonstrations(
        kept,
        episodes,
        ctl.FAMILY_CONTROLLERS[family],
        (TASK_CLASSES[DATA_TASKS[family]].obs_dim, ACTION_DIM),
        ("observation + goal before each action", "controller action + noise, unclipped"),
        "ReSkill data/collect_demos.py and utils/controllers/*.py (krishanrana/reskill)",
    )


@functools.cache
def _data_env(family: str) -> Any:
    """One data-collection env per family and process (for the replay check)."""
    return TASK_CLASSES[DATA_TASKS[family]]()


def replay_start(family: str, seed: int, index: int, controller: int) -> tuple[Any, int, int]:
    """The family's data-collection env, demonstration `index`'s reset seed, and the horizon."""
    env = _data_env(family)
    return env, int(episode_rng(seed, index).integers(2**31 - 1)), int(env.horizon)


for _family in FAMILIES:
    register_data_family(
        DataFamily(
            name=_family,
            collect=functools.partial(collect_demonstrations, _family),
            dataset_key=functools.partial(dataset_key, _family),
            default_episodes=DEFAULT_EPISODES,
            default_episodes_note="as ReSkill",
            source="ReSkill",
            collector=(
                "ReSkill's scripted controllers with Perlin action noise on its data-collection "
                "task"
            ),
            replay_start=functools.partial(replay_start, _family),
        )
    )
