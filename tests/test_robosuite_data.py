"""The "robosuite" data family: scripted lift, place and stack on a table of randomly placed cubes,
seeded per episode, in the tasks' observation layout, replayable from each episode's reset seed."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.datasets.families import get_data_family
from benchmark.tasks.robosuite import data
from benchmark.tasks.robosuite.controllers import object_position
from benchmark.tasks.robosuite.tasks import OBS_DIM, TABLE_TOP
from tests.helpers import collected_twice

pytest.importorskip("robosuite")


def test_collection_is_seeded_per_episode_and_replays_from_its_reset_seed():
    family = get_data_family("robosuite")
    first = collected_twice(family, 3, 5)
    assert family.replay_start is not None
    for episode in first.episodes:
        assert episode.observations.shape[1] == OBS_DIM and np.all(np.abs(episode.actions) <= 1.0)
        env, reset_seed, limit = family.replay_start(5, episode.index, episode.controller)
        obs, _ = env.reset(seed=reset_seed)
        np.testing.assert_allclose(obs, episode.observations[0], atol=1e-6)
        assert limit == data.episode_limit(episode.controller)


def test_the_scene_places_its_cubes_across_a_wider_square_than_the_tasks():
    env = data.RobosuiteEnv("Stack", ("cubeA", "cubeB"), 10, placement=data.CUBE_PLACEMENT)
    offsets = []
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        for slot in (0, 1):
            offsets.append(object_position(obs, slot)[:2] - np.array(TABLE_TOP[:2]))
    spread = np.abs(np.array(offsets))
    assert spread.max() <= 0.12 + 1e-9
    assert spread.max() > 0.08, "Stack's own sampler stays within 8 cm; the scene must go wider"


def test_noiseless_controllers_reach_their_goals_in_at_least_nine_of_ten_episodes():
    demos = data.collect_demonstrations(10, 1000, noise=False, workers=1, progress=False)
    by_controller = demos.metadata["by_controller"]
    solved = sum(counts["successes"] for counts in by_controller.values())
    assert solved >= 9, by_controller
    assert len({ep.controller for ep in demos.episodes}) >= 3, "seed 1000 mixes the controllers"


def test_noiseless_insertion_puts_the_nut_on_its_peg_in_at_least_six_of_eight_episodes():
    """(The first 26 insertions of seed 1000: 22 succeed; the rest jam halfway down the peg.)"""
    insert = data.CONTROLLERS.index("nut-peg/insert")
    indices = [i for i in range(200) if data._episode_draws(1000, i)[1] == insert][:8]
    episodes = [data.run_episode(1000, i, noise=False) for i in indices]
    assert sum(episode.success for episode in episodes) >= 6, [len(e.actions) for e in episodes]
    first = episodes[0].observations[0]
    assert not object_position(first, 1).any(), "the nut scene has one object: slot 1 stays empty"


def _first_episodes(seed: int, controller: str, count: int) -> list[int]:
    index = data.CONTROLLERS.index(controller)
    return [i for i in range(400) if data._episode_draws(seed, i)[1] == index][:count]


def test_noisy_place_stack_and_insertion_mostly_reach_their_goals():
    """A regression guard on a fixed sample, not the measurement (docs/long-horizon.md has the
    rates over 100+ episodes): with the proportional hand and no centring on the way down, 1 of
    these 12 noisy episodes reached its goal."""
    controllers = ("one-cube/place", "two-cubes/place", "two-cubes/stack", "nut-peg/insert")
    solved = {
        name: [data.run_episode(0, i, noise=True).success for i in _first_episodes(0, name, 3)]
        for name in controllers
    }
    assert sum(sum(runs) for runs in solved.values()) >= 9, solved
    assert all(any(runs) for runs in solved.values()), solved
