"""The `metaworld/<task>-v3` family: every MetaWorld MT1 task, goal observable, 500-step episodes.

What the env is, and why it is not `gymnasium.make("Meta-World/MT1", ...)`:

- MetaWorld's MT1 env picks a task variation (object and goal positions, 50 per task) on each reset
  from a wrapper RNG that is seeded once, at construction; the inner Sawyer env ignores the `seed`
  passed to `reset`. So two `reset(seed=5)` calls on one env give different initial states, and
  which state a run sees depends on how many episodes came before. That breaks the contract in
  `benchmark.tasks.base` (the harness resumes a run at an episode boundary by re-creating the env
  and resetting it with the episode's seed).
- Here the env is the task's Sawyer class, wrapped by `SeededVariationEnv` and a gymnasium
  `TimeLimit` at 500 steps. On `reset(seed=s)` the wrapper re-seeds the Sawyer env's `np_random`
  with `s`, draws the variation index from it, calls `set_task` with that variation and resets the
  Sawyer env. With the variation frozen by `set_task`, MetaWorld's reset draws no random numbers,
  so `s` alone fixes the initial state: on the same env, on a fresh env, in another process.
  `reset()` without a seed draws the next variation from the same generator (the usual gymnasium
  convention: one seeded reset, then a reproducible sequence). `info["task_variation"]` reports the
  index.
- The 50 variations are MetaWorld's own MT1 training tasks, `metaworld.MT1(task, seed=MT1_SEED)`.
  MT1 without a seed would draw them from the unseeded global `np.random`, i.e. differently in
  every process; `MT1_SEED` fixes them (changing it changes the task: bump `TASK_VERSION`).
- MT1's goal-observable observations (39-d; the last 3 are the goal). The Sawyer env computes its
  `observation_space` before `set_task` switches the goal into the observation, so it reports the
  goal bounds as [0, 0]; the wrapper reports the space the Sawyer env clips its observations to.
- Rewards are MetaWorld's "v2" shaped rewards (in [0, 10]), as in the MT1 benchmark.
- Episodes run to the horizon: `terminated` is always False, and step 500 is `truncated` (the
  Sawyer env says so itself; the `TimeLimit` makes sure of it). MetaWorld's
  `AutoTerminateOnSuccessWrapper` is not used, so reaching the goal does not end an episode; the
  reward keeps paying for staying at the goal. `info["success"]` is MetaWorld's 0.0/1.0 flag for
  the current step.

`expert_policy(name)` returns MetaWorld's scripted policy for a task (not part of the task's
metadata; for demonstrations and sanity checks), handed a copy of each observation because two
of them (door-open, door-close) edit the array they are given.
"""

from __future__ import annotations

import functools
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.spaces import Box
from gymnasium.utils import seeding

from benchmark.tasks import register_task
from benchmark.tasks.base import Score, TaskSpec

__all__ = [
    "DATA_FAMILY",
    "DOWNSTREAM_TASKS",
    "FAMILY",
    "HORIZON",
    "MT1_SEED",
    "MT1_TASKS",
    "TASK_VERSION",
    "SeededVariationEnv",
    "expert_policy",
    "make_metaworld_env",
    "metaworld_task_names",
]

FAMILY = "metaworld"
HORIZON = 500
"""MetaWorld's episode length (`SawyerXYZEnv.max_path_length`)."""
MT1_SEED = 0
"""Seed of `metaworld.MT1(task, seed=...)`, which generates the 50 task variations."""
N_VARIATIONS = 50
"""How many variations MT1 generates per task (MetaWorld's `_N_GOALS`)."""
TASK_VERSION = "1"
DATA_FAMILY = "metaworld"
"""The data family (`benchmark.tasks.metaworld_data`) whose skills the downstream tasks use."""
DOWNSTREAM_TASKS = (
    "assembly-v3",
    "disassemble-v3",
    "pick-place-wall-v3",
    "stick-pull-v3",
    "shelf-place-v3",
)
"""The tasks skill methods run on (MetaWorld's hard and very hard tasks); their skills are learned
from demonstrations of the other tasks only."""

Obs = npt.NDArray[np.float64]
Act = npt.NDArray[np.float32]


MT1_TASKS = (
    "assembly-v3",
    "basketball-v3",
    "bin-picking-v3",
    "box-close-v3",
    "button-press-topdown-v3",
    "button-press-topdown-wall-v3",
    "button-press-v3",
    "button-press-wall-v3",
    "coffee-button-v3",
    "coffee-pull-v3",
    "coffee-push-v3",
    "dial-turn-v3",
    "disassemble-v3",
    "door-close-v3",
    "door-lock-v3",
    "door-open-v3",
    "door-unlock-v3",
    "hand-insert-v3",
    "drawer-close-v3",
    "drawer-open-v3",
    "faucet-open-v3",
    "faucet-close-v3",
    "hammer-v3",
    "handle-press-side-v3",
    "handle-press-v3",
    "handle-pull-side-v3",
    "handle-pull-v3",
    "lever-pull-v3",
    "pick-place-wall-v3",
    "pick-out-of-hole-v3",
    "pick-place-v3",
    "plate-slide-v3",
    "plate-slide-side-v3",
    "plate-slide-back-v3",
    "plate-slide-back-side-v3",
    "peg-insert-side-v3",
    "peg-unplug-side-v3",
    "soccer-v3",
    "stick-push-v3",
    "stick-pull-v3",
    "push-v3",
    "push-wall-v3",
    "push-back-v3",
    "reach-v3",
    "reach-wall-v3",
    "shelf-place-v3",
    "sweep-into-v3",
    "sweep-v3",
    "window-open-v3",
    "window-close-v3",
)
"""The MT1 tasks of MetaWorld 3.1.1, in its order (`metaworld.MT1.ENV_NAMES`): the family's task
names, known without importing MetaWorld (a test checks them against `metaworld_task_names()`)."""


def metaworld_task_names() -> list[str]:
    """MetaWorld's own list of MT1 tasks, e.g. `['assembly-v3', 'basketball-v3', ...]`."""
    import metaworld

    return list(metaworld.MT1.ENV_NAMES)


@functools.cache
def _variations(task: str) -> tuple[Any, ...]:
    """The MT1 training tasks (variations) of `task`, generated once per process (about 1 s)."""
    import metaworld

    variations = tuple(metaworld.MT1(task, seed=MT1_SEED).train_tasks)
    if len(variations) != N_VARIATIONS:
        # metaworld's module-level _N_GOALS can be changed by its gymnasium entry points
        raise RuntimeError(
            f"metaworld.MT1({task!r}) generated {len(variations)} variations, expected "
            f"{N_VARIATIONS}; something in this process changed metaworld's number of goals"
        )
    return variations


class SeededVariationEnv(gym.Wrapper[Obs, Act, Obs, Act]):
    """Picks a MetaWorld task variation from the reset seed alone (see the module docstring)."""

    def __init__(self, env: gym.Env[Obs, Act], variations: tuple[Any, ...]) -> None:
        super().__init__(env)
        if not variations:
            raise ValueError("no task variations given")
        self._variations = variations
        sawyer: Any = env.unwrapped
        # Set a task now so the env is usable and its goal-observable observation space is known.
        sawyer.set_task(variations[0])
        space = sawyer.sawyer_observation_space
        assert isinstance(space, Box)
        self.observation_space = space
        self._variation: int | None = None

    @property
    def variation(self) -> int | None:
        """Index of the current variation (None before the first reset)."""
        return self._variation

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        if seed is not None:
            # The Sawyer env's reset ignores its seed; seed its generator here (this wrapper's
            # np_random is the inner env's).
            self.np_random, _ = seeding.np_random(seed)
        index = int(self.np_random.integers(len(self._variations)))
        sawyer: Any = self.env.unwrapped
        sawyer.set_task(self._variations[index])
        self._variation = index
        obs, info = self.env.reset(options=options)
        return obs, {**info, "task_variation": index}

    def step(self, action: Act) -> tuple[Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        return self.env.step(action)


def make_metaworld_env(task: str) -> gym.Env[Obs, Act]:
    """A fresh env for MetaWorld task `task` (e.g. 'reach-v3'), keeping the benchmark's contract."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    if task not in ALL_V3_ENVIRONMENTS:
        raise ValueError(f"{task!r} is not a MetaWorld v3 task")
    sawyer = ALL_V3_ENVIRONMENTS[task](reward_function_version="v2")
    if sawyer.max_path_length != HORIZON:
        raise RuntimeError(f"MetaWorld's {task} has horizon {sawyer.max_path_length}, not 500")
    env: gym.Env[Obs, Act] = SeededVariationEnv(sawyer, _variations(task))
    return gym.wrappers.TimeLimit(env, max_episode_steps=HORIZON)


class _CopyingExpert:
    """A MetaWorld expert that is handed a copy of each observation: the door-open and
    door-close experts shift the door's position inside the array they are given (their
    `_desired_pos` edits a view of it), which would otherwise change the caller's observation."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def get_action(self, obs: Obs) -> npt.NDArray[np.float32]:
        return np.asarray(self.policy.get_action(np.array(obs, copy=True)))


def expert_policy(name: str) -> _CopyingExpert:
    """MetaWorld's scripted expert for a task (`'metaworld/reach-v3'` or `'reach-v3'`).

    The returned object has `get_action(obs) -> action` and leaves `obs` as it was.
    """
    from metaworld.policies import ENV_POLICY_MAP

    task = name.removeprefix(f"{FAMILY}/")
    if task not in ENV_POLICY_MAP:
        raise KeyError(f"MetaWorld has no scripted policy for {task!r}")
    policy_class: Any = ENV_POLICY_MAP[task]
    return _CopyingExpert(policy_class())


_SCORE = Score(
    kind="success",
    low=0.0,
    high=1.0,
    source="success rate from MetaWorld's info['success'] (0 for a policy that never succeeds)",
)


def _spec(task: str) -> TaskSpec:
    return TaskSpec(
        name=f"{FAMILY}/{task}",
        make_env=functools.partial(make_metaworld_env, task),
        horizon=HORIZON,
        score=_SCORE,
        description=(
            f"MetaWorld MT1 {task}: Sawyer arm, goal-observable 39-d observation, 4-d action in "
            f"[-1, 1], v2 shaped reward, {N_VARIATIONS} variations (metaworld.MT1 seed "
            f"{MT1_SEED}) chosen by the reset seed, no termination on success"
        ),
        data_family=DATA_FAMILY if task in DOWNSTREAM_TASKS else None,
        version=TASK_VERSION,
    )


def _register_all() -> None:
    for task in MT1_TASKS:  # MetaWorld itself is imported when the first env is built
        register_task(_spec(task))


_register_all()
