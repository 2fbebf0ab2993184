"""The training context an algorithm gets: a budget-counting env, the seed, the device, a logger.

`BudgetEnv` is where the harness hooks in: after every env step (marking an evaluation due),
before every env step and every reset (running a due evaluation: by then the algorithm has made
whatever update follows the step that made it due), at every episode's end (the training-episode
log) and before every reset (a checkpoint when one is due, a clean stop when one was asked for).
It also seeds every training reset itself, from the run seed and the episode index, so that the
initial state of episode i is the same in an uninterrupted run and in one resumed at episode i.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import torch

from algorithms.base import BudgetExhausted
from benchmark.seeding import TRAIN_RESET_STREAM, derive_seed

StepHook = Callable[[int], None]
ResetHook = Callable[[], None]
BeforeStepHook = Callable[[], None]
EpisodeHook = Callable[[dict[str, Any]], None]
"""Called with {step, episode, return, length, success} when a training episode ends."""
AnnotateHook = Callable[[Mapping[str, float]], None]


class NonFiniteMetric(FloatingPointError):
    """A logged training diagnostic was NaN or infinite (the run is recorded as failed)."""


class BudgetEnv(gym.Wrapper[Any, Any, Any, Any]):
    """Counts env steps against a budget; seeds resets; calls the harness's hooks."""

    def __init__(self, env: gym.Env, budget: int, run_seed: int) -> None:
        super().__init__(env)
        self.budget = budget
        self.run_seed = run_seed
        self.steps = 0
        self.episodes = 0
        self.after_step: StepHook | None = None
        self.before_step: BeforeStepHook | None = None
        self.before_reset: ResetHook | None = None
        self.episode_end: EpisodeHook | None = None
        # The current episode's tally (starts afresh at reset: nothing to checkpoint).
        self._open = False
        self._return, self._length = 0.0, 0
        self._success: bool | None = None  # None: the env reports no success

    def restore(self, steps: int, episodes: int) -> None:
        """Continue counting from a checkpoint: `steps` taken, `episodes` started."""
        self.steps, self.episodes = steps, episodes

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            raise ValueError(
                "the harness seeds training resets itself (from the run seed and the episode "
                "index); call ctx.env.reset() without a seed"
            )
        if self.before_reset is not None:
            self.before_reset()
        episode_seed = derive_seed(self.run_seed, TRAIN_RESET_STREAM, self.episodes)
        self.episodes += 1
        self._open, self._return, self._length, self._success = True, 0.0, 0, None
        return self.env.reset(seed=episode_seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self.steps >= self.budget:
            raise BudgetExhausted(f"the budget of {self.budget} env steps is spent")
        if self.before_step is not None:
            self.before_step()
        result = self.env.step(action)
        self.steps += 1
        if self._open:
            self._tally(result)
        if self.after_step is not None:
            self.after_step(self.steps)
        return result

    def _tally(self, result: tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]) -> None:
        _, reward, terminated, truncated, info = result
        self._return += float(reward)
        self._length += 1
        value = info.get("success", info.get("is_success"))
        if value is not None:  # success: info["success"] true at any step (as in evaluation)
            self._success = bool(self._success) or bool(value)
        if terminated or truncated:
            self._open = False  # one row per episode, until the next reset
            if self.episode_end is not None:
                self.episode_end(
                    {
                        "step": self.steps,
                        "episode": self.episodes - 1,
                        "return": self._return,
                        "length": self._length,
                        "success": self._success,
                    }
                )


class RunContext:
    """The `TrainContext` (see `algorithms.base`) the harness passes to `Algorithm.train`."""

    def __init__(
        self,
        env: BudgetEnv,
        seed: int,
        device: torch.device,
        log_sink: Callable[[int, Mapping[str, float]], None] | None = None,
        episode_sink: AnnotateHook | None = None,
    ) -> None:
        self.env = env
        self.seed = seed
        self.device = device
        self._log_sink = log_sink
        self._episode_sink = episode_sink

    @classmethod
    def standalone(cls, env: gym.Env, seed: int, budget: int, device: str = "cpu") -> RunContext:
        """A context without a harness (unit tests, benchmarks): no evaluation, no checkpoints."""
        return cls(BudgetEnv(env, budget, seed), seed, torch.device(device))

    @property
    def budget(self) -> int:
        return self.env.budget

    @property
    def steps(self) -> int:
        return self.env.steps

    @property
    def done(self) -> bool:
        return self.env.steps >= self.env.budget

    def log(self, metrics: Mapping[str, float]) -> None:
        values = {key: float(value) for key, value in metrics.items()}
        for key, value in values.items():
            if not math.isfinite(value):
                raise NonFiniteMetric(
                    f"training diagnostic {key!r} is {value} at env step {self.steps}"
                )
        if self._log_sink is not None:
            self._log_sink(self.steps, values)

    def annotate_episode(self, extras: Mapping[str, float]) -> None:
        values = {key: float(value) for key, value in extras.items()}
        if self._episode_sink is not None:
            self._episode_sink(values)
