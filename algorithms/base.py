"""The contract between the harness and an algorithm.

An algorithm is a class with a typed config (`config_class`), built once per run from the config,
the env's spaces, the seed and the device. The harness then calls `train(ctx)`, which runs the whole
training loop against `ctx.env`, an env that counts every step against the run's budget.

The harness owns evaluation and checkpoints, so every algorithm is measured the same way:
- Evaluation: at step 0, at every multiple of `eval.interval` env steps and at the budget, the
  harness takes `eval_policy()` and runs it on its own, separately seeded eval envs. It does so
  at the algorithm's next env call after that step (or when `train` returns), so an update the
  algorithm makes after the step counts. The algorithm never sees the eval envs.
- Checkpoints: the harness may checkpoint whenever the algorithm calls `ctx.env.reset()` (and only
  then), by calling `state_dict()`. To resume, it builds the algorithm anew, calls `load_state_dict`
  and then `train(ctx)` again, whose first env call is `reset()`, returning the same observation as
  the uninterrupted run got. So an algorithm must hold everything that outlives an episode boundary
  in `state_dict()` (weights, optimisers, replay, its RNG states, counters) and keep in loop locals
  only what starts afresh at `reset()`. Written that way, a resumed run is identical to an
  uninterrupted one (a test checks it for every algorithm).
- The budget: when `ctx.done` turns true, `train` returns; stepping past the budget raises
  `BudgetExhausted`.
- Training episodes: the harness logs every finished training episode itself (its return, length,
  success, from the env it wraps). An algorithm may add numbers of its own to the episode's row
  with `ctx.annotate_episode({...})` (optional; it never sees the log).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:  # annotations only: importing the contract (and configs) needs no torch
    import torch

    from algorithms.skills.model import SkillModel


PositiveInt = Annotated[int, Field(gt=0)]
"""An int > 0 (config field type)."""
PositiveFloat = Annotated[float, Field(gt=0)]
"""A float > 0 (config field type)."""
NonNegativeInt = Annotated[int, Field(ge=0)]
"""An int >= 0 (config field type)."""
PositiveFraction = Annotated[float, Field(gt=0, le=1)]
"""A float in (0, 1] (config field type: a discount, a Polyak coefficient)."""
HiddenSizes = Annotated[tuple[PositiveInt, ...], Field(min_length=1)]
"""Hidden layer widths of an MLP, at least one layer (config field type)."""


class AlgorithmConfig(BaseModel):
    """Base of every algorithm config: unknown keys are rejected, every field documents itself.

    Write each field's one-line doc as a string literal under it; pydantic turns it into the field's
    description, which `python -m benchmark list` prints.
    """

    model_config = ConfigDict(extra="forbid", use_attribute_docstrings=True, frozen=True)


class BudgetExhausted(RuntimeError):
    """An env step was asked for after the run's env-step budget was spent."""


class Policy(Protocol):
    """A policy as the harness evaluates it: deterministic, or sampling from noise seeded so that
    episode i of every evaluation draws the same (SPiRL's stochastic evaluation). `reset` is
    called at each episode start (hierarchical policies drop their current skill there)."""

    def reset(self) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class TrainContext(Protocol):
    """What the harness hands to `Algorithm.train`."""

    @property
    def env(self) -> gym.Env:
        """The training env. Counts steps; `reset()` is seeded by the harness (pass no seed)."""
        ...

    @property
    def seed(self) -> int: ...

    @property
    def device(self) -> torch.device: ...

    @property
    def budget(self) -> int:
        """Env steps this run may take in all."""
        ...

    @property
    def steps(self) -> int:
        """Env steps taken so far (including those before a resume)."""
        ...

    @property
    def done(self) -> bool:
        """True once the budget is spent (or the run was asked to stop): return from `train`."""
        ...

    def log(self, metrics: Mapping[str, float]) -> None:
        """Record training diagnostics at the current env step (CSV and TensorBoard). A NaN or
        infinite value fails the run with the metric's name as the reason."""
        ...

    def annotate_episode(self, extras: Mapping[str, float]) -> None:
        """Optional: add per-episode numbers (e.g. a mean refinement weight) to the current
        training episode's row of the harness's episode log. Call it between the episode's
        `reset()` and the next one (after its last step is fine); a later value for the same key
        replaces an earlier one. Episodes cut short by the budget have no row, so their extras go.
        The names must not be the log's own columns (step, episode, return, length, success)."""
        ...


class Algorithm(ABC):
    """Subclass, set `config_class`, and register with `@register_algorithm("name")`.

    The harness guarantees Box observation and action spaces (it refuses other tasks)."""

    config_class: ClassVar[type[AlgorithmConfig]]
    needs_skills: ClassVar[bool] = False
    """Whether the harness must provide a skill model (skill-based methods). If so, the config has
    a `skills` field (an `algorithms.skills.config.SkillSelection`: preset + overrides), the task a
    `data_family`, and the constructor gets `skills=` the trained `SkillModel`, built on demand
    from that family's demonstration dataset (once, cached under a content hash)."""

    def __init__(
        self,
        config: AlgorithmConfig,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        seed: int,
        device: torch.device,
        skills: SkillModel | None = None,
    ) -> None:
        self.config = config
        self.observation_space = observation_space
        self.action_space = action_space
        self.seed = seed
        self.device = device
        self.skills = skills

    @abstractmethod
    def train(self, ctx: TrainContext) -> None:
        """Train until `ctx.done`."""

    @abstractmethod
    def eval_policy(self) -> Policy:
        """The policy to evaluate now (a snapshot: later training must not change it)."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training identically (see the module docstring). The
        harness serialises it at once, so it may share memory with the live state."""

    @abstractmethod
    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what `state_dict` returned."""


class FunctionPolicy:
    """A stateless policy from a function of the observation (flat algorithms)."""

    def __init__(self, act_fn: Any) -> None:
        self._act = act_fn

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(obs))
