"""The robosuite env's fast step is robosuite's step bit for bit: the same simulation state,
observations, rewards and success at every policy step, through the scripted controllers' grasps
(Lift, Stack, NutAssemblySquare), under random actions (PickPlaceCan) and across resets; a
configuration it does not reproduce is named, and the env falls back to robosuite's own step."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from benchmark.tasks.robosuite import substeps
from benchmark.tasks.robosuite.controllers import CONTROLLERS
from benchmark.tasks.robosuite.substeps import FastStep, unsupported
from benchmark.tasks.robosuite.tasks import RobosuiteEnv, make_robosuite_env

pytest.importorskip("robosuite")

STATE = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time")


def _env(env_name: str) -> RobosuiteEnv:
    env = make_robosuite_env(env_name).unwrapped
    assert isinstance(env, RobosuiteEnv)
    return env


def _assert_same_step(
    robosuite_env: RobosuiteEnv, fast_env: RobosuiteEnv, action: np.ndarray
) -> None:
    """Step both envs with `action` (robosuite's step, the fast one) and compare everything."""
    assert isinstance(fast_env._step, FastStep)
    slow_obs, slow_reward, _, _ = robosuite_env.sim_env.step(action.copy())
    fast_obs, fast_reward, _, _ = fast_env._step(action.copy())
    slow, fast = robosuite_env.sim_env.sim.data._data, fast_env.sim_env.sim.data._data
    for field in STATE:
        assert np.array_equal(getattr(slow, field), getattr(fast, field)), field
    assert slow_reward == fast_reward
    assert robosuite_env.sim_env._check_success() == fast_env.sim_env._check_success()
    assert slow_obs.keys() == fast_obs.keys()
    for key in slow_obs:
        assert np.array_equal(slow_obs[key], fast_obs[key]), key


def _scripted(env_name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The task's scripted controller: reaching, grasping and carrying, with contacts."""
    controller = CONTROLLERS[env_name]
    return lambda obs: controller(obs)[0].astype(np.float64)


@pytest.mark.parametrize("env_name", sorted(CONTROLLERS))  # the others differ only in objects
def test_the_fast_step_is_robosuites_step_bit_for_bit(env_name: str) -> None:
    robosuite_env, fast_env = _env(env_name), _env(env_name)
    policy = _scripted(env_name)
    for seed, steps in ((0, 60), (1, 25)):  # after a reset: robosuite's new controller objects
        obs, _ = robosuite_env.reset(seed=seed)
        fast_obs, _ = fast_env.reset(seed=seed)
        assert np.array_equal(obs, fast_obs)
        for _ in range(steps):
            action = np.clip(policy(obs), -1.0, 1.0)
            _assert_same_step(robosuite_env, fast_env, action)
            obs = fast_env._vector(fast_env.sim_env._get_observations())


def test_random_actions_reproduce_too() -> None:
    robosuite_env, fast_env = _env("PickPlaceCan"), _env("PickPlaceCan")
    for env in (robosuite_env, fast_env):
        env.reset(seed=5)
    for action in np.random.default_rng(5).uniform(-1, 1, (30, 7)):
        _assert_same_step(robosuite_env, fast_env, action)


def test_a_configuration_it_does_not_reproduce_is_named_and_gets_robosuites_step(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    env = _env("Lift")
    assert unsupported(env.sim_env) is None
    env.sim_env.lite_physics = False
    assert unsupported(env.sim_env) == "robosuite's full physics (lite_physics=False)"
    with pytest.raises(ValueError, match="does not reproduce robosuite's full physics"):
        FastStep(env.sim_env)
    monkeypatch.setattr(substeps, "unsupported", lambda sim_env: "another controller")
    fallback = _env("Lift")
    assert fallback._step == fallback.sim_env.step
