"""The task families keep the env contract of `benchmark.tasks.base`; the registry finds them."""

from __future__ import annotations

import json
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from algorithms.plugins import UnknownNameError
from benchmark.tasks import get_task, task_names
from benchmark.tasks.gym_tasks import (
    PENDULUM_RANDOM_RETURN,
    UnsupportedEnvError,
    random_policy_return,
)
from benchmark.tasks.metaworld_tasks import HORIZON, expert_policy, metaworld_task_names

METAWORLD = ["metaworld/reach-v3", "metaworld/pick-place-v3", "metaworld/assembly-v3"]
TASKS = ["gym/Pendulum-v1", *METAWORLD]


def _actions(env: gym.Env[Any, Any], n: int, seed: int = 0) -> list[Any]:
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


@pytest.mark.parametrize("name", TASKS)
def test_check_env(name: str) -> None:
    env = get_task(name).make_env()
    assert isinstance(env.observation_space, gym.spaces.Box)
    assert isinstance(env.action_space, gym.spaces.Box)
    with warnings.catch_warnings():
        # infinite observation bounds and "the env is wrapped" are warnings, not failures
        warnings.simplefilter("ignore", UserWarning)
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("name", TASKS)
def test_reset_seed_alone_determines_the_start(name: str) -> None:
    spec = get_task(name)
    env, fresh = spec.make_env(), spec.make_env()
    first, _ = env.reset(seed=5)
    first = first.copy()
    actions = _actions(env, 30)
    trajectory = [env.step(a)[0].copy() for a in actions]
    for a in _actions(env, 50, seed=1):  # leave the env somewhere else
        env.step(a)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    other, _ = fresh.reset(seed=5)
    np.testing.assert_array_equal(first, other)
    # the same actions from the same start give the same steps, on the used and the fresh env
    for e in (env, fresh):
        e.reset(seed=5)
        for a, expected in zip(actions, trajectory, strict=True):
            np.testing.assert_array_equal(e.step(a)[0], expected)
    starts = {fresh.reset(seed=s)[0].tobytes() for s in range(10)}
    assert len(starts) >= 5, "different seeds should mostly give different starts"


@pytest.mark.parametrize("name", METAWORLD)
def test_metaworld_variation_comes_from_the_seed(name: str) -> None:
    env = get_task(name).make_env()
    variations = [env.reset(seed=s)[1]["task_variation"] for s in range(20)]
    assert variations == [env.reset(seed=s)[1]["task_variation"] for s in range(20)]
    assert len(set(variations)) > 5
    # unseeded resets continue one reproducible sequence
    env.reset(seed=3)
    sequence = [env.reset()[1]["task_variation"] for _ in range(5)]
    env.reset(seed=3)
    assert sequence == [env.reset()[1]["task_variation"] for _ in range(5)]


@pytest.mark.parametrize("name", TASKS)
def test_truncates_at_the_horizon_and_never_terminates(name: str) -> None:
    spec = get_task(name)
    env = spec.make_env()
    env.reset(seed=0)
    for step, action in enumerate(_actions(env, spec.horizon), start=1):
        _, _, terminated, truncated, info = env.step(action)
        assert not terminated
        assert truncated == (step == spec.horizon)
        if name.startswith("metaworld/"):
            assert info["success"] in (0, 1)
    assert step == spec.horizon


@pytest.mark.filterwarnings("ignore:Constant\\(s\\) may be too high:UserWarning")
def test_metaworld_success_does_not_end_the_episode() -> None:
    """MetaWorld's scripted reach expert succeeds; the episode still runs to 500 steps."""
    env = get_task("metaworld/reach-v3").make_env()
    policy = expert_policy("metaworld/reach-v3")
    obs, _ = env.reset(seed=0)
    successes = []
    for step in range(1, HORIZON + 1):
        obs, _, terminated, truncated, info = env.step(policy.get_action(obs))
        successes.append(bool(info["success"]))
        assert not terminated
        assert truncated == (step == HORIZON)
    assert any(successes)
    assert successes[-1]


def test_pendulum_normalisation_is_the_measured_random_return() -> None:
    score = get_task("gym/Pendulum-v1").score
    assert score is not None and score.kind == "return"
    assert score.low == PENDULUM_RANDOM_RETURN and score.high == 0.0
    mean, _ = random_policy_return("Pendulum-v1", episodes=100, seed=0)
    assert mean == pytest.approx(PENDULUM_RANDOM_RETURN, abs=1e-3)
    assert score.normalise(mean, 0.0) == pytest.approx(0.0, abs=1e-5)
    assert score.normalise(0.0, 0.0) == 1.0


def test_every_mt1_task_is_registered() -> None:
    names = task_names()
    mt1 = metaworld_task_names()
    assert len(mt1) == 50
    assert {f"metaworld/{t}" for t in mt1} <= set(names)
    assert {n for n in names if n.startswith("metaworld/")} == {f"metaworld/{t}" for t in mt1}
    spec = get_task("metaworld/assembly-v3")
    assert spec.horizon == 500
    assert spec.score is not None and spec.score.kind == "success"


def test_unknown_names_suggest_close_ones() -> None:
    with pytest.raises(UnknownNameError) as caught:
        get_task("metaworld/reech-v3")
    assert "metaworld/reach-v3" in caught.value.suggestions
    assert "metaworld/reach-v3" in str(caught.value)
    with pytest.raises(UnknownNameError) as caught:
        get_task("gym/NotAnEnv-v0")
    assert "gym/NotAnEnv-v0" in str(caught.value)
    with pytest.raises(UnknownNameError) as caught:
        get_task("gym/Pendulum-v0")
    assert "gym/Pendulum-v1" in caught.value.suggestions


def test_gym_resolver_builds_and_refuses() -> None:
    spec = get_task("gym/Reacher-v5")
    assert spec.horizon == 50 and spec.score is None
    assert get_task("gym/Reacher-v5") is spec
    with pytest.raises(UnsupportedEnvError, match="Discrete"):
        get_task("gym/CartPole-v1")
    with pytest.raises(UnsupportedEnvError, match="no time limit"):
        get_task("gym/Blackjack-v1")
    with pytest.raises(UnsupportedEnvError, match="metaworld/"):
        get_task("gym/Meta-World/MT1")


def test_metadata_is_json() -> None:
    for name in task_names():
        metadata = get_task(name).metadata()
        assert json.loads(json.dumps(metadata)) == metadata
        assert metadata["name"] == name
