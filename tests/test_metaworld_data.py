"""The "metaworld" data family: demonstrations from MetaWorld's own experts on tasks other than the
downstream ones, seeded per episode, and the experts good enough to learn skills from."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.datasets.families import get_data_family
from benchmark.datasets.format import Episode
from benchmark.tasks import get_task
from benchmark.tasks.metaworld_data import (
    OBS_LIMIT,
    WEAK_EXPERTS,
    dataset_key,
    kept_episode,
    run_episode,
    source_tasks,
)
from benchmark.tasks.metaworld_tasks import DOWNSTREAM_TASKS, expert_policy, make_metaworld_env
from tests.helpers import collected_twice


def test_skills_of_a_downstream_task_never_come_from_its_own_demonstrations():
    sources = set(source_tasks())
    assert sources and not sources & set(DOWNSTREAM_TASKS) and not sources & set(WEAK_EXPERTS)
    for task in DOWNSTREAM_TASKS:
        assert get_task(f"metaworld/{task}").data_family == "metaworld"
    assert get_task("metaworld/reach-v3").data_family is None  # a source task, not a downstream one


def test_collection_is_seeded_per_episode_and_replays_from_its_reset_seed():
    family = get_data_family("metaworld")
    first = collected_twice(family, 6, 3)
    episode = first.episodes[0]
    assert family.replay_start is not None
    _, reset_seed, _ = family.replay_start(3, episode.index, episode.controller)
    task = source_tasks()[episode.controller]
    obs, _ = make_metaworld_env(task).reset(seed=reset_seed)  # a fresh env, not the cached one
    np.testing.assert_allclose(obs, episode.observations[0], atol=1e-6)
    assert np.all(np.abs(episode.actions) <= 1.0)


@pytest.mark.parametrize("task", ["door-open-v3", "door-close-v3", "reach-v3"])
def test_an_expert_leaves_the_observation_it_is_given_unchanged(task):
    # MetaWorld's own door-open and door-close experts shift the door position in their argument.
    env, expert = make_metaworld_env(task), expert_policy(task)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        before = obs.copy()
        action = expert.get_action(obs)
        np.testing.assert_array_equal(obs, before)
        obs, *_ = env.step(np.clip(action, -1, 1).astype(np.float32))


def test_a_door_demonstrations_first_observation_is_the_one_its_reset_seed_gives():
    family = get_data_family("metaworld")
    assert family.replay_start is not None
    demos = family.collect(5, 1000, noise=False, workers=1, progress=False)
    door = [ep for ep in demos.episodes if source_tasks()[ep.controller] == "door-open-v3"]
    assert door, "seed 1000's fifth episode is a door-open one"
    env, reset_seed, _ = family.replay_start(1000, door[0].index, door[0].controller)
    obs, _ = env.reset(seed=reset_seed)
    np.testing.assert_allclose(obs, door[0].observations[0], atol=1e-6)


@pytest.mark.parametrize("task", DOWNSTREAM_TASKS)
def test_metaworlds_expert_solves_at_least_nine_in_ten_noiseless_episodes(task):
    env, expert = make_metaworld_env(task), expert_policy(task)
    solved = 0
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        for _ in range(500):
            obs, _, _, _, info = env.step(np.clip(expert.get_action(obs), -1, 1))
            if info["success"]:
                solved += 1
                break
    assert solved >= 9, f"{task}: {solved}/10"


def test_an_episode_whose_object_leaves_the_scene_is_dropped_and_the_rule_is_in_the_key():
    """A diverged simulation (an object at hundreds of units, as one peg-unplug-side episode of
    the 10,000 of collector version 2) is not kept; an episode inside the scene is; the rule is
    part of the dataset's content address."""
    observations = np.zeros((50, 39), dtype=np.float32)
    observations[:, 4:7] = 0.6
    inside = Episode(0, 32, False, observations, np.zeros((50, 4), dtype=np.float32))
    assert kept_episode(inside)
    diverged = observations.copy()
    diverged[30:, 4] = 677.0
    assert not kept_episode(Episode(1, 32, False, diverged, inside.actions))
    short = Episode(2, 0, True, observations[:11], inside.actions[:11])
    assert not kept_episode(short)  # too short for a window plus a step, as before
    assert dataset_key(10, 0)["drop_episodes_with_obs_beyond"] == OBS_LIMIT


def test_noisy_expert_episodes_mostly_reach_their_goals():
    """A regression guard on a fixed sample, not the measurement (docs/long-horizon.md: 4,215 of
    4,300 noisy episodes of seed 0, 98%): the first 12 noisy episodes of seed 0, of 10 source
    tasks, all succeed on this commit; fewer than 10 would mean the noise or the experts broke."""
    envs: dict[str, object] = {}
    episodes = [run_episode(envs, 0, index, noise=True) for index in range(12)]
    assert len({episode.controller for episode in episodes}) >= 8
    assert sum(episode.success for episode in episodes) >= 10, [e.success for e in episodes]
