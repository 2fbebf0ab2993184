"""The "metaworld" data family: task-agnostic demonstrations from MetaWorld's own scripted experts.

The skills of the MetaWorld downstream tasks (`DOWNSTREAM_TASKS`: the hard and very hard tasks)
are learned from demonstrations of *other* MetaWorld tasks (`SOURCE_TASKS`), so a skill model
never saw the task it is used on. All MetaWorld v3 tasks share one 39-d observation layout (hand
position, gripper opening, two objects' positions and quaternions, the previous frame's copy of
those, the goal) and one 4-d action (xyz in 1 cm units, gripper), so one model serves them all.

Per episode `i` of a dataset with seed `s`, the generator `episode_rng(s, i)` draws the source task
(uniformly), the env's reset seed (which fixes MetaWorld's task variation: see
`benchmark.tasks.metaworld_tasks`) and ReSkill's Perlin action noise (on xyz, none on the gripper,
in the env's action units; a MetaWorld action unit is 1 cm where a Fetch one is 5 cm, so the same
noise moves the hand a fifth as far). Each step stores the observation (float32) and the action the
env executed (expert + noise, clipped to [-1, 1]); the episode stops at the task's first success
or at the 500-step horizon; episodes of 11 steps or fewer are dropped (sub-sequence length 10).
Same arguments, byte-identical files, whatever the number of workers.

Source tasks leave out, beside the downstream ones, the tasks whose experts solve fewer than 90% of
episodes without noise (`WEAK_EXPERTS`, measured with `scripts/measure_scripted_policies.py
metaworld --episodes 10`: peg-insert-side 7/10, soccer 7/10; every other task 9/10 or 10/10).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from benchmark.datasets.collection import (
    episode_rng,
    record_until_success,
    run_in_chunks,
    scripted_demonstrations,
)
from benchmark.datasets.families import DataFamily, register_data_family
from benchmark.datasets.format import Demonstrations, Episode
from benchmark.tasks.metaworld_tasks import (
    DATA_FAMILY,
    DOWNSTREAM_TASKS,
    HORIZON,
    MT1_SEED,
    TASK_VERSION,
    expert_policy,
    make_metaworld_env,
    metaworld_task_names,
)
from benchmark.tasks.reskill import controllers as reskill_noise

COLLECTOR_VERSION = "3"
"""3: an episode whose observation leaves the scene is dropped (`OBS_LIMIT`). 2: the door-open
and door-close experts no longer shift the stored observation's door position (version 1 stored
the position their own `_desired_pos` had edited in place)."""
DEFAULT_EPISODES = 40_000
"""As ReSkill's block data (and the skill presets' `dataset_episodes`); no paper fixes a number
for this setting. About 6 h of collection on one core; `suites/metaworld-short.yaml` uses 10,000."""
SUBSEQ_LEN = 10
OBS_DIM, ACTION_DIM = 39, 4
OBS_LIMIT = 10.0
"""An episode with an observation entry beyond ±OBS_LIMIT is dropped: MetaWorld's scene lies
within about a metre of the origin, and an object that leaves it (a diverged simulation: one
peg-unplug-side episode of version 2's 10,000 reached 1,409) makes every minibatch holding one of
its windows an outlier for the skill models' BatchNorm (docs/long-horizon.md)."""
WEAK_EXPERTS = ("peg-insert-side-v3", "soccer-v3")
"""Tasks whose MetaWorld expert solves fewer than 90% of noiseless episodes (module docstring)."""


def source_tasks() -> tuple[str, ...]:
    """The tasks demonstrations come from: every MT1 task but downstream and weak-expert ones."""
    left_out = set(DOWNSTREAM_TASKS) | set(WEAK_EXPERTS)
    return tuple(task for task in metaworld_task_names() if task not in left_out)


def _episode_draws(seed: int, index: int) -> tuple[np.random.Generator, int, int]:
    """Episode `index`'s first draws, in order: its source task (an index into `source_tasks()`)
    and its reset seed; the generator goes on to draw the noise."""
    rng = episode_rng(seed, index)
    which = int(rng.integers(len(source_tasks())))
    return rng, which, int(rng.integers(2**31 - 1))


def run_episode(envs: dict[str, Any], seed: int, index: int, noise: bool) -> Episode:
    """One expert episode (see the module docstring). `envs` caches one env per source task; the
    episode's controller index is its task's position in `source_tasks()`."""
    rng, which, env_seed = _episode_draws(seed, index)
    tasks = source_tasks()
    added = reskill_noise.action_noise(rng, HORIZON) if noise else np.zeros((HORIZON, ACTION_DIM))
    if tasks[which] not in envs:
        envs[tasks[which]] = make_metaworld_env(tasks[which])
    expert = expert_policy(tasks[which])
    return record_until_success(
        envs[tasks[which]], expert.get_action, added, env_seed, index, which
    )


@functools.cache
def _env(task: str) -> Any:
    """One env per source task and process (for the replay check)."""
    return make_metaworld_env(task)


def replay_start(seed: int, index: int, controller: int) -> tuple[Any, int, int]:
    """The env of demonstration `index`'s source task, its reset seed, and the horizon."""
    _, _, env_seed = _episode_draws(seed, index)
    return _env(source_tasks()[controller]), env_seed, HORIZON


def _run_chunk(args: tuple[int, list[int], bool]) -> list[Episode]:
    seed, indices, noise = args
    envs: dict[str, Any] = {}
    return [run_episode(envs, seed, index, noise) for index in indices]


def dataset_key(episodes: int, seed: int, noise: bool = True) -> dict[str, Any]:
    """Everything that determines a dataset (the artifact's content address)."""
    return {
        "kind": "metaworld-expert-demos",
        "collector_version": COLLECTOR_VERSION,
        "family": DATA_FAMILY,
        "task_version": TASK_VERSION,
        "mt1_seed": MT1_SEED,
        "controllers": list(source_tasks()),  # each source task's expert, by the task's name
        "episodes": int(episodes),
        "seed": int(seed),
        "noise": reskill_noise.noise_key(noise),
        "drop_episodes_up_to_steps": SUBSEQ_LEN + 1,
        "drop_episodes_with_obs_beyond": OBS_LIMIT,
    }


def kept_episode(episode: Episode) -> bool:
    """Whether a collected episode goes into the dataset: longer than a skill window plus one
    step, and every observation inside the scene (`OBS_LIMIT`)."""
    inside = float(np.abs(episode.observations).max(initial=0.0)) <= OBS_LIMIT
    return len(episode.actions) > SUBSEQ_LEN + 1 and inside


def collect_demonstrations(
    episodes: int, seed: int, *, noise: bool, workers: int, progress: bool
) -> Demonstrations:
    """The kept episodes and their metadata: counts and successes per source task."""
    results = run_in_chunks(
        _run_chunk, lambda indices: (seed, indices, noise), episodes, workers, "metaworld demos",
        progress,
    )  # fmt: skip
    kept = [ep for ep in results if kept_episode(ep)]
    return scripted_demonstrations(
        kept,
        episodes,
        source_tasks(),
        (OBS_DIM, ACTION_DIM),
        (
            "MetaWorld's 39-d observation before each action",
            "expert action + noise, clipped to [-1, 1] (what the env executed)",
        ),
        "MetaWorld 3.1.1's scripted policies (metaworld.policies) on source_tasks()",
    )


register_data_family(
    DataFamily(
        name=DATA_FAMILY,
        collect=collect_demonstrations,
        dataset_key=dataset_key,
        default_episodes=DEFAULT_EPISODES,
        default_episodes_note="as ReSkill's block data",
        source="MetaWorld",
        collector=(
            "MetaWorld's scripted experts on the MT1 tasks other than the downstream ones, with "
            "ReSkill's Perlin action noise"
        ),
        replay_start=replay_start,
    )
)
