"""The `gym/<id>` family: gymnasium's registered envs with Box spaces and a time limit.

Any id in gymnasium's registry resolves (`get_task("gym/Reacher-v5")`): the horizon is the id's
`max_episode_steps`, the env is `gymnasium.make(id)` (its `TimeLimit` reports the horizon as a
truncation), and there is no normalisation. Ids without a time limit, with non-Box observation or
action spaces, that cannot be built here, or whose `reset(seed)` is not deterministic are refused
with `UnsupportedEnvError` saying why; ids gymnasium does not know raise
`algorithms.plugins.UnknownNameError` with suggestions from gymnasium's registry.

A few common ids are registered explicitly, with normalisation where an honest one is known:
low is a uniform-random policy's mean return measured in this repository with
`random_policy_return` (100 episodes, action space seeded with 0, episode i reset with seed i),
high is the reward's upper bound or the best achievable return. The MuJoCo locomotion envs are
registered without normalisation: their returns have no upper bound, and the reference returns
often used for them (D4RL's) were measured on the v2 envs under mujoco-py, not on v5.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box

from algorithms.plugins import UnknownNameError, close_names
from benchmark.tasks import TASKS, register_task
from benchmark.tasks.base import Score, TaskSpec

__all__ = [
    "FAMILY",
    "UnsupportedEnvError",
    "make_gym_env",
    "random_policy_return",
    "resolve_gym_task",
]

FAMILY = "gym"
PREFIX = f"{FAMILY}/"


class UnsupportedEnvError(ValueError):
    """A gymnasium id that exists but does not fit the benchmark's env contract."""


def make_gym_env(env_id: str) -> gym.Env[Any, Any]:
    """`gymnasium.make(env_id)` (with its TimeLimit; the passive env checker off: tests check)."""
    return gym.make(env_id, disable_env_checker=True)


def random_policy_return(env_id: str, episodes: int = 100, seed: int = 0) -> tuple[float, float]:
    """Mean and standard deviation of a uniform-random policy's episode return.

    The action space is seeded once with `seed`; episode `i` is reset with seed `seed + i` and runs
    until it terminates or truncates. This is how the `low` of the explicit entries was measured.
    """
    env = make_gym_env(env_id)
    try:
        env.action_space.seed(seed)
        returns = []
        for episode in range(episodes):
            env.reset(seed=seed + episode)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
    finally:
        env.close()
    return float(np.mean(returns)), float(np.std(returns))


def _check_env(env_id: str) -> None:
    """Raise UnsupportedEnvError unless `env_id` builds, has Box spaces and a seeded reset."""
    observations = []
    for _ in range(2):  # two fresh envs, two resets each
        try:
            env = make_gym_env(env_id)
        except Exception as exc:  # missing dependencies, required kwargs, vector-only ids
            raise UnsupportedEnvError(
                f"gymnasium env {env_id!r} cannot be built here: {type(exc).__name__}: {exc}"
            ) from exc
        try:
            spaces = (("observation", env.observation_space), ("action", env.action_space))
            for role, space in spaces:
                if not isinstance(space, Box):
                    raise UnsupportedEnvError(
                        f"gymnasium env {env_id!r} has a {type(space).__name__} {role} space; the "
                        "benchmark's algorithms need Box observation and action spaces"
                    )
            observations += [env.reset(seed=0)[0], env.reset(seed=0)[0]]
        finally:
            env.close()
    if not all(np.array_equal(observations[0], obs) for obs in observations[1:]):
        raise UnsupportedEnvError(
            f"gymnasium env {env_id!r}: reset(seed=0) does not always give the same observation; "
            "the benchmark needs the reset seed alone to determine the initial state"
        )


def resolve_gym_task(name: str) -> TaskSpec:
    """Build the TaskSpec of `gym/<id>` from gymnasium's registry (the family's resolver)."""
    env_id = name.removeprefix(PREFIX)
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as exc:
        ids = [PREFIX + i for i in gym.registry]
        raise UnknownNameError(TASKS.kind, name, close_names(name, ids)) from exc
    if env_id.startswith("Meta-World/"):
        raise UnsupportedEnvError(
            f"{env_id!r}: MetaWorld tasks are the 'metaworld/<task>-v3' family (e.g. "
            "'metaworld/reach-v3'), whose envs keep the benchmark's reset-seed contract"
        )
    if spec.max_episode_steps is None:
        raise UnsupportedEnvError(
            f"gymnasium env {env_id!r} has no time limit (max_episode_steps is None); the "
            "benchmark needs a fixed horizon at which episodes truncate"
        )
    _check_env(env_id)
    return TaskSpec(
        name=name,
        make_env=functools.partial(make_gym_env, env_id),
        horizon=spec.max_episode_steps,
        score=None,
        description=f"gymnasium {env_id}, resolved from gymnasium's registry (no normalisation)",
    )


# Measured here with random_policy_return(env_id, episodes=100, seed=0) (gymnasium 1.4.0,
# mujoco 3.3.0); tests/test_tasks.py re-measures Pendulum's.
_MEASURED = "uniform-random policy, 100 episodes, measured with gym_tasks.random_policy_return"
PENDULUM_RANDOM_RETURN = -1207.5552  # std 293.66
MOUNTAIN_CAR_RANDOM_RETURN = -33.2517  # std 0.91
INVERTED_PENDULUM_RANDOM_RETURN = 5.23  # std 3.68


def _explicit(env_id: str, score: Score | None, description: str) -> TaskSpec:
    horizon = gym.spec(env_id).max_episode_steps
    assert horizon is not None, env_id
    return TaskSpec(
        name=PREFIX + env_id,
        make_env=functools.partial(make_gym_env, env_id),
        horizon=horizon,
        score=score,
        description=description,
    )


_EXPLICIT = (
    _explicit(
        "Pendulum-v1",
        Score(
            "return",
            low=PENDULUM_RANDOM_RETURN,
            high=0.0,
            source=f"low: {_MEASURED} (std 293.7); "
            "high: the reward's upper bound, -(θ² + 0.1 θ'² + 0.001 u²) ≤ 0",
        ),
        "Swing a pendulum up and hold it upright (3-d observation, 1-d torque in [-2, 2])",
    ),
    _explicit(
        "MountainCarContinuous-v0",
        Score(
            "return",
            low=MOUNTAIN_CAR_RANDOM_RETURN,
            high=100.0,
            source=f"low: {_MEASURED} (std 0.9); high: the return's upper bound (a bonus of 100 "
            "at the goal, which ends the episode, minus a non-negative action cost)",
        ),
        "Drive an underpowered car up a hill (2-d observation, 1-d force in [-1, 1])",
    ),
    _explicit(
        "InvertedPendulum-v5",
        Score(
            "return",
            low=INVERTED_PENDULUM_RANDOM_RETURN,
            high=1000.0,
            source=f"low: {_MEASURED} (std 3.7); "
            "high: the maximum, a reward of 1 for each of the 1000 steps",
        ),
        "MuJoCo cart-pole balancing (4-d observation, 1-d force in [-3, 3])",
    ),
    *(
        _explicit(
            env_id,
            None,
            f"MuJoCo locomotion {env_id}: no honest normalisation (returns are unbounded; D4RL's "
            "reference returns are for the v2 envs under mujoco-py)",
        )
        for env_id in ("HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5")
    ),
)

for _spec in _EXPLICIT:
    register_task(_spec)
TASKS.add_resolver(PREFIX, resolve_gym_task)
